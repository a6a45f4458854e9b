//! The one in-memory mesh model every importer fills and every writer reads: meshes in scene
//! space (their transforms composed), polygons as counts and indices, and per-point normals and
//! UVs, as USD's `Mesh` with `vertex` interpolation holds them.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A surface material: what the bind stage carries over to UsdPreviewSurface and glTF.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    /// Base colour, linear RGB.
    pub base_color: [f32; 3],
    /// The base-colour texture.
    pub base_color_texture: Option<Image>,
    /// Opacity where no texture gives it (glTF's base-colour alpha, MTL's `d`): 1 is opaque.
    pub opacity: f32,
    /// Where a texture gives the opacity.
    pub opacity_texture: Option<OpacityTexture>,
    /// How the opacity cuts the surface out or blends it.
    pub alpha_mode: AlphaMode,
    /// Seen from both sides (leaf cards), not culled from behind.
    pub double_sided: bool,
    /// A tangent-space normal map (glTF's `normalTexture`, MTL's `norm`, UsdPreviewSurface's
    /// `normal`), in the same UVs.
    pub normal_texture: Option<Image>,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            name: String::new(),
            base_color: [0.8; 3],
            base_color_texture: None,
            opacity: 1.0,
            opacity_texture: None,
            alpha_mode: AlphaMode::Opaque,
            double_sided: false,
            normal_texture: None,
        }
    }
}

/// Where a material's opacity comes from when a texture gives it.
#[derive(Debug, Clone, PartialEq)]
pub enum OpacityTexture {
    /// The base-colour texture's alpha (glTF, UsdPreviewSurface's `outputs:a`).
    BaseColorAlpha,
    /// A texture of its own (MTL's `map_d`): its alpha where it has one, else its first channel.
    Own(Image),
}

/// An image a material uses: a file (resolved against the asset's folder), or bytes the asset
/// holds itself (a GLB's buffer, a data URI), written out as a file beside whatever refers to
/// it (see [`crate::mesh::images`]).
#[derive(Clone, PartialEq)]
pub enum Image {
    File(PathBuf),
    /// `name` is the file name it is written out as.
    Embedded {
        name: String,
        bytes: std::sync::Arc<[u8]>,
    },
}

impl std::fmt::Debug for Image {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Image::File(p) => write!(f, "File({})", p.display()),
            Image::Embedded { name, bytes } => write!(f, "Embedded({name}, {} bytes)", bytes.len()),
        }
    }
}

impl From<PathBuf> for Image {
    fn from(p: PathBuf) -> Self {
        Image::File(p)
    }
}

impl From<&str> for Image {
    fn from(p: &str) -> Self {
        Image::File(p.into())
    }
}

impl Image {
    /// The file, when it is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Image::File(p) => Some(p),
            Image::Embedded { .. } => None,
        }
    }

    /// The file name it has or is written out as.
    pub fn file_name(&self) -> String {
        match self {
            Image::File(p) => p.file_name().map_or_else(|| "image.png".into(), |n| n.to_string_lossy().into_owned()),
            Image::Embedded { name, .. } => name.clone(),
        }
    }

    /// Its encoded bytes (PNG, JPEG).
    pub fn bytes(&self) -> Result<std::borrow::Cow<'_, [u8]>> {
        match self {
            Image::File(p) => std::fs::read(p).map(Into::into).map_err(|e| Error::io(p, "read the texture", e)),
            Image::Embedded { bytes, .. } => Ok(std::borrow::Cow::Borrowed(bytes)),
        }
    }

    /// Whether it has an alpha channel (read from its header); `false` when unreadable.
    pub fn has_alpha(&self) -> bool {
        use image::ImageDecoder as _;
        let Ok(bytes) = self.bytes() else { return false };
        let reader = image::ImageReader::new(std::io::Cursor::new(&bytes[..])).with_guessed_format();
        reader.ok().and_then(|r| r.into_decoder().ok()).is_some_and(|d| d.color_type().has_alpha())
    }

    /// The decoded image; an error names the file (or the embedded image) and the problem.
    pub fn decode(&self) -> Result<image::DynamicImage> {
        let bytes = self.bytes()?;
        let name = match self {
            Image::File(p) => p.display().to_string(),
            Image::Embedded { name, .. } => format!("the embedded image {name}"),
        };
        image::load_from_memory(&bytes).map_err(|e| Error::invalid(name, format!("not a readable texture: {e}")))
    }
}

/// How a material's opacity applies (glTF's `alphaMode`; UsdPreviewSurface's
/// `opacityThreshold`, above 0 for a cut-out).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlphaMode {
    /// Opacity ignored.
    Opaque,
    /// Cut out where the opacity is below `cutoff`, opaque elsewhere (leaf cards).
    Mask { cutoff: f32 },
    /// Blended by the opacity.
    Blend,
}

impl AlphaMode {
    /// How an importer reads a material that gives no mode of its own: a cut-out at `cutoff`
    /// where there is one, else blended where anything makes it less than opaque (`translucent`).
    pub fn from_cutoff(cutoff: Option<f32>, translucent: bool) -> AlphaMode {
        match cutoff {
            Some(cutoff) => AlphaMode::Mask { cutoff },
            None if translucent => AlphaMode::Blend,
            None => AlphaMode::Opaque,
        }
    }
}

impl Material {
    /// Every image the material uses: its colour texture, its normal map, its own opacity map.
    pub fn images(&self) -> impl Iterator<Item = &Image> {
        let own = match &self.opacity_texture {
            Some(OpacityTexture::Own(i)) => Some(i),
            _ => None,
        };
        [self.base_color_texture.as_ref(), self.normal_texture.as_ref(), own].into_iter().flatten()
    }

    /// [`Material::images`], to change.
    pub fn images_mut(&mut self) -> impl Iterator<Item = &mut Image> {
        let own = match &mut self.opacity_texture {
            Some(OpacityTexture::Own(i)) => Some(i),
            _ => None,
        };
        [self.base_color_texture.as_mut(), self.normal_texture.as_mut(), own].into_iter().flatten()
    }

    /// The cut-out threshold of a masked material.
    pub fn cutoff(&self) -> Option<f32> {
        match self.alpha_mode {
            AlphaMode::Mask { cutoff } => Some(cutoff),
            _ => None,
        }
    }
}

/// One polygon mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    pub name: String,
    pub points: Vec<[f32; 3]>,
    /// Corners of each polygon.
    pub face_vertex_counts: Vec<u32>,
    /// Point indices of every polygon's corners, polygon after polygon.
    pub face_vertex_indices: Vec<u32>,
    /// Per point.
    pub normals: Option<Vec<[f32; 3]>>,
    /// Per point.
    pub uvs: Option<Vec<[f32; 2]>>,
    pub material: Option<Material>,
    /// Per point, the rigid piece it belongs to (each instance of a point instancer's
    /// prototype): every piece binds wholly to the bone nearest it, and moves rigidly.
    pub rigid_pieces: Option<Vec<u32>>,
    /// The mesh (an index into the model's) this one hangs from in the file's own hierarchy:
    /// the first mesh of the nearest glTF node above its node that has one, or of the nearest
    /// USD prim above the prim holding it that holds one. A plant exported a mesh per branch
    /// says so which branch grows from which.
    pub parent: Option<usize>,
}

/// The meshes of one file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Model {
    pub meshes: Vec<Mesh>,
}

impl Mesh {
    /// Checks the mesh holds together: finite points, polygons of 3 corners or more whose
    /// counts add up, indices in range, per-point attributes of the right length.
    pub fn validate(&self, file: &Path) -> Result<()> {
        let bad = |what: String| Error::invalid(file.display(), format!("mesh '{}': {what}", self.name));
        if let Some(i) = self.points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(bad(format!("point {i} is {:?}, not a finite position", self.points[i])));
        }
        if let Some(c) = self.face_vertex_counts.iter().find(|&&c| c < 3) {
            return Err(bad(format!("a polygon has {c} corner(s)")));
        }
        let corners: u64 = self.face_vertex_counts.iter().map(|&c| c as u64).sum();
        if corners != self.face_vertex_indices.len() as u64 {
            return Err(bad(format!(
                "the polygons have {corners} corners but {} indices are given",
                self.face_vertex_indices.len()
            )));
        }
        if let Some(&i) = self.face_vertex_indices.iter().find(|&&i| i as usize >= self.points.len()) {
            return Err(bad(format!("index {i} is out of range for {} points", self.points.len())));
        }
        let lengths = [
            ("normals", self.normals.as_ref().map(Vec::len)),
            ("uvs", self.uvs.as_ref().map(Vec::len)),
            ("rigid piece numbers", self.rigid_pieces.as_ref().map(Vec::len)),
        ];
        for (what, len) in lengths {
            if let Some(len) = len.filter(|&l| l != self.points.len()) {
                return Err(bad(format!("{len} {what} for {} points", self.points.len())));
            }
        }
        Ok(())
    }

    /// Every polygon's corners, in order.
    pub fn polygons(&self) -> impl Iterator<Item = &[u32]> {
        polygons(&self.face_vertex_counts, &self.face_vertex_indices)
    }

    /// Every polygon fanned into triangles from its first corner, in order.
    pub fn triangles(&self) -> Vec<[u32; 3]> {
        let mut triangles = Vec::with_capacity(self.triangle_count());
        for f in self.polygons() {
            triangles.extend((1..f.len().saturating_sub(1)).map(|k| [f[0], f[k], f[k + 1]]));
        }
        triangles
    }

    /// The number of triangles once every polygon is fanned.
    pub fn triangle_count(&self) -> usize {
        self.face_vertex_counts.iter().map(|&c| c as usize - 2).sum()
    }
}

impl Model {
    /// Validates every mesh, and that there is at least one point and one face.
    pub fn validate(&self, file: &Path) -> Result<()> {
        if self.meshes.iter().all(|m| m.points.is_empty()) {
            return Err(Error::invalid(file.display(), "the file holds no mesh with points"));
        }
        if self.meshes.iter().all(|m| m.face_vertex_counts.is_empty()) {
            return Err(Error::invalid(
                file.display(),
                "the file holds no faces, only points: windcap binds and renders surfaces",
            ));
        }
        self.meshes.iter().try_for_each(|m| m.validate(file))?;
        for (i, m) in self.meshes.iter().enumerate() {
            if m.parent.is_some_and(|p| p >= i) {
                return Err(Error::invalid(
                    file.display(),
                    format!("mesh '{}': its parent mesh {:?} does not come before it", m.name, m.parent),
                ));
            }
        }
        Ok(())
    }

    /// The axis-aligned bounds of every point: (min, max).
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        crate::bounds::Bounds::of_f32(self.meshes.iter().flat_map(|m| &m.points)).to_f32()
    }

    pub fn point_count(&self) -> usize {
        self.meshes.iter().map(|m| m.points.len()).sum()
    }
}

thread_local! {
    static GUARDED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs a third-party parser, turning a panic inside it into an error naming the file: the
/// importers validate what they are given, but a parser's own bugs must not take windcap down,
/// nor print a panic message over its own clear error.
pub fn guarded<T>(file: &Path, parse: impl FnOnce() -> Result<T>) -> Result<T> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !GUARDED.with(std::cell::Cell::get) {
                default(info);
            }
        }));
    });
    let was = GUARDED.with(|g| g.replace(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(parse));
    GUARDED.with(|g| g.set(was));
    result.unwrap_or_else(|_| Err(Error::invalid(file.display(), "the file is malformed (its parser gave up)")))
}

/// Every polygon's corners, polygon after polygon, from a mesh's face vertex counts and indices.
pub fn polygons<'a>(counts: &'a [u32], indices: &'a [u32]) -> impl Iterator<Item = &'a [u32]> {
    counts.iter().scan(0usize, move |at, &c| {
        let f = &indices[*at..*at + c as usize];
        *at += c as usize;
        Some(f)
    })
}

/// A polygon's sides: each corner and the next, the last and the first.
pub fn sides(polygon: &[u32]) -> impl Iterator<Item = (u32, u32)> + '_ {
    (0..polygon.len()).map(move |k| (polygon[k], polygon[(k + 1) % polygon.len()]))
}

/// The distance from `p` to the segment `a`-`b`.
pub fn segment_distance(p: &nalgebra::Vector3<f64>, a: &nalgebra::Vector3<f64>, b: &nalgebra::Vector3<f64>) -> f64 {
    let ab = b - a;
    let t = if ab.norm_squared() > 0.0 { ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).norm()
}

/// Each point's connected piece (the smallest point index in it), by union-find over polygons.
pub fn pieces(n: usize, counts: &[u32], indices: &[u32]) -> Vec<usize> {
    let mut sets = crate::unionfind::UnionFind::new(n);
    for face in polygons(counts, indices) {
        for w in face.windows(2) {
            sets.union(w[0] as usize, w[1] as usize);
        }
    }
    sets.roots()
}

/// The meshes as one: points and polygons concatenated, normals and UVs kept where every mesh
/// has them, the first material.
pub fn merge(meshes: &[Mesh]) -> Mesh {
    let mut out = Mesh {
        name: meshes.first().map_or("mesh".into(), |m| m.name.clone()),
        normals: meshes.iter().all(|m| m.normals.is_some()).then(Vec::new),
        uvs: meshes.iter().all(|m| m.uvs.is_some()).then(Vec::new),
        material: meshes.first().and_then(|m| m.material.clone()),
        ..Mesh::default()
    };
    for m in meshes {
        let base = out.points.len() as u32;
        out.points.extend(&m.points);
        out.face_vertex_counts.extend(&m.face_vertex_counts);
        out.face_vertex_indices.extend(m.face_vertex_indices.iter().map(|i| i + base));
        if let (Some(o), Some(n)) = (out.normals.as_mut(), &m.normals) {
            o.extend(n);
        }
        if let (Some(o), Some(u)) = (out.uvs.as_mut(), &m.uvs) {
            o.extend(u);
        }
    }
    out
}
