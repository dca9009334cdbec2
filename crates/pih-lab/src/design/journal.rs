//! Finished evaluations on disk, so that an interrupted design (or speed comparison) resumes
//! where it stopped: rerun the same command into the same folder.
//!
//! Each evaluation is written atomically to `evaluations/<key>.json` as soon as it is done. Its
//! key hashes everything the evaluation depends on — the program version, the bench (test bed,
//! ranges, policy, seed, force limit, predictor and training), the point and the attempts — so an
//! entry is reused only by the very evaluation that wrote it, and a run with other settings
//! never sees it. Because the searches are deterministic given their evaluations, a resumed
//! design takes the same path and writes the same files as an uninterrupted one.

use std::ops::Range;
use std::path::{Path, PathBuf};

use pih_core::files;
use serde::{Deserialize, Serialize};

use super::evaluate::Evaluation;
use super::space::DesignPoint;
use crate::error::LabError;
use crate::formats::trace::fnv1a64;

/// The folder of the journal inside a design's output folder.
pub const DIR: &str = "evaluations";

/// A folder of finished evaluations.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Journal {
    dir: PathBuf,
}

/// One entry as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Entry {
    key: String,
    evaluation: Evaluation,
}

impl Journal {
    /// The journal in `out/evaluations`, created if needed.
    pub fn open(out: &Path) -> Result<Self, LabError> {
        let dir = out.join(DIR);
        files::create_dir(&dir)?;
        Ok(Self { dir })
    }

    /// The key of the evaluation of `point` on attempts `streams` of the bench whose fingerprint
    /// is `bench` (any serialisable description of everything else it depends on).
    pub fn key(bench: &impl Serialize, point: &DesignPoint, streams: &Range<u64>) -> String {
        // Numbers, strings and booleans always serialise.
        let json = serde_json::to_vec(&(
            env!("CARGO_PKG_VERSION"),
            bench,
            point,
            [streams.start, streams.end],
        ))
        .unwrap_or_default();
        format!("{:016x}", fnv1a64(&json))
    }

    /// The evaluation finished under `key`, if there is one that reads back whole. A damaged
    /// entry (or one whose key differs, a hash collision) is evaluated again.
    pub fn get(&self, key: &str) -> Option<Evaluation> {
        let text = std::fs::read(self.path(key)).ok()?;
        let entry: Entry = serde_json::from_slice(&text).ok()?;
        (entry.key == key).then_some(entry.evaluation)
    }

    /// Writes `evaluation` under `key` (atomically).
    pub fn put(&self, key: &str, evaluation: &Evaluation) -> Result<(), LabError> {
        let entry = Entry {
            key: key.to_string(),
            evaluation: evaluation.clone(),
        };
        Ok(files::write_json(&self.path(key), &entry)?)
    }

    fn path(&self, key: &str) -> PathBuf {
        self.dir.join(format!("{key}.json"))
    }
}
