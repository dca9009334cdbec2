//! Atomic file writes: each file is written to a temporary name in the same folder and renamed
//! over the final name only once it is complete, so a reader never sees half a file and a failed
//! write leaves the previous file as it was.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

/// A file or folder that could not be written: what was attempted, where, and the system's
/// reason. It prints as one line, `cannot write "out/a.json": No space left on device`.
#[derive(Debug, thiserror::Error)]
#[error("cannot {action} \"{}\": {source}", path.display())]
pub struct FileError {
    /// What was attempted: `write`, `create folder`, `rename into`.
    pub action: &'static str,
    /// The file or folder.
    pub path: PathBuf,
    /// The system's reason.
    pub source: io::Error,
}

impl FileError {
    /// A failure to `action` at `path`.
    pub fn new(action: &'static str, path: &Path, source: io::Error) -> Self {
        Self {
            action,
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Creates `dir` and its parents if missing.
pub fn create_dir(dir: &Path) -> Result<(), FileError> {
    fs::create_dir_all(dir).map_err(|e| FileError::new("create folder", dir, e))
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

/// Whether `name` is a temporary name of [`temp_path`] (what an interrupted write leaves).
pub fn is_temp_name(name: &str) -> bool {
    name.starts_with('.') && name.contains(".tmp")
}

/// Lets `write` produce the file at a temporary path, then renames it to `path`; on failure the
/// temporary file is removed and `path` is left as it was.
pub fn replace_with<E>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), E>
where
    E: From<FileError>,
{
    let tmp = temp_path(path);
    if let Err(e) = write(&tmp) {
        // Best effort: the error that matters is the writer's.
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
    fs::rename(&tmp, path).map_err(|source| {
        let _ = fs::remove_file(&tmp);
        E::from(FileError::new("write", path, source))
    })
}

/// Writes `path` atomically through a buffered writer, synced to disk before the rename.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), FileError> {
    replace_with(path, |tmp| {
        let result = (|| {
            let mut out = BufWriter::new(File::create(tmp)?);
            write(&mut out)?;
            let file = out.into_inner().map_err(io::IntoInnerError::into_error)?;
            // Data on disk before the rename makes the new name visible.
            file.sync_all()
        })();
        result.map_err(|source| FileError::new("write", path, source))
    })
}

/// Writes `bytes` to `path` atomically (synced).
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic(path, |out| out.write_all(bytes))
}

/// Writes `bytes` atomically without waiting for the disk: a killed process loses nothing the
/// kernel has, and a power cut can leave at most a file that its reader must recognise as
/// damaged (a checksum). For many small files whose loss only means redoing them.
pub fn write_bytes_unsynced(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    replace_with(path, |tmp| {
        fs::write(tmp, bytes).map_err(|source| FileError::new("write", path, source))
    })
}

/// Writes `value` as pretty JSON with a final newline, atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<(), FileError> {
    write_atomic(path, |out| {
        serde_json::to_writer_pretty(&mut *out, value).map_err(io::Error::other)?;
        writeln!(out)
    })
}

/// Writes `value` as [`write_json`] does, byte for byte, but without waiting for the disk (see
/// [`write_bytes_unsynced`]): a damaged file fails to parse.
pub fn write_json_unsynced(path: &Path, value: &impl Serialize) -> Result<(), FileError> {
    let mut bytes = serde_json::to_vec_pretty(value)
        .map_err(|e| FileError::new("write", path, io::Error::other(e)))?;
    bytes.push(b'\n');
    write_bytes_unsynced(path, &bytes)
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
        assert!(is_temp_name(".force.tmp.png") && !is_temp_name("force.png"));
    }

    #[test]
    fn write_atomic_replaces_and_cleans_up_on_failure() {
        let dir = std::env::temp_dir().join(format!("pih-core-files-{}", std::process::id()));
        create_dir(&dir).unwrap();
        let path = dir.join("a.txt");
        write_atomic(&path, |w| w.write_all(b"one")).unwrap();
        let failed = write_atomic(&path, |w| {
            w.write_all(b"two")?;
            Err(io::Error::other("boom"))
        });
        let e = failed.unwrap_err();
        assert!(e.to_string().starts_with("cannot write \""), "{e}");
        assert_eq!(fs::read_to_string(&path).unwrap(), "one");
        assert!(!temp_path(&path).exists());
        write_bytes_unsynced(&path, b"three").unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "three");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_unsynced_json_is_the_synced_json_byte_for_byte() {
        let dir = std::env::temp_dir().join(format!("pih-core-json-{}", std::process::id()));
        create_dir(&dir).unwrap();
        let value = serde_json::json!({"a": [1.5, -2e-9], "b": {"c": "d"}, "e": null});
        let (synced, unsynced) = (dir.join("synced.json"), dir.join("unsynced.json"));
        write_json(&synced, &value).unwrap();
        write_json_unsynced(&unsynced, &value).unwrap();
        let bytes = fs::read(&unsynced).unwrap();
        assert_eq!(bytes, fs::read(&synced).unwrap());
        assert_eq!(bytes.last(), Some(&b'\n'));
        fs::remove_dir_all(&dir).unwrap();
    }
}
