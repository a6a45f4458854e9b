//! The batch manifest (`schemas/batch.schema.json`) as it is written: JSON, or TOML by its
//! `.toml` name; values such as frame ranges are parsed by their own types while it is read, so
//! a bad one is an error naming the manifest before any work starts.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::footage::FrameRange;
use crate::render::backend::RendererKind;
use crate::render::frames::FrameSpec;
use crate::render::scene::CameraMove;

/// The manifest (`schemas/batch.schema.json`), JSON, or TOML (`.toml`: the same fields, the
/// clips as `[[clips]]` tables).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub clips: Vec<ClipEntry>,
}

/// One clip and what to make of it; paths relative to the manifest's folder.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipEntry {
    /// Its folder's name under the output: letters, digits, `-` and `_`.
    pub name: String,
    pub clip: PathBuf,
    pub background: Option<PathBuf>,
    pub matte: Option<PathBuf>,
    /// `FIRST-LAST`, the clip's frame numbers.
    #[serde(default, deserialize_with = "parsed")]
    pub frames: Option<FrameRange>,
    pub plant_height_m: Option<f64>,
    #[serde(default)]
    pub meshes: Vec<PathBuf>,
    /// A seamless loop of about this many frames, the meshes bound to it.
    pub loop_frames: Option<usize>,
    pub render: Option<RenderEntry>,
}

/// The review render of the clip's first bound mesh.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderEntry {
    pub renderer: Option<RendererKind>,
    /// `FIRST-LAST[xSTEP]`, time codes.
    #[serde(default, deserialize_with = "parsed")]
    pub frames: Option<FrameSpec>,
    /// `WIDTHxHEIGHT`.
    #[serde(default, deserialize_with = "parsed")]
    pub resolution: Option<Resolution>,
    pub spp: Option<usize>,
    pub camera: Option<CameraMove>,
}

/// An image size, `WIDTHxHEIGHT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resolution(pub [usize; 2]);

impl std::str::FromStr for Resolution {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        s.split_once('x')
            .and_then(|(w, h)| Some(Resolution([w.parse().ok()?, h.parse().ok()?])))
            .ok_or_else(|| format!("'{s}' is not an image size WIDTHxHEIGHT (say 640x480)"))
    }
}

/// A manifest value written as text and parsed by its type's `FromStr`.
fn parsed<'de, D, T>(d: D) -> std::result::Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: std::str::FromStr<Err = String>,
{
    let text = Option::<String>::deserialize(d)?;
    text.map(|t| t.parse().map_err(serde::de::Error::custom)).transpose()
}

/// Reads and checks the manifest at `path`.
pub fn read_manifest(path: &Path) -> Result<Manifest> {
    let bad = |what: String| Error::invalid(path.display(), what);
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, "read", e))?;
    let toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let m: Manifest = match toml {
        true => toml::from_str(&text).map_err(|e| bad(format!("not a windcap batch manifest: {e}")))?,
        false => serde_json::from_str(&text).map_err(|e| bad(format!("not a windcap batch manifest: {e}")))?,
    };
    if m.format != "windcap-batch" || m.version != 1 {
        return Err(bad(format!("format '{}' version {}: windcap reads windcap-batch version 1", m.format, m.version)));
    }
    if m.clips.is_empty() {
        return Err(bad("the manifest lists no clips".into()));
    }
    let mut names = std::collections::BTreeSet::new();
    for c in &m.clips {
        let ok = !c.name.is_empty() && c.name.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_');
        if !ok {
            return Err(bad(format!("clip name '{}': use letters, digits, '-' and '_'", c.name)));
        }
        if !names.insert(c.name.as_str()) {
            return Err(bad(format!("clip name '{}' is given twice", c.name)));
        }
        if c.render.is_some() && c.meshes.is_empty() {
            return Err(bad(format!("clip '{}': a render needs a mesh to bind", c.name)));
        }
        if c.loop_frames.is_some_and(|n| n < 2) {
            return Err(bad(format!("clip '{}': loop_frames must be 2 or more", c.name)));
        }
    }
    Ok(m)
}
