//! The capture report's headline, as `extract` prints it: what was used, how well the rig
//! reproduces the footage, and each concern on a line of its own.

use crate::report::{Report, percent};

impl std::fmt::Display for Report {
    /// The headline: what was used, and how well the rig reproduces the footage.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (r, g) = (&self.fidelity.rig, &self.fidelity.group_similarity);
        write!(
            f,
            "report: a {} capture: {} features used ({} complete, {} partial), {} static rejected, {}; \
             the rig explains {} of the motion, {} of what one rigid plant leaves (a free similarity per group: {}, {}); {:.2} px RMS",
            self.grade,
            self.features.used,
            self.features.complete,
            self.features.partial,
            self.features.static_rejected,
            if self.camera.stabilized {
                format!("camera motion {:.2} px RMS removed", self.camera.rms_px)
            } else {
                "camera still".to_string()
            },
            percent(r.explained),
            percent(r.beyond_one_similarity),
            percent(g.explained),
            percent(g.beyond_one_similarity),
            r.rms_px
        )?;
        for c in &self.concerns {
            write!(f, "\nreport: {c}")?;
        }
        Ok(())
    }
}
