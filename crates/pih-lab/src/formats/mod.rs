//! The files of the experiments: a collection's folder, the binary trace of an episode, the
//! signature table, a simulated attempt's trace and summary, the reports of the convergence
//! analysis and of the feature importances, a force-bound sweep's records.

pub mod convergence;
pub mod folder;
pub mod importance;
pub mod signatures;
pub mod summary;
pub mod sweep;
pub mod trace;
pub mod trace_csv;
