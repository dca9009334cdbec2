//! A collection's `signatures.csv`: one row per episode, written from the traces' headers, and
//! read back as training data for the models.
//!
//! Columns are found by name, so a table from a real arm with the same names (`ex_mm`, `ey_mm`,
//! `fx_n` … `mz_nm`) works too; `inserted` and `converged` are optional. An episode whose peg
//! went in has no settled signature (the force never reached the edge's steady state), and one
//! that never converged has none either: both are left out of training and counted.

use std::path::{Path, PathBuf};

use pih_learn::Matrix;
use pih_learn::features::{self, FeatureSet};
use serde::Serialize;

use super::trace::TraceHeader;
use crate::error::LabError;

/// The columns of the table, in order.
pub const HEADER: [&str; 14] = [
    "episode",
    "ex_mm",
    "ey_mm",
    "fx_n",
    "fy_n",
    "fz_n",
    "mx_nm",
    "my_nm",
    "mz_nm",
    "t_converged_s",
    "inserted",
    "converged",
    "t_inserted_s",
    "peak_force_n",
];

/// The table's bytes for `headers` (sorted by episode): fixed six decimals (1e-6 mm, N, N·m, s:
/// below every resolution that matters), empty fields for times that did not happen.
pub fn table(headers: &[TraceHeader]) -> Result<Vec<u8>, LabError> {
    let fail = |e: csv::Error| LabError::failed("signatures.csv", e);
    let mut w = csv::Writer::from_writer(Vec::with_capacity(160 * (headers.len() + 1)));
    w.write_record(HEADER).map_err(fail)?;
    let f = |v: f64| format!("{v:.6}");
    let time = |t: Option<f64>| t.map_or(String::new(), f);
    for h in headers {
        w.write_record([
            h.episode.to_string(),
            f(h.ex_mm),
            f(h.ey_mm),
            f(h.fx_n),
            f(h.fy_n),
            f(h.fz_n),
            f(h.mx_nm),
            f(h.my_nm),
            f(h.mz_nm),
            time(h.t_converged_s),
            h.inserted.to_string(),
            h.converged.to_string(),
            time(h.t_inserted_s),
            f(h.peak_force_n),
        ])
        .map_err(fail)?;
    }
    w.into_inner()
        .map_err(|e| LabError::failed("signatures.csv", e.error()))
}

/// The file name inside a collection's folder.
pub const FILE: &str = "signatures.csv";

/// The rows of a signature table that can train a model, and what was left out.
#[derive(Debug, Clone)]
pub struct TrainingData {
    /// The table the rows came from.
    pub path: PathBuf,
    /// One row per kept episode, the feature set's columns in order (N, N·m).
    pub features: Matrix,
    /// ex of each kept episode, m.
    pub ex_m: Vec<f64>,
    /// ey of each kept episode, m.
    pub ey_m: Vec<f64>,
    /// What was kept and left out.
    pub counts: RowCounts,
}

/// How many rows of the table served, and why the others did not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RowCounts {
    /// Rows in the table.
    pub rows: usize,
    /// Rows used.
    pub used: usize,
    /// Left out: the peg went in (no signature).
    pub excluded_inserted: usize,
    /// Left out: the force never converged.
    pub excluded_unconverged: usize,
    /// Left out: a feature or the misalignment was missing or not finite.
    pub excluded_incomplete: usize,
}

/// Largest magnitude of a wrench feature in a table, N or N·m: beyond any wrist sensor's range.
pub const MAX_FEATURE: f64 = 1e4;
/// Largest magnitude of a misalignment in a table, mm.
pub const MAX_MISALIGNMENT_MM: f64 = 1000.0;
/// Largest table read, bytes (a million episodes take about 150 MB).
pub const MAX_TABLE_BYTES: u64 = 1 << 30;

/// Reads `dir/signatures.csv` and keeps the rows with a settled signature, `set`'s columns.
pub fn read_training(dir: &Path, set: FeatureSet) -> Result<TrainingData, LabError> {
    let path = dir.join(FILE);
    if let Ok(m) = std::fs::metadata(&path)
        && m.len() > MAX_TABLE_BYTES
    {
        let message = format!("{} bytes: at most {MAX_TABLE_BYTES} are read", m.len());
        return Err(LabError::input(&path, message));
    }
    let text = std::fs::read(&path).map_err(|e| {
        LabError::input(
            &path,
            format!("cannot read: {e} (a collection folder written by `pih collect` is needed)"),
        )
    })?;
    parse(&path, &text, set)
}

/// As [`read_training`], from the first `rows` rows of the table only (its first `rows`
/// episodes, for a collection's table): what a collection of that many episodes would have
/// trained on.
pub fn read_training_first(
    dir: &Path,
    set: FeatureSet,
    rows: usize,
) -> Result<TrainingData, LabError> {
    let path = dir.join(FILE);
    let text = std::fs::read(&path).map_err(|e| {
        LabError::input(
            &path,
            format!("cannot read: {e} (a collection folder written by `pih collect` is needed)"),
        )
    })?;
    // The header line and `rows` lines after it (no field of the table holds a newline).
    let end = text
        .iter()
        .enumerate()
        .filter(|(_, b)| **b == b'\n')
        .nth(rows)
        .map_or(text.len(), |(i, _)| i + 1);
    parse(&path, &text[..end], set)
}

fn parse(path: &Path, text: &[u8], set: FeatureSet) -> Result<TrainingData, LabError> {
    let bad = |line: u64, message: String| LabError::input(path, format!("line {line}: {message}"));
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text);
    let header: Vec<String> = match reader.headers() {
        Ok(h) if !(h.is_empty() || h.len() == 1 && h[0].is_empty()) => {
            h.iter().map(str::to_string).collect()
        }
        Ok(_) => return Err(LabError::input(path, "empty: no header row")),
        Err(e) => return Err(LabError::input(path, format!("not a CSV table: {e}"))),
    };
    let column = |name: &str| header.iter().position(|h| h == name);
    let need = |name: &str| {
        column(name).ok_or_else(|| {
            LabError::input(
                path,
                format!("no column {name}; the header is {}", header.join(",")),
            )
        })
    };
    // The columns read: the misalignment, then the features; others (notes, times) are ignored.
    let mut wanted = vec![need("ex_mm")?, need("ey_mm")?];
    for name in set.columns() {
        wanted.push(need(name)?);
    }
    let (ex, ey) = (0, 1);
    let (inserted, converged) = (column("inserted"), column("converged"));

    let mut numeric: Vec<Vec<f64>> = Vec::new();
    let mut counts = RowCounts {
        rows: 0,
        used: 0,
        excluded_inserted: 0,
        excluded_unconverged: 0,
        excluded_incomplete: 0,
    };
    for record in reader.records() {
        let record = record.map_err(|e| LabError::input(path, format!("not a CSV table: {e}")))?;
        let line = record.position().map_or(0, |p| p.line());
        counts.rows += 1;
        if record.len() != header.len() {
            let message = format!("{} fields, the header has {}", record.len(), header.len());
            return Err(bad(line, message));
        }
        let flag = |c: Option<usize>, default: bool| -> Result<bool, LabError> {
            match c.map(|c| &record[c]) {
                None => Ok(default),
                Some("true") => Ok(true),
                Some("false") => Ok(false),
                Some(v) => {
                    let name = &header[c.unwrap_or(0)];
                    Err(bad(
                        line,
                        format!("{name} = \"{v}\": must be true or false"),
                    ))
                }
            }
        };
        if flag(inserted, false)? {
            counts.excluded_inserted += 1;
            continue;
        }
        if !flag(converged, true)? {
            counts.excluded_unconverged += 1;
            continue;
        }
        let mut row = Vec::with_capacity(wanted.len());
        for &c in &wanted {
            let f = &record[c];
            let name = &header[c];
            let v = if f.is_empty() {
                f64::NAN
            } else {
                f.parse::<f64>()
                    .map_err(|_| bad(line, format!("{name} = \"{f}\": must be a number")))?
            };
            // The first two wanted columns are the misalignment, the rest the wrench.
            let (most, what) = if row.len() < 2 {
                (MAX_MISALIGNMENT_MM, "a misalignment within ±1000 mm")
            } else {
                (
                    MAX_FEATURE,
                    "within ±10000 (N or N·m): beyond any wrist sensor's range",
                )
            };
            if v.abs() > most {
                return Err(bad(line, format!("{name} = {f}: must be {what}")));
            }
            row.push(v);
        }
        if !(row[ex].is_finite() && row[ey].is_finite()) {
            counts.excluded_incomplete += 1;
            continue;
        }
        numeric.push(row);
    }
    let names: Vec<&str> = wanted.iter().map(|&c| header[c].as_str()).collect();
    let selected = features::select(&names, &numeric, set)
        .map_err(|e| LabError::input(path, e.to_string()))?;
    counts.excluded_incomplete += selected.dropped;
    counts.used = selected.rows.len();
    let ex_m = selected
        .rows
        .iter()
        .map(|&r| numeric[r][ex] / 1e3)
        .collect();
    let ey_m = selected
        .rows
        .iter()
        .map(|&r| numeric[r][ey] / 1e3)
        .collect();
    Ok(TrainingData {
        path: path.to_path_buf(),
        features: selected.features,
        ex_m,
        ey_m,
        counts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE: &str = "\
episode,ex_mm,ey_mm,fx_n,fy_n,fz_n,mx_nm,my_nm,mz_nm,t_converged_s,inserted,converged,t_inserted_s,peak_force_n
0,-0.5,-2.5,-0.1,-0.2,11.8,-0.07,0.01,0.0,20.5,false,true,,12.0
1,0.04,0.7,-0.01,-0.4,0.09,-0.04,0.001,0.0,,true,false,4.9,5.4
2,2.1,-2.6,0.02,-0.01,11.7,-0.05,-0.04,0.0,20.5,false,true,,12.0
3,1.0,1.0,0.3,0.2,3.0,0.01,0.02,0.0,,false,false,,3.1
4,1.0,1.0,,0.2,3.0,0.01,0.02,0.0,20.5,false,true,,3.1
";

    #[test]
    fn keeps_settled_signatures_and_counts_the_rest() {
        let d = parse(Path::new("s.csv"), TABLE.as_bytes(), FeatureSet::Reduced).unwrap();
        assert_eq!(
            d.counts,
            RowCounts {
                rows: 5,
                used: 2,
                excluded_inserted: 1,
                excluded_unconverged: 1,
                excluded_incomplete: 1,
            }
        );
        assert_eq!(d.features.row(1), &[0.02, -0.01, -0.05, -0.04]);
        let close = |a: &[f64], b: [f64; 2]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-15);
        assert!(close(&d.ex_m, [-0.5e-3, 2.1e-3]), "{:?}", d.ex_m);
        assert!(close(&d.ey_m, [-2.5e-3, -2.6e-3]), "{:?}", d.ey_m);
    }

    #[test]
    fn the_first_rows_of_a_table_read_as_a_shorter_collection() {
        let dir = std::env::temp_dir().join(format!("pih-first-rows-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(FILE), TABLE).unwrap();
        let first = |n| read_training_first(&dir, FeatureSet::Reduced, n).unwrap();
        assert_eq!((first(1).counts.rows, first(1).counts.used), (1, 1));
        assert_eq!((first(3).counts.rows, first(3).counts.used), (3, 2));
        assert_eq!(first(99).counts, first(5).counts);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_table_written_reads_back() {
        let header = |episode: u64, ex_mm: f64, inserted: bool| TraceHeader {
            run: "0123456789abcdef".into(),
            episode,
            ex_mm,
            ey_mm: -1.25,
            fx_n: 0.5,
            fy_n: -0.25,
            fz_n: 11.8,
            mx_nm: 0.01,
            my_nm: -0.02,
            mz_nm: 0.0,
            t_converged_s: (!inserted).then_some(20.5),
            converged: !inserted,
            inserted,
            t_inserted_s: inserted.then_some(4.2),
            peak_force_n: 12.0,
            eta_n: 0.02,
            noise_std_n: 0.08,
            steps: 10,
            safety: None,
            t0_s: 0.5,
            dt_s: 0.0035,
            columns: super::super::trace::COLUMNS
                .iter()
                .map(|c| c.to_string())
                .collect(),
        };
        let bytes = table(&[header(0, 2.0, false), header(1, -0.5, true)]).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert_eq!(text.lines().next().unwrap(), HEADER.join(","));
        assert!(text.contains("\n1,-0.500000,-1.250000,"), "{text}");
        let d = parse(Path::new("s.csv"), &bytes, FeatureSet::Full).unwrap();
        assert_eq!(
            (d.counts.rows, d.counts.used, d.counts.excluded_inserted),
            (2, 1, 1)
        );
        assert_eq!(d.features.row(0), &[0.5, -0.25, 11.8, 0.01, -0.02, 0.0]);
        assert!((d.ex_m[0] - 0.002).abs() < 1e-15);
    }

    #[test]
    fn quoted_fields_and_a_reordered_header_are_read() {
        let table = "\"ey_mm\",ex_mm,fx_n,fy_n,mx_nm,my_nm,note\n-1,2,0.1,0.2,0.3,0.4,\"a, b\"\n";
        let d = parse(Path::new("s.csv"), table.as_bytes(), FeatureSet::Reduced).unwrap();
        assert_eq!(d.counts.used, 1);
        assert!((d.ex_m[0] - 0.002).abs() < 1e-15 && (d.ey_m[0] + 0.001).abs() < 1e-15);
    }

    #[test]
    fn names_what_is_wrong() {
        let no_col = TABLE.replace("my_nm", "tau_y");
        let e = parse(Path::new("s.csv"), no_col.as_bytes(), FeatureSet::Full).unwrap_err();
        assert!(e.to_string().contains("no column my_nm"), "{e}");
        let bad_flag = TABLE.replace("20.5,false,true,,12.0", "20.5,no,true,,12.0");
        let e = parse(Path::new("s.csv"), bad_flag.as_bytes(), FeatureSet::Full).unwrap_err();
        assert!(e.to_string().contains("line 2: inserted = \"no\""), "{e}");
        let bad_num = TABLE.replace("-0.5,-2.5", "-0.5,abc");
        let e = parse(Path::new("s.csv"), bad_num.as_bytes(), FeatureSet::Full).unwrap_err();
        assert!(e.to_string().contains("ey_mm = \"abc\""), "{e}");
        assert!(e.is_input());
    }
}
