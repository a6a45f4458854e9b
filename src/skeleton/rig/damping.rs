//! Levenberg-Marquardt's damping of the rig solvers' normal equations ([`super::solve`]).

use nalgebra::DMatrix;

/// Levenberg-Marquardt's damping: lowered after a step that lowers the cost, raised after one
/// that does not.
pub(super) struct Damping(pub(super) f64);

impl Damping {
    pub(super) fn new() -> Self {
        Damping(1e-4)
    }

    /// Whether to take a step from the cost `current` to `tried`, and whether the search is
    /// over (the step gained next to nothing, or no damping finds a lower cost).
    pub(super) fn judge(&mut self, current: f64, tried: f64) -> (bool, bool) {
        if tried < current {
            self.0 = (self.0 * 0.3).max(1e-9);
            (true, current - tried <= 1e-12 * tried.max(1e-300))
        } else {
            self.0 *= 10.0;
            (false, self.0 > 1e8)
        }
    }
}

/// Damps normal equations (Levenberg-Marquardt) and floors their diagonal at a millionth of
/// its mean, so a turn nothing measures (a tilt of a branch in the image plane) stays put
/// rather than making them singular.
pub(super) fn condition(a: &mut DMatrix<f64>, damping: f64) {
    let n = a.nrows();
    let floor = 1e-6 * (0..n).map(|i| a[(i, i)]).sum::<f64>() / n.max(1) as f64 + 1e-15;
    for i in 0..n {
        a[(i, i)] = a[(i, i)] * (1.0 + damping) + floor;
    }
}
