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
