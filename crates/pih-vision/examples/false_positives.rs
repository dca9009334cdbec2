//! Lists the detections of the learned segmenter that are not the hole, with their candidates'
//! scores: `cargo run --release -p pih-vision --example false_positives -- DATA_DIR MODEL`.

use std::path::PathBuf;

use nalgebra::Vector3;
use pih_vision::image::GrayImage;
use pih_vision::{DetectParams, HoleDetector, Segmenter, dataset};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(data), Some(model)) = (args.get(1), args.get(2)) else {
        return Err("usage: false_positives DATA_DIR MODEL".into());
    };
    let dir = PathBuf::from(data);
    let det = HoleDetector::learned(
        Segmenter::load(&PathBuf::from(model))?,
        DetectParams::default(),
    );
    for stem in dataset::list(&dir)? {
        let item = dataset::load(&dir, &stem)?;
        let Some(truth) = item.truth else { continue };
        let t = Vector3::from(truth.hole_centre_w_mm) * 1e-3;
        let found = det.detect(&item.frame)?;
        let gray = GrayImage {
            width: item.frame.color.width as usize,
            height: item.frame.color.height as usize,
            data: item.frame.color.gray(),
        };
        let cands = det.candidates(&item.frame, &gray)?;
        for d in &found {
            let e = (d.centre_w - t).norm() * 1e3;
            if e > 5.0 {
                println!(
                    "{stem}: FP at {:.1},{:.1} mm (pixel {:.0},{:.0}), {:.1} mm from the hole, r {:.2} mm, conf {:.2}; candidates {:?}",
                    d.centre_w.x * 1e3,
                    d.centre_w.y * 1e3,
                    d.pixel[0],
                    d.pixel[1],
                    e,
                    d.radius_m * 1e3,
                    d.confidence,
                    cands
                        .iter()
                        .map(|c| (c.u.round(), c.v.round(), (c.score * 100.0).round() / 100.0))
                        .collect::<Vec<_>>()
                );
            }
        }
    }
    Ok(())
}
