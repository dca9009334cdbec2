//! The end-to-end tests of the `pih` binary, as one test binary (one link instead of one per
//! file): each module runs the command line on a subject, with the helpers of [`common`].

mod active;
mod cell;
mod cli;
mod collect;
mod common;
mod deploy;
mod design;
mod hostile;
mod insert;
mod learn;
mod reproduce;
mod vision;
