//! The plane-edits file `--plane-edits` reads (schema `schemas/plane-edits.schema.json`): per
//! branch joint, an angle to turn its motion plane by (the paper's manual 3D edit).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::skeleton::animation::PlaneEdit;

/// The identifier in a plane-edits file's `format` field.
pub const PLANE_EDITS_FORMAT: &str = "windcap-plane-edits";

/// A plane-edits file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlaneEditsFile {
    pub format: String,
    pub version: u32,
    /// The clip frame (0 is the first) at which the edited planes are turned.
    pub frame: usize,
    pub edits: Vec<PlaneEditEntry>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlaneEditEntry {
    /// A branch joint's path token, as `skeleton.json` names it.
    pub joint: String,
    /// How far to turn the branch's motion plane about the branch, degrees.
    pub angle_deg: f64,
}

/// Reads a plane-edits file.
pub fn read_plane_edits(path: &Path) -> Result<Vec<PlaneEdit>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "read", e))?;
    let file: PlaneEditsFile = serde_json::from_slice(&bytes)
        .map_err(|e| Error::invalid(path.display(), format!("not a windcap plane-edits file: {e}")))?;
    if file.format != PLANE_EDITS_FORMAT {
        return Err(Error::invalid(
            path.display(),
            format!("format is '{}', expected '{PLANE_EDITS_FORMAT}'", file.format),
        ));
    }
    file.edits
        .iter()
        .map(|e| {
            if !e.angle_deg.is_finite() {
                return Err(Error::invalid(
                    path.display(),
                    format!("joint {}: angle {} is not a number", e.joint, e.angle_deg),
                ));
            }
            Ok(PlaneEdit { joint: e.joint.clone(), angle_rad: e.angle_deg.to_radians(), frame: file.frame })
        })
        .collect()
}
