//! A skin binding as UsdSkel holds it: per point, its joints and their weights.

/// Per point, `element_size` (joint index, weight) pairs: the distance binding's the strongest
/// first, its unused slots weight 0 and joint 0, as UsdSkel pads them; the structure binding's a
/// point's branch, then that branch's parent (either at weight 0 where the other carries it).
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    pub element_size: usize,
    pub joint_indices: Vec<u32>,
    pub joint_weights: Vec<f32>,
}

/// Keeps the `k` strongest of the influences `w` (joint, weight), strongest first and ties to
/// the lower joint, normalised to sum to 1; where every weight underflowed, the first alone, at
/// 1. The one rule for the USD's influences and the glTF's.
pub fn keep_strongest(w: &mut Vec<(u32, f64)>, k: usize) {
    w.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    w.truncate(k);
    let total: f64 = w.iter().map(|x| x.1).sum();
    if total > 0.0 && total.is_finite() {
        w.iter_mut().for_each(|x| x.1 /= total);
    } else if let Some(first) = w.first_mut() {
        // Every influence underflowed: the nearest bone takes it all.
        first.1 = 1.0;
        w.truncate(1);
    }
}
