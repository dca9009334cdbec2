//! Output files, written atomically (CONVENTIONS.md): each goes to a temporary file in the same
//! folder, which is renamed over the final name only once it is complete, so a reader never sees
//! half a file and a failed run leaves the previous one intact.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::CliError;

/// Creates `dir` and its parents if missing.
pub fn create_dir(dir: &Path) -> Result<(), CliError> {
    fs::create_dir_all(dir).map_err(|source| CliError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })
}

/// The temporary name for `path`: hidden, in the same folder (a rename across file systems would
/// not be atomic), keeping the extension because some writers pick the format from it.
pub fn temp_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!(".{stem}.tmp.{}", ext.to_string_lossy()),
        None => format!(".{stem}.tmp"),
    };
    path.with_file_name(name)
}

/// Lets `write` produce the file at a temporary path, then renames it to `path`; on failure the
/// temporary file is removed and `path` is left as it was.
pub fn replace_with<E>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), E>
where
    E: From<CliError>,
{
    let tmp = temp_path(path);
    if let Err(e) = write(&tmp) {
        // Best effort: the error that matters is the writer's.
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
    fs::rename(&tmp, path).map_err(|source| {
        let _ = fs::remove_file(&tmp);
        E::from(CliError::Write {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Writes `path` atomically through a buffered writer.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), CliError> {
    replace_with(path, |tmp| {
        let result = (|| {
            let mut out = BufWriter::new(File::create(tmp)?);
            write(&mut out)?;
            let file = out.into_inner().map_err(io::IntoInnerError::into_error)?;
            // Data on disk before the rename makes the new name visible.
            file.sync_all()
        })();
        result.map_err(|source| CliError::Write {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Writes a trace file's bytes atomically, without waiting for the disk: a killed process loses
/// nothing the kernel has, and what a power cut could leave half-written on disk fails the
/// trace's checksum, so a resumed run simply runs that episode again. Skipping the fsync saves a
/// tenth of a collection's wall time.
pub fn write_trace(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    replace_with(path, |tmp| {
        fs::write(tmp, bytes).map_err(|source| CliError::Write {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Writes `value` as pretty JSON with a final newline.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<(), CliError> {
    write_atomic(path, |out| {
        serde_json::to_writer_pretty(&mut *out, value).map_err(io::Error::other)?;
        writeln!(out)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_path_is_hidden_beside_the_file_and_keeps_the_extension() {
        assert_eq!(
            temp_path(Path::new("out/force.png")),
            Path::new("out/.force.tmp.png")
        );
        assert_eq!(temp_path(Path::new("README")), Path::new(".README.tmp"));
    }

    #[test]
    fn write_atomic_replaces_and_cleans_up_on_failure() {
        let dir = std::env::temp_dir().join(format!("pih-files-test-{}", std::process::id()));
        create_dir(&dir).unwrap();
        let path = dir.join("a.txt");
        write_atomic(&path, |w| w.write_all(b"one")).unwrap();
        let failed = write_atomic(&path, |w| {
            w.write_all(b"two")?;
            Err(io::Error::other("boom"))
        });
        assert!(failed.is_err());
        assert_eq!(fs::read_to_string(&path).unwrap(), "one");
        assert!(!temp_path(&path).exists());
        fs::remove_dir_all(&dir).unwrap();
    }
}
