//! Reading back what `windcap scatter` needs of a bound plant (through the `openusd` crate):
//! its root prim, its timing and the skeleton asset it records in its `customData`.

use std::path::{Path, PathBuf};

use nalgebra::Matrix4;
use openusd::sdf::Value;

use crate::error::{Error, Result};
use crate::usd::tokens::{PLACEMENT_CUSTOM_DATA, SKELETON_CUSTOM_DATA};

/// A bound plant's root and timing.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantInfo {
    pub root: String,
    pub start_time_code: i64,
    pub frames: usize,
    pub fps: f64,
    /// The skeleton asset it was bound to, resolved against the plant's folder.
    pub skeleton: PathBuf,
    /// How that skeleton was placed on the mesh (baked into the plant's joints); the identity
    /// where the plant records none.
    pub world_from_skel: Matrix4<f64>,
}

/// Reads the bound plant at `path`.
pub fn read_plant_info(path: &Path) -> Result<PlantInfo> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let stage = crate::usd::read::open_stage(path)?;
    let root = stage.default_prim().ok_or_else(|| bad("the stage has no default prim".into()))?.as_str().to_string();
    let prim = stage.prim(format!("/{root}").as_str());
    let Some(Value::Dictionary(data)) = prim.custom_data().map_err(|e| bad(e.to_string()))? else {
        return Err(bad(format!("/{root} has no customData: is this a plant from windcap bind?")));
    };
    let Some(Value::String(skeleton)) = data.get(SKELETON_CUSTOM_DATA) else {
        return Err(bad(format!("/{root} records no {SKELETON_CUSTOM_DATA}: bind the plant with windcap bind")));
    };
    let world_from_skel = match data.get(PLACEMENT_CUSTOM_DATA) {
        None => Matrix4::identity(),
        Some(Value::Matrix4d(m)) => crate::usd::read::matrix(m),
        Some(_) => return Err(bad(format!("/{root}: its {PLACEMENT_CUSTOM_DATA} is not a matrix4d"))),
    };
    let (start_time_code, frames) = crate::usd::read::frame_range(&stage, path)?;
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    Ok(PlantInfo {
        root,
        start_time_code,
        frames,
        fps: stage.time_codes_per_second(),
        skeleton: dir.join(skeleton),
        world_from_skel,
    })
}
