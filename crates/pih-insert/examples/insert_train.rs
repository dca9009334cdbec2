//! Fits the misalignment models to a collection's `signatures.csv` (converged, not inserted
//! rows, full features, default parameters) and writes them as `model.json`, the file
//! `pih insert --models DIR` reads; a stand-in for `pih train` where that is not available.
//!
//! `cargo run --release -p pih-insert --example insert_train -- COLLECTION_DIR OUT_DIR`

use std::error::Error;
use std::fs;
use std::path::PathBuf;

use pih_learn::{Matrix, MisalignmentParams};

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(data), Some(out)) = (args.next(), args.next()) else {
        return Err("usage: insert_train COLLECTION_DIR OUT_DIR".into());
    };
    let text = fs::read_to_string(PathBuf::from(&data).join("signatures.csv"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or("empty signatures.csv")?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or(format!("no column {name}"))
    };
    let (ex, ey) = (col("ex_mm")?, col("ey_mm")?);
    let feats = ["fx_n", "fy_n", "fz_n", "mx_nm", "my_nm", "mz_nm"]
        .map(&col)
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let (conv, ins) = (col("converged")?, col("inserted")?);
    let (mut x, mut tx, mut ty) = (Vec::new(), Vec::new(), Vec::new());
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f[conv] != "true" || f[ins] != "false" {
            continue;
        }
        for &c in &feats {
            x.push(f[c].parse::<f64>()?);
        }
        tx.push(f[ex].parse::<f64>()? * 1e-3);
        ty.push(f[ey].parse::<f64>()? * 1e-3);
    }
    let rows = tx.len();
    let x = Matrix::new(rows, 6, x)?;
    let started = std::time::Instant::now();
    let model = MisalignmentParams::default().check()?.fit(&x, &tx, &ty)?;
    fs::create_dir_all(&out)?;
    fs::write(
        PathBuf::from(&out).join("model.json"),
        serde_json::to_string(&model)?,
    )?;
    println!(
        "fitted on {rows} signatures in {:.1} s; wrote {out}/model.json",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
