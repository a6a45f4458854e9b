//! A skin binding as UsdSkel holds it: per point, its joints and their weights.

/// Per point, `element_size` (joint index, weight) pairs, the strongest first; unused slots
/// have weight 0 and joint 0, as UsdSkel pads them.
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    pub element_size: usize,
    pub joint_indices: Vec<u32>,
    pub joint_weights: Vec<f32>,
}
