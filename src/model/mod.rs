//! The data models every stage after the one that makes them reads, kept below the stages so
//! none depends on another stage to hold its data: the animated [`skeleton`] (what `skeleton`
//! makes and `usd`, `skin`, `render` and `author` read), the plant [`mesh`] (what the importers
//! fill and the writers read) and the skin [`weights`] binding one to the other.

pub mod json;
pub mod mesh;
pub mod skeleton;
pub mod transform;
pub mod weights;

pub use skeleton::*;
pub use transform::{Transform, similarity_parts};
