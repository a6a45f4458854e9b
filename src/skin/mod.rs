//! Stage 6, skinning: [`weights`] binds mesh points to the skeleton's bones by distance, [`lbs`]
//! deforms them by linear blend skinning as UsdSkel defines it.

pub mod bind;
pub mod lbs;
pub mod weights;
