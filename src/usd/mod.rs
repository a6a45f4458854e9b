//! USD, as text (`.usda`) windcap writes itself and reads back through the `openusd` crate.
//!
//! Writers: [`skel`] lays the skeleton model out as UsdSkel (a `SkelRoot` with a `lod` variant
//! set, each variant a `Skeleton`, its `SkelAnimation` and a replica bound to it), [`binding`]
//! the bound plant (meshes, materials, joint indices and weights per level of detail) and a
//! plain mesh, [`patch`] a patch of referenced plants. [`usda`] formats the text (prims,
//! attributes and metadata written in one place, stable ordering, shortest round-trip numbers,
//! so files diff line by line); [`tokens`] holds USD's words for writers and readers alike and
//! makes names valid identifiers. [`read`] is the one USD reader (stage, transforms,
//! materials), used by the mesh importer, the renderer and scatter; [`skel_read`] reads a
//! `Skeleton` prim and its animation back (for the renderer and every command that takes a
//! skeleton asset); [`plant`] reads what scatter needs of a bound plant. Pixar's own library is the oracle: `tools/usdcheck.py` validates a
//! file, and the tests compare `UsdSkel`'s evaluation with windcap's.

pub mod binding;
pub mod patch;
pub mod plant;
pub mod read;
pub mod skel;
pub mod skel_read;
pub mod tokens;
pub mod usda;
