//! Reading back what `windcap scatter` needs of a bound plant (through the `openusd` crate):
//! its root prim, its timing and the skeleton asset it records in its `customData`.

use std::path::{Path, PathBuf};

use openusd::sdf::Value;

use crate::error::{Error, Result};
use crate::usd::tokens::SKELETON_CUSTOM_DATA;

/// A bound plant's root and timing.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantInfo {
    pub root: String,
    pub start_time_code: i64,
    pub frames: usize,
    pub fps: f64,
    /// The skeleton asset it was bound to, resolved against the plant's folder.
    pub skeleton: PathBuf,
}

/// Reads the bound plant at `path`.
pub fn read_plant_info(path: &Path) -> Result<PlantInfo> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let stage = crate::usd::read::open_stage(path)?;
    let root = stage.default_prim().ok_or_else(|| bad("the stage has no default prim".into()))?.as_str().to_string();
    let prim = stage.prim(format!("/{root}").as_str());
    let skeleton = match prim.custom_data().map_err(|e| bad(e.to_string()))? {
        Some(Value::Dictionary(d)) => match d.get(SKELETON_CUSTOM_DATA) {
            Some(Value::String(s)) => s.clone(),
            _ => {
                return Err(bad(format!(
                    "/{root} records no {SKELETON_CUSTOM_DATA}: bind the plant with windcap bind"
                )));
            }
        },
        _ => return Err(bad(format!("/{root} has no customData: is this a plant from windcap bind?"))),
    };
    let (start, end) = (stage.start_time_code(), stage.end_time_code());
    if !(end >= start && end - start < 1e7 && start.fract() == 0.0) {
        return Err(bad(format!("the stage's time codes run from {start} to {end}")));
    }
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    Ok(PlantInfo {
        root,
        start_time_code: start as i64,
        frames: (end - start) as usize + 1,
        fps: stage.time_codes_per_second(),
        skeleton: dir.join(skeleton),
    })
}
