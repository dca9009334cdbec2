//! The crate's error type. Each message is one line: what was wrong, the value or the file, and
//! what is allowed. [`LabError::is_input`] tells an input error (the user's to fix: exit code 2)
//! from a failure while running (exit code 1).

use std::path::{Path, PathBuf};

use pih_control::ControlError;
use pih_core::{FileError, InvalidParameter};
use pih_insert::InsertError;
use pih_sim::SimError;

/// What a lab function returns.
pub type Result<T, E = LabError> = std::result::Result<T, E>;

/// Anything that stops an experiment.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    /// A parameter outside its allowed range.
    #[error(transparent)]
    InvalidParameter(#[from] InvalidParameter),
    /// A configuration file that cannot be read, does not parse or holds a value out of range.
    #[error("config {}: {}", path.display(), one_line(message))]
    Config {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An input file or folder (a collection's trace, meta.json, a model, an image) that is
    /// missing, unreadable, corrupt, or does not fit the experiment.
    #[error("\"{}\": {}", path.display(), one_line(message))]
    Input {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong with it, and what would be accepted.
        message: String,
    },
    /// An output file or folder that cannot be written.
    #[error(transparent)]
    File(#[from] FileError),
    /// A plot that cannot be drawn or saved.
    #[error("cannot draw \"{}\": {}", path.display(), one_line(message))]
    Plot {
        /// The plot file.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// An episode of a collection failed to run.
    #[error("episode {index}: {}", one_line(&source.to_string()))]
    Episode {
        /// Its index in the collection.
        index: u64,
        /// Why.
        source: ControlError,
    },
    /// The simulation refused to start or failed.
    #[error("simulation: {}", one_line(&.0.to_string()))]
    Sim(#[from] SimError),
    /// An insertion experiment failed.
    #[error("insertion: {}", one_line(&.0.to_string()))]
    Insert(#[from] InsertError),
    /// A step that failed while running (training, rendering, encoding), with what it was.
    #[error("{what}: {}", one_line(message))]
    Failed {
        /// What was being done, e.g. `segmenter training`.
        what: String,
        /// Why it failed.
        message: String,
    },
    /// The real cell refused its parameters, could not be reached, or ended the session (a
    /// silent device, a fault on the wire, a command beyond its limits, an interruption).
    #[error("real cell: {}", one_line(&.0.to_string()))]
    Cell(#[from] pih_cell::Error),
    /// The worker threads cannot be started.
    #[error("cannot start {threads} worker threads: {}", one_line(message))]
    Threads {
        /// How many were asked for (0: rayon's default).
        threads: usize,
        /// The thread pool's message.
        message: String,
    },
}

impl LabError {
    /// An [`LabError::Input`] error about `path`.
    pub fn input(path: &Path, message: impl Into<String>) -> Self {
        Self::Input {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// A [`LabError::Failed`] error.
    pub fn failed(what: impl Into<String>, message: impl std::fmt::Display) -> Self {
        Self::Failed {
            what: what.into(),
            message: message.to_string(),
        }
    }

    /// Whether the user's input is at fault (a parameter, a configuration, an input file), as
    /// opposed to a failure while running.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            Self::InvalidParameter(_) | Self::Config { .. } | Self::Input { .. }
        )
    }
}

/// Joins a possibly multi-line message (some parsers' messages span lines) into one line.
pub fn one_line(text: &str) -> String {
    text.split('\n')
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_one_line_and_input_errors_are_told_apart() {
        assert_eq!(one_line("a\n  b\n\nc\n"), "a b c");
        let e = LabError::input(Path::new("x/meta.json"), "missing:\nrerun it");
        assert_eq!(e.to_string(), "\"x/meta.json\": missing: rerun it");
        assert!(e.is_input());
        assert!(!LabError::failed("training", "out of memory").is_input());
    }
}
