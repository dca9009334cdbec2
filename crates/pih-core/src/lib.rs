//! Vocabulary shared by every crate of the peg-in-hole toolkit.
//!
//! - [`params`]: one shape for a refused parameter ([`InvalidParameter`]: the field, the value,
//!   what is allowed) and the checked-parameters pattern: a plain parameter struct implements
//!   [`Validate`]; [`Validate::check`] turns it into a [`Valid`] value, which is the only form
//!   the constructors of the other crates take, so every configuration is validated once, where
//!   it enters.
//! - [`files`]: atomic writes (a temporary file in the same folder, renamed into place), so no
//!   reader ever sees half a file.

pub mod alloc_count;
pub mod files;
pub mod params;

pub use files::FileError;
pub use params::{Contains, InvalidParameter, Valid, Validate};
