//! The binary trace of one episode of a collection: `episodes/NNNNNN.trace`.
//!
//! Layout, little-endian throughout:
//!
//! | bytes      | content                                                             |
//! |------------|---------------------------------------------------------------------|
//! | 8          | magic `PIHTRACE`                                                    |
//! | 4          | u32 format version, [`VERSION`] = 2                                 |
//! | 4          | u32 length L of the JSON header, bytes                              |
//! | L          | the header, UTF-8 JSON: [`TraceHeader`]                             |
//! | 8          | u64 row count R                                                     |
//! | R × 6 × 4  | f32 rows, row-major: fx_n, fy_n, fz_n, mx_nm, my_nm, mz_nm          |
//! | 8          | u64 FNV-1a-64 of every byte before it                               |
//!
//! Row r is the compensated sensor wrench (frame S, N and N·m) of the control cycle at
//! `t0_s + r · dt_s` seconds from the start of the attempt; rows start right after the tare and
//! end when the attempt did. From Python:
//!
//! ```python
//! import json, struct, numpy as np
//! b = open("000000.trace", "rb").read()
//! assert b[:8] == b"PIHTRACE" and struct.unpack_from("<I", b, 8)[0] == 2
//! (L,) = struct.unpack_from("<I", b, 12); header = json.loads(b[16:16 + L])
//! (R,) = struct.unpack_from("<Q", b, 16 + L)
//! rows = np.frombuffer(b, "<f4", R * 6, 24 + L).reshape(R, 6)
//! ```
//!
//! f32 keeps about 1e-6 of a force's value, far below the sensor's noise, at half the size.
//! Reading checks everything a damaged or truncated file can get wrong before trusting a length
//! from it, so a bad file is one clear error, never a panic or a huge allocation.

use pih_control::Fault;
use serde::{Deserialize, Deserializer, Serialize};

/// The first eight bytes of every trace file.
pub const MAGIC: &[u8; 8] = b"PIHTRACE";
/// The layout version this program writes and reads.
pub const VERSION: u32 = 2;
/// The columns of a row, in order, with their units.
pub const COLUMNS: [&str; 6] = ["fx_n", "fy_n", "fz_n", "mx_nm", "my_nm", "mz_nm"];

/// Bytes before the JSON header: magic, version, length.
const PREFIX: usize = 16;
/// Bytes of one row.
const ROW: usize = 4 * COLUMNS.len();

/// The JSON header: the episode's signature and how its rows are timed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceHeader {
    /// The collection the episode belongs to: [`super::folder::RunIdentity::hash`] of its run
    /// (16 hex digits), so that a trace copied from another run is never taken for this one's.
    pub run: String,
    /// Index of the episode in its collection.
    pub episode: u64,
    /// Misalignment ex at the start, mm.
    pub ex_mm: f64,
    /// Misalignment ey at the start, mm.
    pub ey_mm: f64,
    /// The signature: mean compensated wrench over the converged window (or the last complete
    /// window if it did not converge), sensor frame S.
    #[serde(deserialize_with = "null_as_nan")]
    pub fx_n: f64,
    /// See `fx_n`.
    #[serde(deserialize_with = "null_as_nan")]
    pub fy_n: f64,
    /// See `fx_n`.
    #[serde(deserialize_with = "null_as_nan")]
    pub fz_n: f64,
    /// See `fx_n`.
    #[serde(deserialize_with = "null_as_nan")]
    pub mx_nm: f64,
    /// See `fx_n`.
    #[serde(deserialize_with = "null_as_nan")]
    pub my_nm: f64,
    /// See `fx_n`.
    #[serde(deserialize_with = "null_as_nan")]
    pub mz_nm: f64,
    /// End of the window in which the online criterion held, s from the attempt's start.
    pub t_converged_s: Option<f64>,
    /// Whether it held.
    pub converged: bool,
    /// Whether the peg went in.
    pub inserted: bool,
    /// When it did, s from the attempt's start.
    pub t_inserted_s: Option<f64>,
    /// Largest magnitude of the compensated force, N.
    #[serde(deserialize_with = "null_as_nan")]
    pub peak_force_n: f64,
    /// η_th the online criterion used, N.
    #[serde(deserialize_with = "null_as_nan")]
    pub eta_n: f64,
    /// Standard deviation of f_z measured during the tare, N.
    #[serde(deserialize_with = "null_as_nan")]
    pub noise_std_n: f64,
    /// Control cycles run, tare included.
    pub steps: u64,
    /// The fault for which the safety monitor ended the attempt, if it did (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<Fault>,
    /// Time of row 0, s from the attempt's start.
    pub t0_s: f64,
    /// Time between rows (the control period), s.
    pub dt_s: f64,
    /// Names of the row's columns, [`COLUMNS`].
    pub columns: Vec<String>,
}

/// JSON has no NaN: serde_json writes a non-finite number as null, and this reads it back.
fn null_as_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A trace that passed every check of [`decode`].
#[derive(Debug, Clone)]
pub struct Trace {
    /// The header.
    pub header: TraceHeader,
    bytes: Vec<u8>,
    rows_at: usize,
    rows: usize,
}

impl Trace {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether the trace has no rows (an attempt that ended with the tare).
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Row `r`: the compensated wrench [fx, fy, fz, mx, my, mz] (S; N, N·m); None past the end.
    pub fn row(&self, r: usize) -> Option<[f32; 6]> {
        (r < self.rows).then(|| {
            let at = self.rows_at + r * ROW;
            std::array::from_fn(|c| f32_at(&self.bytes, at + 4 * c))
        })
    }

    /// Column `c` (an index into [`COLUMNS`]) of every row, widened to f64.
    pub fn column(&self, c: usize) -> Vec<f64> {
        (0..self.rows)
            .map(|r| f64::from(f32_at(&self.bytes, self.rows_at + r * ROW + 4 * c)))
            .collect()
    }

    /// The file's bytes, as read.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// FNV-1a, 64 bits: a checksum anyone can rewrite in a few lines.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The file's bytes for `header` and `rows`.
pub fn encode(header: &TraceHeader, rows: &[[f32; 6]]) -> Vec<u8> {
    // A struct of numbers, booleans and strings always serializes.
    let json = serde_json::to_vec(header).unwrap_or_default();
    let mut out = Vec::with_capacity(PREFIX + json.len() + 16 + rows.len() * ROW);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    // Headers are a few hundred bytes.
    out.extend_from_slice(&u32::try_from(json.len()).unwrap_or(u32::MAX).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&(rows.len() as u64).to_le_bytes());
    for row in rows {
        for v in row {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    let sum = fnv1a64(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// Checks and parses a trace file's bytes; the error says what is wrong in one line.
pub fn decode(bytes: Vec<u8>) -> Result<Trace, String> {
    let len = bytes.len();
    if len < PREFIX {
        return Err(format!(
            "truncated: {len} bytes, shorter than the {PREFIX}-byte start of a trace file"
        ));
    }
    if &bytes[..8] != MAGIC {
        return Err("not a trace file: it does not start with PIHTRACE".into());
    }
    let u32_at =
        |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let version = u32_at(8);
    if version != VERSION {
        return Err(format!(
            "format version {version}, this program reads version {VERSION}"
        ));
    }
    let header_len = u32_at(12) as usize;
    // Everything is compared in u64 with checked arithmetic: a damaged length cannot wrap.
    let rows_at = PREFIX as u64 + header_len as u64 + 8;
    if rows_at + 8 > len as u64 {
        return Err(format!(
            "truncated: {len} bytes, but the JSON header alone is {header_len} bytes"
        ));
    }
    let rows_at = rows_at as usize;
    let r_at = rows_at - 8;
    let mut r = [0u8; 8];
    r.copy_from_slice(&bytes[r_at..rows_at]);
    let rows = u64::from_le_bytes(r);
    let expected = rows
        .checked_mul(ROW as u64)
        .and_then(|n| n.checked_add(rows_at as u64 + 8));
    match expected {
        Some(n) if n == len as u64 => {}
        Some(n) if n < len as u64 => {
            return Err(format!(
                "{} bytes after the checksum: {rows} rows make a {n}-byte file, this one has {len}",
                len as u64 - n
            ));
        }
        _ => {
            return Err(format!(
                "truncated: {rows} rows need {} bytes, the file has {len}",
                expected.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string())
            ));
        }
    }
    let mut s = [0u8; 8];
    s.copy_from_slice(&bytes[len - 8..]);
    let (stored, computed) = (u64::from_le_bytes(s), fnv1a64(&bytes[..len - 8]));
    if stored != computed {
        return Err(format!(
            "checksum mismatch (stored {stored:016x}, computed {computed:016x}): the file is damaged"
        ));
    }
    let header: TraceHeader = serde_json::from_slice(&bytes[PREFIX..r_at])
        .map_err(|e| format!("bad JSON header: {e}"))?;
    if header.columns != COLUMNS {
        return Err(format!(
            "columns {:?}, expected {COLUMNS:?}",
            header.columns
        ));
    }
    Ok(Trace {
        header,
        bytes,
        rows_at,
        // Fits: the rows are inside a file of `len` bytes.
        rows: rows as usize,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> TraceHeader {
        TraceHeader {
            run: "0123456789abcdef".into(),
            episode: 3,
            ex_mm: 1.25,
            ey_mm: -0.5,
            fx_n: 0.1,
            fy_n: f64::NAN,
            fz_n: 5.0,
            mx_nm: 0.01,
            my_nm: 0.02,
            mz_nm: 0.0,
            t_converged_s: Some(9.5),
            converged: true,
            inserted: false,
            t_inserted_s: None,
            peak_force_n: 7.5,
            eta_n: 0.02,
            noise_std_n: 0.08,
            steps: 100,
            safety: None,
            t0_s: 0.504,
            dt_s: 0.0035,
            columns: COLUMNS.iter().map(|c| c.to_string()).collect(),
        }
    }

    fn rows() -> Vec<[f32; 6]> {
        (0..5)
            .map(|r| std::array::from_fn(|c| (10 * r + c) as f32))
            .collect()
    }

    #[test]
    fn round_trips() {
        let bytes = encode(&header(), &rows());
        let t = decode(bytes.clone()).unwrap();
        assert_eq!(t.len(), 5);
        assert_eq!(t.row(4), Some([40.0, 41.0, 42.0, 43.0, 44.0, 45.0]));
        assert_eq!(t.row(5), None);
        assert!(!t.is_empty());
        assert_eq!(t.column(2), vec![2.0, 12.0, 22.0, 32.0, 42.0]);
        assert!(t.header.fy_n.is_nan());
        let mut h = t.header.clone();
        h.fy_n = f64::NAN;
        assert_eq!(encode(&h, &rows()), bytes);
        assert_eq!(t.bytes(), &bytes[..]);
    }

    #[test]
    fn fnv_matches_the_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn every_truncation_and_every_flipped_byte_is_an_error() {
        let bytes = encode(&header(), &rows());
        for n in 0..bytes.len() {
            let err = decode(bytes[..n].to_vec()).unwrap_err();
            assert!(!err.contains('\n'), "{err}");
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(decode(b).is_err(), "byte {i}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(longer).unwrap_err().contains("after the checksum"));
    }

    #[test]
    fn huge_lengths_are_rejected_without_allocating() {
        let mut b = encode(&header(), &rows());
        let r_at = b.len() - 8 - 5 * ROW - 8;
        b[r_at..r_at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(decode(b.clone()).unwrap_err().starts_with("truncated"));
        b[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode(b).unwrap_err().starts_with("truncated"));
    }
}
