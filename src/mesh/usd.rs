//! USD in: every active `Mesh` prim of a `.usda`, `.usdc` or `.usdz` stage, read through
//! [`crate::usd::read`] (composition included), its points taken to world space by its own and its ancestors'
//! `xformOp`s (at the default time, else the earliest sample). Normals and `primvars:st` are kept
//! when per point (`vertex` or `varying`); face-varying ones are kept by giving each distinct
//! (point, value) corner its own point, as the OBJ importer does.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, Matrix4, Quaternion, UnitQuaternion, Vector3, Vector4};
use openusd::schemas::geom::{Mesh as UsdMesh, PointBased, PointInstancer};
use openusd::sdf::Value;
use openusd::usd::{PrimPredicate, SchemaBase, Stage};

use crate::error::Result;
use crate::model::mesh::{AlphaMode, Image, Mesh, Model, OpacityTexture, guarded};
use crate::usd::read::{AuthoredAsset, PreviewMaterial, bad, bound_material, open_stage, well_formed, world_transform};
use crate::usd::tokens::{DOUBLE_SIDED, POINT_INSTANCER, PROTOTYPES, ST};

/// The material `m` read from `prim`'s binding, its texture resolved against the USD file's
/// folder (and refused if it leaves it).
fn material_from(m: PreviewMaterial, prim: &openusd::usd::Prim, file: &Path) -> Result<crate::mesh::Material> {
    let folder = file.parent().unwrap_or(Path::new("."));
    let packaged = file.extension().is_some_and(|e| e.eq_ignore_ascii_case("usdz"));
    // Relative to the layer that authored it, and inside that layer's folder; in a package,
    // read from the package.
    let image = |t: &AuthoredAsset| match packaged {
        true => packaged_image(file, &t.authored),
        false => {
            let anchor = t.layer_folder.as_deref().unwrap_or(folder);
            crate::mesh::gltf::resolve_inside(anchor, &t.authored, file).map(Image::File)
        }
    };
    let base_color_texture = m.diffuse_texture.as_ref().map(image).transpose()?;
    let opacity_texture = match &m.opacity_texture {
        // The base-colour texture's own alpha, or any other texture's channel.
        Some((t, true)) if Some(t) == m.diffuse_texture.as_ref() => Some(OpacityTexture::BaseColorAlpha),
        Some((t, _)) => Some(OpacityTexture::Own(image(t)?)),
        None => None,
    };
    let normal_texture = m.normal_texture.as_ref().map(image).transpose()?;
    let opacity = m.opacity.unwrap_or(1.0);
    // UsdPreviewSurface cuts out below a threshold above 0, and blends otherwise.
    let alpha_mode =
        AlphaMode::from_cutoff(m.opacity_threshold.filter(|t| *t > 0.0), opacity_texture.is_some() || opacity < 1.0);
    let double_sided = matches!(prim.attribute(DOUBLE_SIDED).get::<bool>(), Ok(Some(true)));
    Ok(crate::mesh::Material {
        name: m.name,
        base_color: m.diffuse_color.unwrap_or([0.8; 3]),
        base_color_texture,
        opacity,
        opacity_texture,
        alpha_mode,
        double_sided,
        normal_texture,
    })
}

/// The image `entry` of the USDZ package `package`, as bytes held in the model.
fn packaged_image(package: &Path, entry: &str) -> Result<Image> {
    let bad = |what: String| crate::error::Error::invalid(package.display(), what);
    let entry = entry.trim_start_matches("./");
    // The same rule as files beside an asset: nothing that climbs out of the package.
    crate::mesh::gltf::resolve_inside(Path::new(""), entry, package)?;
    let file = std::fs::File::open(package).map_err(|e| crate::error::Error::io(package, "read", e))?;
    let mut archive = zip::ZipArchive::new(file).map_err(|e| bad(format!("not a readable USDZ package: {e}")))?;
    let mut found = archive.by_name(entry).map_err(|_| bad(format!("the package holds no texture '{entry}'")))?;
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut found, &mut bytes).map_err(|e| bad(format!("its texture '{entry}': {e}")))?;
    let name = Path::new(entry).file_name().map_or_else(|| "image.png".into(), |n| n.to_string_lossy().into_owned());
    Ok(Image::Embedded { name, bytes: bytes.into() })
}

/// The `Mesh` at `prim`, its points taken through the transform `space` gives (asked only of
/// a mesh); `None` when it is not a mesh or has no points. Face-varying normals and UVs give
/// each distinct corner a point of its own.
fn read_mesh_prim(
    stage: &Stage,
    prim: &str,
    space: impl FnOnce() -> Result<Matrix4<f64>>,
    path: &Path,
) -> Result<Option<Mesh>> {
    Ok(read_mesh_points(stage, prim, space, path)?.map(|m| m.mesh))
}

/// A mesh prim as [`read_mesh_points`] reads it, with where each of its points came from.
pub(crate) struct MeshPoints {
    pub mesh: Mesh,
    /// Per point of `mesh`, the authored point it is (a point split for its corners' normals
    /// or UVs is that point more than once), so per-point data such as skin weights follow.
    pub sources: Vec<u32>,
    /// The points the prim authors.
    pub authored: usize,
}

/// [`read_mesh_prim`], keeping each point's authored point: what reads a bound plant's
/// meshes with their weights.
/// A mesh prim's points and polygons, as authored.
struct Topology {
    points: Vec<[f32; 3]>,
    counts: Vec<i32>,
    indices: Vec<i32>,
}

/// A mesh prim's points, face vertex counts and indices, checked: every polygon of 3 corners or
/// more, every index a point, as many indices as corners.
fn read_topology(mesh: &UsdMesh, prim: &str, path: &Path) -> Result<Topology> {
    let wrap = |e: anyhow::Error| bad(path, format!("{prim}: {e}"));
    let points: Vec<[f32; 3]> = mesh.points_attr().get().map_err(wrap)?.unwrap_or_default();
    let ints = |attr: openusd::usd::Attribute| -> Result<Vec<i32>> {
        match attr.get::<Value>().map_err(wrap)? {
            Some(Value::IntVec(v)) => Ok(v),
            None => Ok(Vec::new()),
            Some(_) => Err(bad(path, format!("{prim}: {} is not an int[]", attr.path().as_str()))),
        }
    };
    let counts = ints(mesh.face_vertex_counts_attr())?;
    let indices = ints(mesh.face_vertex_indices_attr())?;
    if counts.iter().any(|&c| c < 3) || indices.iter().any(|&i| i < 0 || i as usize >= points.len()) {
        return Err(bad(path, format!("{prim}: a polygon has fewer than 3 corners or an index out of range")));
    }
    let corners: usize = counts.iter().map(|&c| c as usize).sum();
    if corners != indices.len() {
        return Err(bad(path, format!("{prim}: {corners} corners but {} indices", indices.len())));
    }
    Ok(Topology { points, counts, indices })
}

pub(crate) fn read_mesh_points(
    stage: &Stage,
    prim: &str,
    space: impl FnOnce() -> Result<Matrix4<f64>>,
    path: &Path,
) -> Result<Option<MeshPoints>> {
    let Some(mesh) = UsdMesh::get(stage, prim).map_err(|e| bad(path, format!("{prim}: {e}")))? else {
        return Ok(None);
    };
    let m = &space()?;
    let Topology { points, counts, indices } = read_topology(&mesh, prim, path)?;
    let normal_m = normal_matrix(m);
    let interpolation = |attr: &openusd::usd::Attribute| -> Option<String> {
        attr.get_metadata::<openusd::tf::Token>("interpolation").ok().flatten().map(|t| t.as_str().to_string())
    };
    let normals_attr = mesh.normals_attr();
    let normals: Option<Vec<[f32; 3]>> = normals_attr.get().ok().flatten();
    let normals_mode = interpolation(&normals_attr).unwrap_or_else(|| "vertex".into());
    let preview = bound_material(stage, mesh.prim());
    // The UV set the material's texture reads (Blender names it after its UV map), else `st`.
    let uv_set = preview.as_ref().and_then(|m| m.uv_set.clone()).filter(|n| n != "st");
    let st_name = uv_set.map_or_else(|| ST.to_string(), |n| format!("primvars:{n}"));
    let st_attr = mesh.prim().attribute(st_name.as_str());
    let st_indices_name = format!("{st_name}:indices");
    let st: Option<Vec<[f32; 2]>> = st_attr.get().ok().flatten();
    let st_mode = interpolation(&st_attr).unwrap_or_else(|| "vertex".into());
    let st_indices: Option<Vec<i32>> = match mesh.prim().attribute(st_indices_name.as_str()).get::<Value>() {
        Ok(Some(Value::IntVec(v))) => Some(v),
        _ => None,
    };
    // Per corner: (point, normal, uv) as given, resolved to per-point where they are.
    let per_corner = |values: Option<&Vec<[f32; 3]>>, mode: &str, c: usize, p: usize| -> Option<[f32; 3]> {
        let v = values?;
        match mode {
            "faceVarying" => v.get(c).copied(),
            "vertex" | "varying" => v.get(p).copied(),
            _ => None,
        }
    };
    let uv_at = |c: usize, p: usize| -> Option<[f32; 2]> {
        let v = st.as_ref()?;
        let k = match st_mode.as_str() {
            "faceVarying" => c,
            "vertex" | "varying" => p,
            _ => return None,
        };
        let k = match &st_indices {
            Some(ix) => *ix.get(k)? as usize,
            None => k,
        };
        v.get(k).copied()
    };
    let mut out = Mesh { name: prim.rsplit('/').next().unwrap_or("mesh").to_string(), ..Mesh::default() };
    let has_normals = normals.is_some()
        && per_corner(normals.as_ref(), &normals_mode, 0, indices.first().copied().unwrap_or(0) as usize).is_some();
    let has_uvs = uv_at(0, indices.first().copied().unwrap_or(0) as usize).is_some();
    let (mut ns, mut uvs) = (Vec::new(), Vec::new());
    let mut seen: HashMap<(u32, [u32; 3], [u32; 2]), u32> = HashMap::new();
    let mut sources = Vec::new();
    for (c, &p) in indices.iter().enumerate() {
        let p = p as usize;
        let n = if has_normals {
            per_corner(normals.as_ref(), &normals_mode, c, p)
                .ok_or_else(|| bad(path, format!("{prim}: too few normals")))?
        } else {
            [0.0; 3]
        };
        let uv = if has_uvs {
            uv_at(c, p).ok_or_else(|| bad(path, format!("{prim}: too few st values")))?
        } else {
            [0.0; 2]
        };
        let key = (p as u32, n.map(f32::to_bits), uv.map(f32::to_bits));
        let next = out.points.len() as u32;
        let index = *seen.entry(key).or_insert_with(|| {
            let q = m * Vector4::new(points[p][0] as f64, points[p][1] as f64, points[p][2] as f64, 1.0);
            out.points.push([q.x as f32, q.y as f32, q.z as f32]);
            sources.push(p as u32);
            let wn = normal_m * Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
            let wn = wn.try_normalize(0.0).unwrap_or(wn);
            ns.push([wn.x as f32, wn.y as f32, wn.z as f32]);
            uvs.push(uv);
            next
        });
        out.face_vertex_indices.push(index);
    }
    out.face_vertex_counts = counts.iter().map(|&c| c as u32).collect();
    out.normals = has_normals.then_some(ns);
    out.uvs = has_uvs.then_some(uvs);
    out.material = preview.map(|m| material_from(m, mesh.prim(), path)).transpose()?;
    let authored = points.len();
    Ok((!out.points.is_empty()).then_some(MeshPoints { mesh: out, sources, authored }))
}

/// A point instancer's instances as meshes: for each mesh of each prototype, one mesh holding
/// every instance of it, each instance a rigid piece of its own. An instance's transform is
/// USD's: the instancer's own, then the instance's translation, orientation and scale, then the
/// prototype root's own transform.
/// Appends `shape` moved by `t` to `mesh` as instance `instance`: a rigid piece of its own.
fn add_instance(mesh: &mut Mesh, shape: &Mesh, t: &Matrix4<f64>, instance: u32) {
    let normal_t = normal_matrix(t);
    let base = mesh.points.len() as u32;
    for p in &shape.points {
        let q = t * Vector4::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]), 1.0);
        mesh.points.push([q.x as f32, q.y as f32, q.z as f32]);
    }
    if let (Some(out), Some(ns)) = (mesh.normals.as_mut(), &shape.normals) {
        for v in ns {
            let w = normal_t * Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]));
            let w = w.try_normalize(0.0).unwrap_or(w);
            out.push([w.x as f32, w.y as f32, w.z as f32]);
        }
    }
    if let (Some(out), Some(uvs)) = (mesh.uvs.as_mut(), &shape.uvs) {
        out.extend(uvs);
    }
    mesh.face_vertex_counts.extend(&shape.face_vertex_counts);
    mesh.face_vertex_indices.extend(shape.face_vertex_indices.iter().map(|v| v + base));
    let piece = mesh.rigid_pieces.as_mut().expect("an instanced mesh has its pieces");
    piece.extend(std::iter::repeat_n(instance, shape.points.len()));
}

fn expand_instancer(stage: &Stage, instancer: &str, prims: &[String], path: &Path) -> Result<Vec<Mesh>> {
    let wrap = |e: anyhow::Error| bad(path, format!("{instancer}: {e}"));
    let Some(pi) = PointInstancer::get(stage, instancer).map_err(wrap)? else { return Ok(Vec::new()) };
    let prototypes = pi.prototypes_rel().targets().map_err(wrap)?;
    if let Some(odd) = prototypes.iter().find(|p| !well_formed(p)) {
        let shown: String = odd.as_str().chars().take(60).collect();
        return Err(bad(path, format!("{instancer}: prototype \"{shown}\" is not a prim path")));
    }
    let indices: Vec<i32> = match pi.proto_indices_attr().get::<Value>().map_err(wrap)? {
        Some(Value::IntVec(v)) => v,
        _ => Vec::new(),
    };
    let positions: Vec<[f32; 3]> = pi.positions_attr().get().map_err(wrap)?.unwrap_or_default();
    let n = indices.len();
    let orientations: Vec<UnitQuaternion<f64>> = match pi.orientations_attr().get::<Value>().map_err(wrap)? {
        Some(Value::QuathVec(v)) => {
            v.iter().map(|q| quaternion(f64::from(q.w), f64::from(q.x), f64::from(q.y), f64::from(q.z))).collect()
        }
        _ => match pi.orientationsf_attr().get::<Value>().map_err(wrap)? {
            Some(Value::QuatfVec(v)) => {
                v.iter().map(|q| quaternion(f64::from(q.w), f64::from(q.x), f64::from(q.y), f64::from(q.z))).collect()
            }
            _ => vec![UnitQuaternion::identity(); n],
        },
    };
    let scales: Vec<[f32; 3]> = pi.scales_attr().get().map_err(wrap)?.unwrap_or_else(|| vec![[1.0; 3]; n]);
    if positions.len() != n || orientations.len() != n || scales.len() != n {
        return Err(bad(
            path,
            format!(
                "{instancer}: {n} proto indices but {} positions, {} orientations and {} scales",
                positions.len(),
                orientations.len(),
                scales.len()
            ),
        ));
    }
    if let Some(&k) = indices.iter().find(|&&k| k < 0 || k as usize >= prototypes.len()) {
        return Err(bad(path, format!("{instancer}: proto index {k} of {} prototypes", prototypes.len())));
    }
    let world = world_transform(stage, instancer, path)?;
    // Each prototype's instances, in order.
    let mut instances: Vec<Vec<usize>> = vec![Vec::new(); prototypes.len()];
    for (i, &k) in indices.iter().enumerate() {
        instances[k as usize].push(i);
    }
    let mut out = Vec::new();
    let mut expanded = 0usize;
    let name = instancer.rsplit('/').next().unwrap_or("instancer");
    for (k, proto) in prototypes.iter().enumerate() {
        let root = proto.as_str();
        // The prototype's meshes in the space of its root's parent: its root's own transform kept.
        let parent = root.rfind('/').map_or("/", |i| if i == 0 { "/" } else { &root[..i] });
        let to_parent = match parent {
            "/" => Matrix4::identity(),
            p => world_transform(stage, p, path)?.try_inverse().unwrap_or_else(Matrix4::identity),
        };
        for member in prims.iter().filter(|p| within(p, root)) {
            let local = || Ok(to_parent * world_transform(stage, member, path)?);
            let Some(shape) = read_mesh_prim(stage, member, local, path)? else { continue };
            expanded = expanded.saturating_add(instances[k].len().saturating_mul(shape.points.len()));
            if expanded > MAX_INSTANCED_POINTS {
                return Err(bad(
                    path,
                    format!("{instancer}: its instances come to more than {MAX_INSTANCED_POINTS} points"),
                ));
            }
            let mut mesh = Mesh {
                name: format!("{name}_{}", shape.name),
                normals: shape.normals.as_ref().map(|_| Vec::new()),
                uvs: shape.uvs.as_ref().map(|_| Vec::new()),
                material: shape.material.clone(),
                rigid_pieces: Some(Vec::new()),
                ..Mesh::default()
            };
            for &i in &instances[k] {
                let [sx, sy, sz] = scales[i].map(f64::from);
                let [px, py, pz] = positions[i].map(f64::from);
                let t = world
                    * Matrix4::new_translation(&Vector3::new(px, py, pz))
                    * orientations[i].to_homogeneous()
                    * Matrix4::new_nonuniform_scaling(&Vector3::new(sx, sy, sz));
                add_instance(&mut mesh, &shape, &t, i as u32);
            }
            if !mesh.points.is_empty() {
                out.push(mesh);
            }
        }
    }
    Ok(out)
}

/// What takes a transform's normals: its inverse transpose (the identity where it has none).
fn normal_matrix(m: &Matrix4<f64>) -> Matrix3<f64> {
    m.fixed_view::<3, 3>(0, 0).try_inverse().map_or(Matrix3::identity(), |n| n.transpose())
}

/// Whether the prim `path` is `root` or beneath it.
fn within(path: &str, root: &str) -> bool {
    path.strip_prefix(root).is_some_and(|rest| rest.is_empty() || rest.starts_with('/'))
}

/// The most points a point instancer's instances may come to, bound as meshes.
const MAX_INSTANCED_POINTS: usize = 200_000_000;

fn quaternion(w: f64, x: f64, y: f64, z: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
}

/// Reads the meshes of a USD file.
pub fn read_usd(path: &Path) -> Result<Model> {
    guarded(path, || read_usd_unguarded(path))
}

fn read_usd_unguarded(path: &Path) -> Result<Model> {
    let stage = open_stage(path)?;
    let mut prims = Vec::new();
    stage
        .traverse(PrimPredicate::DEFAULT.with_instance_proxies(true), |p| prims.push(p.as_str().to_string()))
        .map_err(|e| bad(path, e))?;
    let mut model = Model::default();
    // Point instancers' prototypes are read through their instances, not as meshes of their own.
    let instancers: Vec<&String> = prims
        .iter()
        .filter(|p| matches!(stage.prim(p.as_str()).type_name(), Ok(Some(t)) if t.as_str() == POINT_INSTANCER))
        .collect();
    let mut skipped: Vec<String> = instancers.iter().map(|p| p.to_string()).collect();
    for instancer in &instancers {
        let targets = stage.prim(instancer.as_str()).relationship(PROTOTYPES).targets().unwrap_or_default();
        skipped.extend(targets.iter().filter(|t| well_formed(t)).map(|t| t.as_str().to_string()));
    }
    let mut first_held: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    let up = |p: &str| -> Option<usize> { p.rfind('/').map(|i| i.max(1)).filter(|_| p != "/") };
    for prim in &prims {
        if skipped.iter().any(|root| within(prim, root)) {
            continue;
        }
        if let Some(mut mesh) = read_mesh_prim(&stage, prim, || world_transform(&stage, prim, path), path)? {
            // The prim holding it; the mesh it hangs from is the first held by the nearest prim
            // above that one holding any (prims come depth first, so that mesh came earlier).
            let holder = up(prim).map_or("/", |i| &prim[..i]);
            let mut above = up(holder).map(|i| &holder[..i]);
            while let Some(a) = above.filter(|a| !first_held.contains_key(a)) {
                above = up(a).map(|i| &a[..i]);
            }
            mesh.parent = above.and_then(|a| first_held.get(a).copied());
            first_held.entry(holder).or_insert(model.meshes.len());
            model.meshes.push(mesh);
        }
    }
    for instancer in instancers {
        model.meshes.extend(expand_instancer(&stage, instancer, &prims, path)?);
    }
    model.validate(path)?;
    Ok(model)
}
