//! Axis-aligned bounds, grown point by point: a mesh's extent, a skeleton's, the clip's box a
//! render frames, a glTF accessor's `min` and `max`. A kernel below every stage that uses it.
//! Coordinates are `f64`; `f32` points go in and come out exactly (a bound is one of them).

/// The smallest box holding every point added: `lo` and `hi` per axis, `+inf` and `-inf` while
/// it holds none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds<const N: usize = 3> {
    pub lo: [f64; N],
    pub hi: [f64; N],
}

impl<const N: usize> Default for Bounds<N> {
    fn default() -> Self {
        Bounds { lo: [f64::INFINITY; N], hi: [f64::NEG_INFINITY; N] }
    }
}

impl<const N: usize> Bounds<N> {
    /// The bounds of `points`.
    pub fn of(points: impl IntoIterator<Item = [f64; N]>) -> Self {
        let mut b = Self::default();
        points.into_iter().for_each(|p| b.add(p));
        b
    }

    /// The bounds of `f32` points.
    pub fn of_f32<'a>(points: impl IntoIterator<Item = &'a [f32; N]>) -> Self {
        Self::of(points.into_iter().map(|p| p.map(f64::from)))
    }

    /// Grows the box to hold `p`.
    pub fn add(&mut self, p: [f64; N]) {
        self.lo = std::array::from_fn(|c| self.lo[c].min(p[c]));
        self.hi = std::array::from_fn(|c| self.hi[c].max(p[c]));
    }

    /// Whether no point was added.
    pub fn is_empty(&self) -> bool {
        N == 0 || self.lo[0] > self.hi[0]
    }

    /// `lo` and `hi` as `f32` (exact for boxes of `f32` points).
    pub fn to_f32(&self) -> ([f32; N], [f32; N]) {
        (self.lo.map(|v| v as f32), self.hi.map(|v| v as f32))
    }

    /// `lo` and `hi`, `None` while the box holds no point.
    pub fn corners(&self) -> Option<([f64; N], [f64; N])> {
        (!self.is_empty()).then_some((self.lo, self.hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_hold_every_point_and_start_empty() {
        let empty = Bounds::<3>::default();
        assert!(empty.is_empty());
        let b = Bounds::of([[1.0, -2.0, 3.0], [-1.0, 5.0, 0.5], [0.0, 0.0, 0.0]]);
        assert_eq!(b, Bounds { lo: [-1.0, -2.0, 0.0], hi: [1.0, 5.0, 3.0] });
        assert!(!b.is_empty());
        assert_eq!(b.corners(), Some(([-1.0, -2.0, 0.0], [1.0, 5.0, 3.0])));
        assert_eq!(empty.corners(), None);
        let mut u = Bounds::of([[9.0, 9.0, 9.0]]);
        u.add([-1.0, -2.0, 0.0]);
        assert_eq!(u, Bounds { lo: [-1.0, -2.0, 0.0], hi: [9.0, 9.0, 9.0] });
    }

    #[test]
    fn f32_points_come_back_exactly() {
        let points = [[0.1f32, 1e-8, -3.3], [0.7, -2.5e7, 1.0 / 3.0]];
        let (lo, hi) = Bounds::of_f32(&points).to_f32();
        assert_eq!(lo, [0.1, -2.5e7, -3.3]);
        assert_eq!(hi, [0.7, 1e-8, 1.0 / 3.0]);
        let flat = Bounds::<2>::of([[3.0, 4.0]]);
        assert_eq!(flat.corners(), Some(([3.0, 4.0], [3.0, 4.0])));
    }
}
