//! The rigid transform every joint pose is (rotate, then translate), and the similarity parts
//! of a placement matrix.

use nalgebra::{Matrix4, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid transform: rotate, then translate. In `skeleton.json` it is a translation and a
/// rotation quaternion `[w, x, y, z]` (real part first, as `.usda` writes them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(into = "Trs", from = "Trs")]
pub struct Transform {
    pub translation: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
}

/// A transform as `skeleton.json` writes it.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Trs {
    translation: [f64; 3],
    /// `[w, x, y, z]`.
    rotation: [f64; 4],
}

impl From<Transform> for Trs {
    fn from(t: Transform) -> Self {
        let q = t.rotation.quaternion();
        Self { translation: [t.translation.x, t.translation.y, t.translation.z], rotation: [q.w, q.i, q.j, q.k] }
    }
}

impl From<Trs> for Transform {
    /// The rotation is taken as written (windcap writes unit quaternions; readers check them).
    fn from(t: Trs) -> Self {
        let [w, x, y, z] = t.rotation;
        Transform {
            translation: Vector3::from(t.translation),
            rotation: UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
        }
    }
}

impl Transform {
    pub fn identity() -> Self {
        Self { translation: Vector3::zeros(), rotation: UnitQuaternion::identity() }
    }

    /// `self * local`: `local` applied first.
    pub fn then_local(&self, local: &Transform) -> Transform {
        Transform {
            translation: self.translation + self.rotation * local.translation,
            rotation: self.rotation * local.rotation,
        }
    }

    /// The matrix (column vectors) of this transform.
    pub fn matrix(&self) -> Matrix4<f64> {
        self.rotation.to_homogeneous().append_translation(&self.translation)
    }

    /// Whether every number is finite and the rotation a unit quaternion.
    pub fn is_sound(&self) -> bool {
        let q = self.rotation.quaternion();
        let finite = self.translation.iter().chain(q.coords.iter()).all(|x| x.is_finite());
        finite && (q.norm() - 1.0).abs() < 1e-6
    }
}

/// The scale, rotation and translation of the similarity `m` (column vectors); `None` when `m`
/// is not one (a shear, an uneven scale, a reflection, a projective row).
pub fn similarity_parts(m: &Matrix4<f64>) -> Option<(f64, UnitQuaternion<f64>, Vector3<f64>)> {
    let linear = m.fixed_view::<3, 3>(0, 0).into_owned();
    let scale = linear.determinant().cbrt();
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if !(scale.is_finite() && scale > 0.0) || bottom != [0.0, 0.0, 0.0, 1.0] {
        return None;
    }
    let r = linear / scale;
    if (r.transpose() * r - nalgebra::Matrix3::identity()).abs().max() > 1e-6 {
        return None;
    }
    let rotation = UnitQuaternion::from_matrix(&r);
    Some((scale, rotation, Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)])))
}
