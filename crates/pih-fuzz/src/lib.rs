//! A deterministic mutation fuzzer for every parser and loader of the peg-in-hole toolkit, on
//! the stable toolchain (`cargo fuzz` needs nightly).
//!
//! Each [`targets::Target`] is one loader (the test bed's TOML, `signatures.csv`, traces,
//! `model.json`, labelme and camera JSON, colour and depth PNGs, segmenter files, MELFA and
//! Net F/T packets), seeded with valid inputs made by the toolkit's own writers. A
//! [`campaign`] runs mutants of them ([`mutate`]) and checks the promises every loader makes to
//! a user: an input is accepted or refused with an error, never a panic, never an abort, and the
//! memory it makes live is bounded by its size ([`alloc`] counts it).
//!
//! The fuzzer is black-box (no coverage feedback): its strength is the number of inputs and the
//! format-aware repairs (checksums) that let mutants past the first check. The `pih-fuzz`
//! binary runs long campaigns; the crate's test runs a short one of every target.

#![forbid(unsafe_op_in_unsafe_fn)]

pub mod alloc;
pub mod campaign;
pub mod mutate;
pub mod targets;

pub use campaign::{Finding, Report, memory_bound};
pub use targets::{ALL, Target};
