//! Stage 6, skinning: plant meshes bound to the skeleton model and deformed by it.
//!
//! By default (`--retarget structure`) [`crate::plant`] reads the plant's own branches off the
//! mesh and [`retarget`] drives each by a captured joint, building the plant's own skeleton and its
//! weights; [`pictures`] draws that mapping and [`wholeness`] measures how whole the plant stays
//! as it moves. With `--retarget capture`, [`bind`] places the captured skeleton on the mesh
//! ([`bind::Placement`], which the structure binding uses too, to match joints) and binds every
//! point to its branch bones by distance through [`weights`]. [`lbs`] deforms points by linear
//! blend skinning as UsdSkel defines it (bind's baked frames and every rendered frame); [`bake`]
//! writes skinned frames as PLY. The bound plant's USD is written by [`crate::usd::binding`], its
//! glTF by [`crate::mesh::gltf_out`].

pub mod bake;
pub mod bind;
pub mod lbs;
pub mod pictures;
pub mod retarget;
pub mod weights;
pub mod wholeness;
