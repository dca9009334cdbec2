//! One module per command: each turns its clap arguments into the library's typed parameters,
//! calls `pih_lab`, and words the result for standard output.

pub mod adapt;
pub mod bench;
pub mod cell;
pub mod collect;
pub mod config;
pub mod convergence;
pub mod curve;
pub mod design;
pub mod insert;
pub mod learn;
pub mod predict;
pub mod reproduce;
pub mod shift;
pub mod simulate;
pub mod sweep;
pub mod vision;
