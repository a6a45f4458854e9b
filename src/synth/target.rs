//! The target plant: a procedural shrub mesh to bind an extracted skeleton to, different in
//! structure from the filmed one (the paper's target was a program-generated, rather isotropic
//! shrub): every branch splits into three, turned by the golden angle about its parent, into
//! tapered tubes, and the outer branches carry leaf cards with UVs, each card its own piece.
//! Y up, metres, the trunk base at the origin.
//!
//! Its materials are a production plant's: textured bark with a normal map, and double-sided
//! leaf cards whose RGBA texture's alpha cuts the leaf out of the card (a cut-out at one half).
//! The images are generated here and held in the model; writers put them beside their files.

use nalgebra::{Rotation3, Unit, Vector3};
use rand::{RngExt, SeedableRng};

use crate::error::{Error, Result};
use crate::mesh::{AlphaMode, Image, Material, Mesh, Model, OpacityTexture};

/// The target shrub's parameters.
#[derive(Debug, Clone)]
pub struct TargetOptions {
    /// Branch generations above the trunk.
    pub levels: usize,
    /// Roughly how many triangles to make; the leaf count follows from it.
    pub triangles: usize,
    /// Height of the trunk segment, metres; the whole shrub is about 2.4 times as tall.
    pub trunk_m: f64,
    pub seed: u64,
}

impl Default for TargetOptions {
    fn default() -> Self {
        Self { levels: 4, triangles: 20_000, trunk_m: 0.2, seed: 3 }
    }
}

const SIDES: usize = 8;
const RINGS: usize = 4;

struct Branch {
    start: Vector3<f64>,
    end: Vector3<f64>,
    radius: (f64, f64),
    level: usize,
}

fn grow(o: &TargetOptions) -> Vec<Branch> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut out = vec![Branch {
        start: Vector3::zeros(),
        end: Vector3::new(0.0, o.trunk_m, 0.0),
        radius: (0.012, 0.009),
        level: 0,
    }];
    let mut frontier = vec![0usize];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(o.seed);
    for level in 1..=o.levels {
        let mut next = Vec::new();
        for &p in &frontier {
            let (start, axis, r) = {
                let b = &out[p];
                (b.end, (b.end - b.start).normalize(), b.radius.1)
            };
            let length = (out[p].end - out[p].start).norm() * 0.78;
            let side = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::z() };
            let perpendicular = axis.cross(&side).normalize();
            for k in 0..3 {
                let turn = Rotation3::from_axis_angle(
                    &Unit::new_normalize(axis),
                    golden * (3 * level + k) as f64 + rng.random::<f64>() * 0.4,
                );
                let tilt_axis = Unit::new_normalize(turn * perpendicular);
                let tilt = 0.55 + 0.25 * rng.random::<f64>();
                let dir = Rotation3::from_axis_angle(&tilt_axis, tilt) * axis;
                // Keep growing upwards and outwards rather than down into the ground.
                let dir = (dir + Vector3::new(0.0, 0.35, 0.0)).normalize();
                out.push(Branch { start, end: start + dir * length, radius: (r, r * 0.7), level });
                next.push(out.len() - 1);
            }
        }
        frontier = next;
    }
    out
}

/// Makes the target shrub: a `bark` mesh of tubes and a `leaves` mesh of cards.
pub fn make_target(o: &TargetOptions) -> Result<Model> {
    make_target_parts(o).map(|(model, _)| model)
}

/// The target shrub with its leaves as a point instancer: the `bark` mesh, and the leaf
/// prototypes (one card per width of [`LEAF_WIDTHS`], with the leaves' material) with every
/// card's prototype and placement. Expanded, the instances are [`make_target`]'s `leaves`.
pub fn make_target_instanced(o: &TargetOptions) -> Result<(Model, Vec<Mesh>, Vec<LeafCard>)> {
    let (mut model, cards) = make_target_parts(o)?;
    let leaves = model.meshes.pop().expect("bark and leaves");
    let prototypes = LEAF_WIDTHS
        .iter()
        .enumerate()
        .map(|(k, &width)| {
            let corners = card_corners(width);
            Mesh {
                name: format!("leaf{k}"),
                points: corners.iter().map(|([x, y], _)| [*x as f32, *y as f32, 0.0]).collect(),
                face_vertex_counts: vec![3, 3],
                face_vertex_indices: vec![0, 1, 2, 0, 2, 3],
                normals: Some(vec![[0.0, 0.0, 1.0]; 4]),
                uvs: Some(corners.iter().map(|(_, uv)| *uv).collect()),
                material: leaves.material.clone(),
                rigid_pieces: None,
                parent: None,
            }
        })
        .collect();
    Ok((model, prototypes, cards))
}

fn make_target_parts(o: &TargetOptions) -> Result<(Model, Vec<LeafCard>)> {
    if o.levels == 0 || o.levels > 7 {
        return Err(Error::option("levels", format!("{} branch generations; give 1 to 7", o.levels)));
    }
    if !(1_000..=20_000_000).contains(&o.triangles) {
        return Err(Error::option("triangles", format!("{}; give 1,000 to 20,000,000", o.triangles)));
    }
    let branches = grow(o);
    let mut bark = Mesh {
        name: "bark".into(),
        normals: Some(Vec::new()),
        uvs: Some(Vec::new()),
        material: Some(Material {
            name: "bark".into(),
            base_color: [0.23, 0.14, 0.08],
            base_color_texture: Some(png("bark.png", bark_texture(o.seed).into())?),
            normal_texture: Some(png("bark_normal.png", bark_normal_map().into())?),
            ..Material::default()
        }),
        ..Mesh::default()
    };
    for b in &branches {
        let axis = (b.end - b.start).normalize();
        let side = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::z() };
        let u = axis.cross(&side).normalize();
        let v = axis.cross(&u);
        let base = bark.points.len() as u32;
        for ring in 0..=RINGS {
            let f = ring as f64 / RINGS as f64;
            let centre = b.start + (b.end - b.start) * f;
            let r = b.radius.0 + (b.radius.1 - b.radius.0) * f;
            for s in 0..SIDES {
                let a = std::f64::consts::TAU * s as f64 / SIDES as f64;
                let n = u * a.cos() + v * a.sin();
                let p = centre + n * r;
                bark.points.push([p.x as f32, p.y as f32, p.z as f32]);
                bark.normals.as_mut().expect("set").push([n.x as f32, n.y as f32, n.z as f32]);
                bark.uvs.as_mut().expect("set").push([s as f32 / SIDES as f32, f as f32]);
            }
        }
        for ring in 0..RINGS as u32 {
            for s in 0..SIDES as u32 {
                let (a, b2) = (ring * SIDES as u32 + s, ring * SIDES as u32 + (s + 1) % SIDES as u32);
                bark.face_vertex_counts.push(4);
                bark.face_vertex_indices.extend([
                    base + a,
                    base + b2,
                    base + b2 + SIDES as u32,
                    base + a + SIDES as u32,
                ]);
            }
        }
    }
    let bark_triangles = bark.triangle_count();
    let outer: Vec<&Branch> = branches.iter().filter(|b| b.level + 1 >= o.levels).collect();
    let cards = o.triangles.saturating_sub(bark_triangles).max(2 * outer.len()) / 2;
    let mut leaves = Mesh {
        name: "leaves".into(),
        normals: Some(Vec::new()),
        uvs: Some(Vec::new()),
        // Leaf cards, seen from both sides, the leaf cut out of each by its texture's alpha.
        material: Some(Material {
            name: "leaf".into(),
            base_color: [0.16, 0.42, 0.09],
            base_color_texture: Some(png("leaf.png", leaf_texture().into())?),
            opacity_texture: Some(OpacityTexture::BaseColorAlpha),
            alpha_mode: AlphaMode::Mask { cutoff: LEAF_CUTOFF },
            double_sided: true,
            ..Material::default()
        }),
        ..Mesh::default()
    };
    let cards = leaf_cards(o, &outer, cards);
    for card in &cards {
        let base = leaves.points.len() as u32;
        let (t, normal) = (card.transform(), card.rotation * Vector3::z());
        for ([x, y], uv) in card_corners(LEAF_WIDTHS[card.prototype]) {
            let p = t * nalgebra::Vector4::new(x, y, 0.0, 1.0);
            leaves.points.push([p.x as f32, p.y as f32, p.z as f32]);
            leaves.normals.as_mut().expect("set").push([normal.x as f32, normal.y as f32, normal.z as f32]);
            leaves.uvs.as_mut().expect("set").push(uv);
        }
        leaves.face_vertex_counts.extend([3, 3]);
        leaves.face_vertex_indices.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    Ok((Model { meshes: vec![bark, leaves] }, cards))
}

/// The leaf prototypes' widths, metres: every card is one of them, its length scaled.
pub const LEAF_WIDTHS: [f64; 3] = [0.017, 0.02, 0.023];
/// A leaf prototype's length before its card's scale, metres.
pub const LEAF_LENGTH: f64 = 0.05;

/// One leaf card: which prototype, where its stalk is, how it is turned (the prototype's x
/// across the leaf, y along it to the tip, z its face) and how much longer or shorter it is.
#[derive(Debug, Clone, Copy)]
pub struct LeafCard {
    pub prototype: usize,
    pub at: Vector3<f64>,
    pub rotation: nalgebra::UnitQuaternion<f64>,
    /// Along the leaf (y).
    pub stretch: f64,
}

impl LeafCard {
    /// The card's transform from its prototype's space, as USD's point instancer composes
    /// one: scaled, then turned, then moved.
    pub fn transform(&self) -> nalgebra::Matrix4<f64> {
        nalgebra::Matrix4::new_translation(&self.at)
            * self.rotation.to_homogeneous()
            * nalgebra::Matrix4::new_nonuniform_scaling(&Vector3::new(1.0, self.stretch, 1.0))
    }
}

/// A prototype card `width` wide, its corners (x, y) and UVs, stalk at y = 0, the tip at
/// `LEAF_LENGTH`: lower left, lower right, upper right, upper left.
pub fn card_corners(width: f64) -> [([f64; 2], [f32; 2]); 4] {
    let (a, l) = (width / 2.0, LEAF_LENGTH);
    [([-a, 0.0], [0.0, 0.0]), ([a, 0.0], [1.0, 0.0]), ([a, l], [1.0, 1.0]), ([-a, l], [0.0, 1.0])]
}

/// The shrub's leaf cards on its outer branches, as the seed places them.
fn leaf_cards(o: &TargetOptions, outer: &[&Branch], cards: usize) -> Vec<LeafCard> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(o.seed ^ 0x5eed);
    (0..cards)
        .map(|k| {
            let b = outer[k % outer.len()];
            let along = 0.25 + 0.75 * rng.random::<f64>();
            let at = b.start + (b.end - b.start) * along;
            let axis = (b.end - b.start).normalize();
            let out_dir = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.2, rng.random::<f64>() - 0.5);
            let out_dir = (out_dir - axis * out_dir.dot(&axis)).try_normalize(1e-9).unwrap_or(Vector3::x());
            let blade = (out_dir * 0.8 + axis * 0.6).normalize();
            let across = blade.cross(&axis).try_normalize(1e-9).unwrap_or(Vector3::z());
            let face = across.cross(&blade).normalize();
            let basis = nalgebra::Matrix3::from_columns(&[across, blade, face]);
            let rotation =
                nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(basis));
            let length = 0.045 + 0.01 * rng.random::<f64>();
            LeafCard { prototype: k % LEAF_WIDTHS.len(), at, rotation, stretch: length / LEAF_LENGTH }
        })
        .collect()
}

/// The leaf cards' alpha cut-out threshold.
pub const LEAF_CUTOFF: f32 = 0.5;

/// `image` encoded as a PNG held in the model as `name`.
fn png(name: &str, image: image::DynamicImage) -> Result<Image> {
    let bytes = crate::mesh::images::png_bytes(&image, format!("the generated texture {name}"))?;
    Ok(Image::Embedded { name: name.into(), bytes: bytes.into() })
}

/// How much of the card's width the leaf fills at `v` along it (0 at the stalk, 1 at the
/// tip): an ovate blade, widest a little below the middle, pointed at the tip.
pub fn leaf_half_width(v: f64) -> f64 {
    if !(0.04..1.0).contains(&v) {
        return 0.0;
    }
    let t = (v - 0.04) / 0.96;
    0.47 * (std::f64::consts::PI * t.powf(0.8)).sin().max(0.0).powf(0.9)
}

/// The leaf cards' texture, 64 x 128, v up the leaf: green with a paler midrib and veins,
/// alpha 1 inside the blade and 0 outside, one texel of soft edge so that a cut-out at one
/// half follows the outline between texels.
fn leaf_texture() -> image::RgbaImage {
    let (w, h) = (64u32, 128u32);
    image::RgbaImage::from_fn(w, h, |x, y| {
        let u = (x as f64 + 0.5) / w as f64 - 0.5;
        // Row 0 is the image's top, where t (v) is 1.
        let v = 1.0 - (y as f64 + 0.5) / h as f64;
        let edge = leaf_half_width(v);
        let alpha = ((edge - u.abs()) * w as f64 + 0.5).clamp(0.0, 1.0);
        let rib = (1.0 - (u.abs() * w as f64 / 1.5)).max(0.0);
        let vein = ((v * 26.0 - u.abs() * 18.0).rem_euclid(1.0) - 0.5).abs() < 0.08;
        let shade = 0.88 + 0.12 * (1.0 - 2.0 * u.abs() / 0.47).max(0.0);
        let (mut r, mut g, mut b) = (70.0 * shade, 140.0 * shade, 40.0 * shade);
        if vein {
            (r, g, b) = (r * 1.12, g * 1.1, b * 1.05);
        }
        r += 60.0 * rib;
        g += 50.0 * rib;
        b += 20.0 * rib;
        image::Rgba([r.min(255.0) as u8, g.min(255.0) as u8, b.min(255.0) as u8, (alpha * 255.0).round() as u8])
    })
}

/// The height of the bark's ridges at `(u, v)`: furrows running up the branch.
fn bark_height(u: f64, v: f64) -> f64 {
    let a = (u * std::f64::consts::TAU * 6.0 + (v * 9.0).sin() * 0.6).sin();
    0.5 + 0.5 * a.abs().powf(0.6)
}

/// The bark's colour, 64 x 128: brown, darker in the furrows, with a seeded grain.
fn bark_texture(seed: u64) -> image::RgbImage {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xba4c);
    let (w, h) = (64u32, 128u32);
    let grain: Vec<f64> = (0..w * h).map(|_| rng.random::<f64>()).collect();
    image::RgbImage::from_fn(w, h, |x, y| {
        let (u, v) = ((x as f64 + 0.5) / w as f64, 1.0 - (y as f64 + 0.5) / h as f64);
        let k = (0.55 + 0.45 * bark_height(u, v)) * (0.9 + 0.2 * grain[(y * w + x) as usize]);
        image::Rgb([(128.0 * k) as u8, (98.0 * k) as u8, (72.0 * k) as u8])
    })
}

/// The bark's tangent-space normal map, 64 x 128, of [`bark_height`]'s ridges.
fn bark_normal_map() -> image::RgbImage {
    let (w, h) = (64u32, 128u32);
    image::RgbImage::from_fn(w, h, |x, y| {
        let (u, v) = ((x as f64 + 0.5) / w as f64, 1.0 - (y as f64 + 0.5) / h as f64);
        let d = 1e-3;
        let du = (bark_height(u + d, v) - bark_height(u - d, v)) / (2.0 * d) * 0.02;
        let dv = (bark_height(u, v + d) - bark_height(u, v - d)) / (2.0 * d) * 0.02;
        let n = Vector3::new(-du, -dv, 1.0).normalize();
        let c = |c: f64| ((c * 0.5 + 0.5) * 255.0).round() as u8;
        image::Rgb([c(n.x), c(n.y), c(n.z)])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_budget_and_validity() {
        for triangles in [20_000, 100_000] {
            let m = make_target(&TargetOptions { triangles, ..TargetOptions::default() }).unwrap();
            m.validate(std::path::Path::new("target")).unwrap();
            let total: usize = m.meshes.iter().map(Mesh::triangle_count).sum();
            assert!(total.abs_diff(triangles) <= triangles / 50 + 2, "{total} for {triangles}");
            let (lo, hi) = m.bounds();
            assert!(lo[1] >= -1e-6 && hi[1] > 0.3, "{lo:?} {hi:?}");
        }
        assert!(make_target(&TargetOptions { levels: 0, ..TargetOptions::default() }).is_err());
    }

    #[test]
    fn leaf_texture_alpha_cuts_out_the_blade() {
        let t = leaf_texture();
        let alpha = |x: u32, y: u32| t.get_pixel(x, y).0[3];
        // The middle of the blade is solid, the card's corners and stalk end are cut away.
        assert_eq!(alpha(32, 64), 255);
        for (x, y) in [(0, 0), (63, 0), (0, 127), (63, 127), (10, 10), (53, 10), (32, 127)] {
            assert_eq!(alpha(x, y), 0, "({x}, {y})");
        }
        let inside = t.pixels().filter(|p| p.0[3] >= 128).count() as f64 / (64.0 * 128.0);
        assert!((0.45..0.75).contains(&inside), "the leaf fills {inside} of its card");
    }
}
