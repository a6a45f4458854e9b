//! Stage 6, skinning: plant meshes bound to the skeleton model and deformed by it.
//!
//! [`bind`] places the skeleton on a mesh ([`bind::Placement`]) and binds every point to the branch
//! bones by distance through [`weights`]; [`lbs`] deforms points by linear blend skinning as
//! UsdSkel defines it (bind's baked frames and every rendered frame); [`bake`] writes skinned
//! frames as PLY; [`gltf_out`] writes a model, skinned and animated or not, as one `.glb`. The
//! bound plant's USD is written by [`crate::usd::binding`].

pub mod bake;
pub mod bind;
pub mod gltf_out;
pub mod lbs;
pub mod pictures;
pub mod retarget;
pub mod structure;
pub mod weights;
pub mod wholeness;
