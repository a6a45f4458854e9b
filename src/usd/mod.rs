//! Stage 5's output: USD, as text (`.usda`) windcap writes itself.
//!
//! [`skel`] lays the skeleton out as UsdSkel (a `SkelRoot` holding a `Skeleton`, its
//! `SkelAnimation` and a replica bound to it), [`usda`] formats the text (stable ordering,
//! shortest round-trip numbers, so files diff line by line), [`tokens`] holds USD's words and
//! makes names valid identifiers. Pixar's own library is the oracle: `tools/usdcheck.py`
//! validates a file, and the tests compare `UsdSkel`'s evaluation with windcap's.

pub mod binding;
pub mod patch;
pub mod plant;
pub mod skel;
pub mod tokens;
pub mod usda;
