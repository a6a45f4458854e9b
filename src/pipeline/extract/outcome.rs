//! What each capture command reports to a script (`--json`, `schemas/run.schema.json`): its
//! outputs, counts and warnings.

use serde_json::json;

use super::{ClusterSummary, EXTRACT_FILES, ExtractSummary, MaskSummary, SkeletonSummary, TrackSummary};
use crate::pipeline::outcome::{Outcome, Summary, files_in, outcome};

impl Summary for MaskSummary {
    fn outcome(&self) -> Outcome {
        let r = &self.report;
        let counts = json!({ "frames": r.frames, "coverage": r.coverage, "background": r.background });
        outcome("mask", files_in(&self.out, &["mask.json", "masks", "masked"]), counts)
    }
}

impl Summary for TrackSummary {
    fn outcome(&self) -> Outcome {
        let t = &self.tracks;
        let counts = json!({
            "frames": t.frames,
            "features": t.features.len(),
            "moving_features": t.moving_tracks().count(),
            "requested": t.requested,
            "candidates": t.candidates,
            "still": t.still,
            "noise_px": t.noise_px,
        });
        let mut outputs = vec![self.file.clone()];
        outputs.extend(self.overlays.clone());
        Outcome { warnings: self.warning().into_iter().collect(), ..outcome("track", outputs, counts) }
    }
}

impl Summary for ClusterSummary {
    fn outcome(&self) -> Outcome {
        let h = &self.hierarchy;
        let counts = json!({
            "features": h.features.len(),
            "groups": h.cuts.first().map_or(0, |c| c.groups),
            "levels_of_detail": h.cuts.len(),
            "rejected_frames": h.rejected_frames.len(),
            "velocity_frames": h.frame_means.len(),
            "cut_reason": h.cut_reason,
        });
        let folder = crate::pipeline::folder_of(&self.file);
        outcome("cluster", files_in(&folder, &["hierarchy.json", "dendrogram.svg", "groups.png"]), counts)
    }
}

impl Summary for SkeletonSummary {
    fn outcome(&self) -> Outcome {
        let r = &self.report;
        let counts = json!({
            "groups": self.groups,
            "joints": self.joints,
            "levels_of_detail": self.variants,
            "units_per_pixel": self.units_per_pixel,
            "grade": r.grade,
            "explained": r.fidelity.rig.explained,
            "beyond_one_similarity": r.fidelity.rig.beyond_one_similarity,
            "group_similarity_beyond_one_similarity": r.fidelity.group_similarity.beyond_one_similarity,
        });
        let folder = crate::pipeline::folder_of(&self.file);
        let files = files_in(&folder, &["skeleton.usda", "skeleton.json", "skeleton.png", "report.json", "report.png"]);
        Outcome { warnings: self.warnings.clone(), ..outcome("skeleton", files, counts) }
    }
}

impl Summary for ExtractSummary {
    fn outcome(&self) -> Outcome {
        let stages = [self.track.outcome(), self.cluster.outcome(), self.skeleton.outcome()];
        let counts = json!({
            "track": stages[0].counts,
            "cluster": stages[1].counts,
            "skeleton": stages[2].counts,
        });
        let warnings = stages.iter().flat_map(|s| s.warnings.clone()).collect();
        Outcome { warnings, ..outcome("extract", files_in(&self.out, &EXTRACT_FILES), counts) }
    }
}
