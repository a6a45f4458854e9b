//! The 2D similarity (zoom, roll and shift): the camera's motion per frame (`track::camera`),
//! the one rigid motion of a group of features (the automatic cut, the capture report) and what
//! the rig is measured against. A kernel below every stage that uses it.

use serde::{Deserialize, Serialize};

/// A 2D similarity `x' = a x - b y + tx`, `y' = b x + a y + ty` (the complex map
/// `z' = (a + ib) z + (tx + i ty)`), written in JSON as `[a, b, tx, ty]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 4]", into = "[f64; 4]")]
pub struct Similarity {
    pub a: f64,
    pub b: f64,
    pub tx: f64,
    pub ty: f64,
}

impl From<[f64; 4]> for Similarity {
    fn from([a, b, tx, ty]: [f64; 4]) -> Self {
        Self { a, b, tx, ty }
    }
}

impl From<Similarity> for [f64; 4] {
    fn from(s: Similarity) -> Self {
        [s.a, s.b, s.tx, s.ty]
    }
}

impl Similarity {
    pub const IDENTITY: Similarity = Similarity { a: 1.0, b: 0.0, tx: 0.0, ty: 0.0 };

    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        [self.a * p[0] - self.b * p[1] + self.tx, self.b * p[0] + self.a * p[1] + self.ty]
    }

    /// The inverse map; the identity for a degenerate (zero-scale) similarity.
    pub fn inverse(&self) -> Similarity {
        let n = self.a * self.a + self.b * self.b;
        if n < 1e-12 {
            return Self::IDENTITY;
        }
        let (a, b) = (self.a / n, -self.b / n);
        Similarity { a, b, tx: -(a * self.tx - b * self.ty), ty: -(b * self.tx + a * self.ty) }
    }

    /// The least-squares similarity taking each `from` point to its `to` point (a translation
    /// alone for one point, or for points that do not spread). `None` for no points.
    pub fn fit(from: &[[f64; 2]], to: &[[f64; 2]]) -> Option<Similarity> {
        let n = from.len().min(to.len());
        if n == 0 {
            return None;
        }
        let mean = |p: &[[f64; 2]]| {
            let s = p[..n].iter().fold([0.0, 0.0], |s, q| [s[0] + q[0], s[1] + q[1]]);
            [s[0] / n as f64, s[1] / n as f64]
        };
        let (mf, mt) = (mean(from), mean(to));
        let (mut re, mut im, mut norm) = (0.0, 0.0, 0.0);
        for (f, t) in from[..n].iter().zip(&to[..n]) {
            let (fx, fy, gx, gy) = (f[0] - mf[0], f[1] - mf[1], t[0] - mt[0], t[1] - mt[1]);
            // conj(f) * g
            re += fx * gx + fy * gy;
            im += fx * gy - fy * gx;
            norm += fx * fx + fy * fy;
        }
        let (a, b) = if norm > 1e-9 { (re / norm, im / norm) } else { (1.0, 0.0) };
        Some(Similarity { a, b, tx: mt[0] - (a * mf[0] - b * mf[1]), ty: mt[1] - (b * mf[0] + a * mf[1]) })
    }

    /// The squared distance from where the similarity takes `from` to `to`.
    pub fn squared_error(&self, from: [f64; 2], to: [f64; 2]) -> f64 {
        let q = self.apply(from);
        (q[0] - to[0]).powi(2) + (q[1] - to[1]).powi(2)
    }

    /// How far the similarity moves point `p`, pixels.
    pub fn displacement(&self, p: [f64; 2]) -> f64 {
        let q = self.apply(p);
        (q[0] - p[0]).hypot(q[1] - p[1])
    }
}

/// The squared errors left when one least-squares similarity per frame carries `count` points
/// from the first frame, `at(t, k)` giving point `k` at frame `t` where it is tracked: for each
/// frame `t` below `frames`, `each(t, points, errors)` with the points tracked at both frames
/// and each one's squared error. The one rule the automatic cut and the capture report share:
/// at the first frame, and at a frame with fewer than two such points, every error is 0 (the
/// identity, or a translation, carries them exactly).
pub fn residuals_from_first(
    frames: usize,
    count: usize,
    at: impl Fn(usize, usize) -> Option<[f64; 2]>,
    mut each: impl FnMut(usize, &[usize], &[f64]),
) {
    let start: Vec<(usize, [f64; 2])> = (0..count).filter_map(|k| at(0, k).map(|p| (k, p))).collect();
    let (mut here, mut from, mut to, mut errors) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for t in 0..frames {
        here.clear();
        from.clear();
        to.clear();
        errors.clear();
        for &(k, p) in &start {
            if let Some(q) = at(t, k) {
                here.push(k);
                from.push(p);
                to.push(q);
            }
        }
        match t > 0 && here.len() >= 2 {
            true => {
                let s = Similarity::fit(&from, &to).unwrap_or(Similarity::IDENTITY);
                errors.extend(from.iter().zip(&to).map(|(p, q)| s.squared_error(*p, *q)));
            }
            false => errors.resize(here.len(), 0.0),
        }
        each(t, &here, &errors);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fitted_similarity_carries_its_points_and_inverts() {
        let s = Similarity { a: 0.8, b: 0.6, tx: 2.0, ty: -1.0 };
        let from = [[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [3.0, 1.0]];
        let to: Vec<[f64; 2]> = from.iter().map(|&p| s.apply(p)).collect();
        let fitted = Similarity::fit(&from, &to).unwrap();
        for (p, q) in from.iter().zip(&to) {
            assert!(fitted.squared_error(*p, *q) < 1e-24);
        }
        let back = fitted.inverse().apply(s.apply([5.0, 7.0]));
        assert!((back[0] - 5.0).abs() < 1e-12 && (back[1] - 7.0).abs() < 1e-12);
        assert_eq!(Similarity::fit(&[], &[]), None);
    }

    #[test]
    fn residuals_follow_one_rule_for_first_frames_and_lone_points() {
        // At frame 1 three points shear (no similarity carries them) and a fourth, not tracked
        // at frame 0, is left out; at frame 2 only point 0 is tracked.
        let track: [[Option<[f64; 2]>; 4]; 3] = [
            [Some([0.0, 0.0]), Some([2.0, 0.0]), Some([0.0, 2.0]), None],
            [Some([0.0, 0.0]), Some([2.0, 0.0]), Some([1.0, 2.0]), Some([5.0, 5.0])],
            [Some([2.0, 0.0]), None, None, None],
        ];
        let mut seen = Vec::new();
        residuals_from_first(
            3,
            4,
            |t, k| track[t][k],
            |t, points, errors| {
                seen.push((t, points.to_vec(), errors.to_vec()));
            },
        );
        assert_eq!(seen[0], (0, vec![0, 1, 2], vec![0.0; 3]));
        let from = [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]];
        let to = [[0.0, 0.0], [2.0, 0.0], [1.0, 2.0]];
        let s = Similarity::fit(&from, &to).unwrap();
        let expected: Vec<f64> = from.iter().zip(&to).map(|(p, q)| s.squared_error(*p, *q)).collect();
        assert_eq!(seen[1], (1, vec![0, 1, 2], expected.clone()));
        assert!(expected.iter().sum::<f64>() > 0.1, "{expected:?}");
        assert_eq!(seen[2], (2, vec![0], vec![0.0]));
    }
}
