//! PLY, ASCII and binary, through the `ply-rs-bw` crate: the `vertex` element's `x y z` (and
//! `nx ny nz`, `s t` or `u v` when present), the `face` element's `vertex_indices` (or
//! `vertex_index`) lists. One mesh per file.

use std::path::Path;

use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{
    Addable, DefaultElement, ElementDef, Encoding, Ply, Property, PropertyDef, PropertyType, ScalarType,
};
use ply_rs_bw::writer::Writer;

use crate::error::{Error, Result};
use crate::model::mesh::{Mesh, Model, guarded};

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

fn index_list(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListInt(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| x as i64).collect(),
        _ => return None,
    })
}

/// Reads a PLY file.
pub fn read_ply(path: &Path) -> Result<Model> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "read", e))?;
    let ply = guarded(path, || {
        Parser::<DefaultElement>::new()
            .read_ply(&mut bytes.as_slice())
            .map_err(|e| Error::invalid(path.display(), format!("not a readable PLY file: {e}")))
    })?;
    let bad = |what: String| Error::invalid(path.display(), what);
    let vertices = ply.payload.get("vertex").ok_or_else(|| bad("no vertex element".into()))?;
    let get = |e: &DefaultElement, name: &str| e.get(name).and_then(scalar);
    let mut points = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        match (get(v, "x"), get(v, "y"), get(v, "z")) {
            (Some(x), Some(y), Some(z)) => points.push([x as f32, y as f32, z as f32]),
            _ => return Err(bad(format!("vertex {i} has no numeric x, y and z"))),
        }
    }
    let all = |names: [&str; 3]| -> Option<Vec<[f32; 3]>> {
        vertices
            .iter()
            .map(|v| Some([get(v, names[0])? as f32, get(v, names[1])? as f32, get(v, names[2])? as f32]))
            .collect()
    };
    let normals = all(["nx", "ny", "nz"]);
    let uv = |u: &str, w: &str| -> Option<Vec<[f32; 2]>> {
        vertices.iter().map(|v| Some([get(v, u)? as f32, get(v, w)? as f32])).collect()
    };
    let uvs = uv("s", "t").or_else(|| uv("u", "v")).or_else(|| uv("texture_u", "texture_v"));
    let mut mesh = Mesh {
        name: path.file_stem().map_or("mesh".into(), |s| s.to_string_lossy().into_owned()),
        points,
        normals: normals.filter(|n| !n.is_empty()),
        uvs: uvs.filter(|u| !u.is_empty()),
        ..Mesh::default()
    };
    for (i, f) in ply.payload.get("face").into_iter().flatten().enumerate() {
        let list = f
            .get("vertex_indices")
            .or_else(|| f.get("vertex_index"))
            .and_then(index_list)
            .ok_or_else(|| bad(format!("face {i} has no vertex_indices list")))?;
        if let Some(&j) = list.iter().find(|&&j| j < 0 || j >= mesh.points.len() as i64) {
            return Err(bad(format!("face {i}: index {j} is out of range for {} vertices", mesh.points.len())));
        }
        mesh.face_vertex_counts.push(list.len() as u32);
        mesh.face_vertex_indices.extend(list.iter().map(|&j| j as u32));
    }
    let model = Model { meshes: vec![mesh] };
    model.validate(path)?;
    Ok(model)
}

/// Writes the first mesh of `model` as PLY, binary little-endian or ASCII.
pub fn write_ply(path: &Path, model: &Model, binary: bool) -> Result<()> {
    let mesh = model.meshes.first().ok_or_else(|| Error::invalid(path.display(), "no mesh to write"))?;
    let mut ply = Ply::<DefaultElement>::new();
    ply.header.encoding = if binary { Encoding::BinaryLittleEndian } else { Encoding::Ascii };
    let float = || PropertyType::Scalar(ScalarType::Float);
    let mut vertex = ElementDef::new("vertex".into());
    let mut names = vec!["x", "y", "z"];
    if mesh.normals.is_some() {
        names.extend(["nx", "ny", "nz"]);
    }
    if mesh.uvs.is_some() {
        names.extend(["s", "t"]);
    }
    for n in &names {
        vertex.properties.add(PropertyDef::new(n.to_string(), float()));
    }
    ply.header.elements.add(vertex);
    let mut face = ElementDef::new("face".into());
    face.properties
        .add(PropertyDef::new("vertex_indices".into(), PropertyType::List(ScalarType::UChar, ScalarType::UInt)));
    ply.header.elements.add(face);
    let vertices = (0..mesh.points.len())
        .map(|i| {
            let mut e = DefaultElement::new();
            let mut values: Vec<f32> = mesh.points[i].to_vec();
            if let Some(n) = &mesh.normals {
                values.extend(n[i]);
            }
            if let Some(u) = &mesh.uvs {
                values.extend(u[i]);
            }
            for (n, v) in names.iter().zip(values) {
                e.insert(n.to_string(), Property::Float(v));
            }
            e
        })
        .collect();
    let mut faces = Vec::with_capacity(mesh.face_vertex_counts.len());
    let mut at = 0;
    for &c in &mesh.face_vertex_counts {
        let mut e = DefaultElement::new();
        e.insert("vertex_indices".into(), Property::ListUInt(mesh.face_vertex_indices[at..at + c as usize].to_vec()));
        faces.push(e);
        at += c as usize;
    }
    ply.payload.insert("vertex".into(), vertices);
    ply.payload.insert("face".into(), faces);
    let mut buf = Vec::new();
    Writer::new()
        .write_ply(&mut buf, &mut ply)
        .map_err(|e| Error::invalid(path.display(), format!("cannot write PLY: {e}")))?;
    crate::output::write_atomic(path, |w| w.write_all(&buf))
}
