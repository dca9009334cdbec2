//! Writing one generated image's files, next to the loader that reads them back: colour PNG,
//! 16-bit depth PNG (mm), camera JSON and labelme JSON, under the names of [`SampleNames`].

use std::path::Path;

use pih_core::files::{write_bytes_unsynced, write_json_unsynced};

use super::codec::{encode_color_png, encode_depth_png};
use super::{Generated, SampleNames};
use crate::error::VisionError;

/// Writes the four files of `generated` into the folder `dir` (which must exist) under `names`.
///
/// Both images are encoded before anything is written, so an encoder error writes nothing. Each
/// file is then written atomically (a temporary file renamed into place), so a reader never sees
/// half a file, and the camera JSON, by which [`list`](super::list) finds a sample, is written
/// last: an interrupted call can leave some of the four files, but never a listed sample without
/// its images or its annotation.
///
/// The files are not synced to the disk. A sample is regenerated from its set's seed and index,
/// and a power cut can leave at most a file that its loader refuses: a PNG's chunks carry CRCs,
/// and a damaged JSON does not parse. Waiting for the disk four times cost about a tenth of a
/// frame's time.
pub fn write_sample(
    dir: &Path,
    names: &SampleNames,
    generated: &Generated,
) -> Result<(), VisionError> {
    let frame = &generated.frame;
    let k = frame.camera.intrinsics;
    let color = encode_color_png(&frame.color)?;
    let depth = encode_depth_png(&frame.depth_m, k.width, k.height)?;
    write_json_unsynced(&dir.join(&names.labelme), &generated.annotation)?;
    write_bytes_unsynced(&dir.join(&names.color), &color)?;
    write_bytes_unsynced(&dir.join(&names.depth), &depth)?;
    write_json_unsynced(&dir.join(&names.camera), &generated.camera_file)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{GenerateParams, generate, list, load};

    #[test]
    fn a_written_sample_loads_back_as_generated() {
        let dir = std::env::temp_dir().join(format!("pih-vision-writer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let g = generate(&GenerateParams::default(), 7).unwrap();
        let names = SampleNames::of_index(7);
        write_sample(&dir, &names, &g).unwrap();
        assert_eq!(list(&dir).unwrap(), vec![names.stem.clone()]);
        let item = load(&dir, &names.stem).unwrap();
        assert_eq!(item.frame.color, g.frame.color);
        assert_eq!(item.annotation.as_ref(), Some(&g.annotation));
        assert_eq!(item.truth, g.camera_file.truth);
        // Depth comes back in whole millimetres.
        for (a, b) in item.frame.depth_m.iter().zip(&g.frame.depth_m) {
            assert!((a - b).abs() <= 0.0005 + 1e-6, "{a} {b}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_folder_that_is_not_there_is_a_file_error_naming_the_file() {
        let dir = std::env::temp_dir().join("pih-vision-writer-missing/none");
        let g = generate(&GenerateParams::default(), 0).unwrap();
        let e = write_sample(&dir, &SampleNames::of_index(0), &g).unwrap_err();
        assert!(matches!(e, VisionError::File(_)), "{e:?}");
        let text = e.to_string();
        assert!(
            text.starts_with("cannot write \"") && text.contains("000000.json"),
            "{text}"
        );
    }

    #[test]
    fn a_sample_cut_short_is_not_listed() {
        let dir = std::env::temp_dir().join(format!("pih-vision-cut-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let names = SampleNames::of_index(3);
        // A folder where the depth image goes: its rename fails after two files are in place.
        std::fs::create_dir_all(dir.join(&names.depth)).unwrap();
        let g = generate(&GenerateParams::default(), 3).unwrap();
        assert!(write_sample(&dir, &names, &g).is_err());
        assert!(dir.join(&names.labelme).is_file() && dir.join(&names.color).is_file());
        assert!(!dir.join(&names.camera).exists());
        assert!(list(&dir).unwrap().is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_damaged_file_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("pih-vision-damaged-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let names = SampleNames::of_index(5);
        let g = generate(&GenerateParams::default(), 5).unwrap();
        for (name, damage) in [
            (&names.color, "flip"),
            (&names.depth, "flip"),
            (&names.camera, "cut"),
            (&names.labelme, "zeros"),
        ] {
            write_sample(&dir, &names, &g).unwrap();
            assert!(load(&dir, &names.stem).is_ok());
            let path = dir.join(name);
            let mut bytes = std::fs::read(&path).unwrap();
            match damage {
                // One bit inside the image data, which its chunk's CRC covers.
                "flip" => {
                    let at = bytes.len() / 2;
                    bytes[at] ^= 0x10;
                }
                "cut" => bytes.truncate(bytes.len() / 2),
                _ => bytes.iter_mut().for_each(|b| *b = 0),
            }
            std::fs::write(&path, &bytes).unwrap();
            let e = load(&dir, &names.stem).unwrap_err().to_string();
            assert!(
                e.contains(name.as_str()) && !e.contains('\n'),
                "{damage} {name}: {e}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
