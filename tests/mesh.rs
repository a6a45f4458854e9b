//! Mesh import: every format round-trips a known mesh; broken, truncated and mutated files give
//! errors naming the file, never a panic or a huge allocation; glTF URIs stay in their folder.

use std::path::Path;

use rand::{RngExt, SeedableRng};
use windcap::mesh::gltf_out::write_glb;
use windcap::mesh::{AlphaMode, Material, Mesh, Model, OpacityTexture, obj::write_obj, ply::write_ply, read_mesh};

/// Two quads and a triangle, with normals and UVs.
fn known() -> Model {
    let mesh = Mesh {
        name: "card".into(),
        points: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.5, 2.0, 0.25],
            [2.0, 0.5, -0.5],
        ],
        face_vertex_counts: vec![4, 3, 3],
        face_vertex_indices: vec![0, 1, 2, 3, 3, 2, 4, 1, 5, 2],
        normals: Some(vec![[0.0, 0.0, 1.0]; 6]),
        uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.75], [0.25, 0.5]]),
        // A leaf card cut out by an opacity map, seen from both sides.
        material: Some(Material {
            name: "leaf".into(),
            base_color: [0.2, 0.5, 0.1],
            opacity_texture: Some(OpacityTexture::Own("leaf_alpha.png".into())),
            alpha_mode: AlphaMode::Mask { cutoff: 0.4 },
            double_sided: true,
            ..Material::default()
        }),
        rigid_pieces: None,
        parent: None,
    };
    Model { meshes: vec![mesh] }
}

/// The mesh's triangles as sets of corner positions, whatever the polygon split.
fn triangles(m: &Mesh) -> Vec<[[i64; 3]; 3]> {
    let key = |i: u32| m.points[i as usize].map(|v| (v * 1e5).round() as i64);
    let mut out = Vec::new();
    let mut at = 0;
    for &c in &m.face_vertex_counts {
        let f = &m.face_vertex_indices[at..at + c as usize];
        for k in 1..f.len() - 1 {
            let mut t = [key(f[0]), key(f[k]), key(f[k + 1])];
            t.sort();
            out.push(t);
        }
        at += c as usize;
    }
    out.sort();
    out
}

fn same_surface(a: &Mesh, b: &Mesh, what: &str) {
    assert_eq!(triangles(a), triangles(b), "{what}: faces");
    // Distinct (point, UV) corners, rounded, whatever their order and repetition.
    let corners = |m: &Mesh| {
        let mut c: Vec<_> = m
            .points
            .iter()
            .zip(m.uvs.as_ref().unwrap())
            .map(|(p, t)| (p.map(|v| (v * 1e5).round() as i64), t.map(|v| (v * 1e5).round() as i64)))
            .collect();
        c.sort();
        c.dedup();
        c
    };
    let (pa, pb) = (corners(a), corners(b));
    assert_eq!(pa, pb, "{what}: points and their UVs");
}

#[test]
fn every_format_round_trips_a_known_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let mut model = known();
    let alpha = dir.path().join("leaf_alpha.png");
    image::GrayImage::new(4, 4).save(&alpha).unwrap();
    model.meshes[0].material.as_mut().unwrap().opacity_texture = Some(OpacityTexture::Own(alpha.clone().into()));
    let material = |m: &Model| m.meshes[0].material.clone().unwrap();
    let obj = dir.path().join("m.obj");
    write_obj(&obj, &model).unwrap();
    let back = read_mesh(&obj).unwrap();
    assert_eq!(back.meshes[0].face_vertex_counts, [4, 3, 3], "OBJ keeps polygons");
    same_surface(&model.meshes[0], &back.meshes[0], "OBJ");
    let m = material(&back);
    assert_eq!(m.base_color, [0.2, 0.5, 0.1]);
    // MTL's map_d has no cutoff (one half, as engines read it) and no sidedness (both, then).
    assert_eq!(
        (m.alpha_mode, m.opacity_texture),
        (AlphaMode::Mask { cutoff: 0.5 }, Some(OpacityTexture::Own(alpha.clone().into())))
    );
    assert!(m.double_sided);
    for binary in [false, true] {
        let ply = dir.path().join(format!("m{binary}.ply"));
        write_ply(&ply, &model, binary).unwrap();
        let back = read_mesh(&ply).unwrap();
        assert_eq!(
            back.meshes[0],
            Mesh { name: format!("m{binary}"), material: None, ..model.meshes[0].clone() },
            "PLY binary={binary}"
        );
    }
    let usda = dir.path().join("m.usda");
    windcap::usd::binding::write_mesh_usda(&usda, &model, "Plant").unwrap();
    let back = read_mesh(&usda).unwrap();
    assert_eq!(back.meshes[0].face_vertex_counts, [4, 3, 3], "USD keeps polygons");
    same_surface(&model.meshes[0], &back.meshes[0], "USD");
    let m = material(&back);
    assert_eq!((m.alpha_mode, m.double_sided), (AlphaMode::Mask { cutoff: 0.4 }, true), "USD keeps the cut-out");
    let own = |t: &Option<OpacityTexture>| match t {
        Some(OpacityTexture::Own(p)) => p.path().and_then(|p| std::fs::canonicalize(p).ok()),
        _ => None,
    };
    assert_eq!(own(&m.opacity_texture), std::fs::canonicalize(&alpha).ok(), "USD keeps the opacity map");
    let glb = dir.path().join("m.glb");
    write_glb(&glb, &model, None).unwrap();
    let back = read_mesh(&glb).unwrap();
    same_surface(&model.meshes[0], &back.meshes[0], "GLB");
    let m = material(&back);
    assert_eq!((m.alpha_mode, m.double_sided), (AlphaMode::Mask { cutoff: 0.4 }, true), "glTF keeps the cut-out");
    assert_eq!(back.meshes[0].normals.as_ref().unwrap()[0], [0.0, 0.0, 1.0]);
}

#[test]
fn broken_files_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let err = |p: &Path| read_mesh(p).unwrap_err().to_string();
    let e = err(&write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"));
    assert!(e.contains("range.obj"), "{e}");
    let mut nan = known();
    nan.meshes[0].points[2][1] = f32::NAN;
    let nan_path = dir.path().join("nan.ply");
    write_ply(&nan_path, &nan, true).unwrap();
    let e = err(&nan_path);
    assert!(e.contains("nan.ply") && e.contains("finite"), "{e}");
    let e = err(&write(
        "short.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00",
    ));
    assert!(e.contains("short.ply"), "{e}");
    let e = err(&write(
        "index.ply",
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
    ));
    assert!(e.contains("out of range"), "{e}");
    let e = err(&write(
        "points.ply",
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n",
    ));
    assert!(e.contains("points.ply") && e.contains("no faces"), "{e}");
    // A glTF whose buffer lives outside its folder is refused before anything is read.
    std::fs::create_dir(dir.path().join("asset")).unwrap();
    std::fs::write(dir.path().join("secret.bin"), [0u8; 64]).unwrap();
    let gltf = r#"{"asset":{"version":"2.0"},"buffers":[{"uri":"../secret.bin","byteLength":36}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[0,0,0]}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0}"#;
    let e = err(&write("asset/up.gltf", gltf));
    assert!(e.contains("leaves the asset's folder"), "{e}");
    let e = err(&write("asset/abs.gltf", &gltf.replace("../secret.bin", "/etc/passwd")));
    assert!(e.contains("leaves the asset's folder"), "{e}");
    let e = err(&write("asset/encoded.gltf", &gltf.replace("../secret.bin", "%2e%2e/secret.bin")));
    assert!(e.contains("leaves the asset's folder"), "{e}");
    // An accessor running past its buffer.
    std::fs::write(dir.path().join("asset/small.bin"), [0u8; 12]).unwrap();
    let e = err(&write("asset/past.gltf", &gltf.replace("../secret.bin", "small.bin").replace("36", "12")));
    assert!(e.contains("past.gltf"), "{e}");
    let e = err(&write("plant.fbx", "x"));
    assert!(e.contains("unknown mesh format"), "{e}");
}

#[test]
fn truncated_and_mutated_files_only_ever_give_errors() {
    let dir = tempfile::tempdir().unwrap();
    let model = windcap::synth::target::make_target(&windcap::synth::target::TargetOptions {
        triangles: 2_000,
        levels: 2,
        ..Default::default()
    })
    .unwrap();
    let small = Model {
        meshes: vec![Mesh {
            points: model.meshes[1].points[..40].to_vec(),
            face_vertex_counts: vec![3; 20],
            face_vertex_indices: model.meshes[1].face_vertex_indices[..60].to_vec(),
            normals: None,
            uvs: None,
            ..model.meshes[1].clone()
        }],
    };
    let sources = [("a.obj", 0), ("a.ply", 1), ("b.ply", 2), ("a.glb", 3)];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut errors, mut oks, mut caught) = (0, 0, 0);
    for (name, kind) in sources {
        let path = dir.path().join(name);
        match kind {
            0 => write_obj(&path, &small).unwrap(),
            1 => write_ply(&path, &small, false).unwrap(),
            2 => write_ply(&path, &small, true).unwrap(),
            _ => write_glb(&path, &small, None).unwrap(),
        }
        let original = std::fs::read(&path).unwrap();
        assert!(read_mesh(&path).is_ok(), "{name} reads");
        for trial in 0..120 {
            let mut bytes = original.clone();
            if trial % 3 == 0 {
                bytes.truncate(rng.random_range(0..bytes.len()));
            } else {
                for _ in 0..1 + trial % 7 {
                    let i = rng.random_range(0..bytes.len());
                    bytes[i] = rng.random();
                }
            }
            let mutated = dir.path().join(format!("m{trial}.{}", name.rsplit('.').next().unwrap()));
            std::fs::write(&mutated, &bytes).unwrap();
            match read_mesh(&mutated) {
                Ok(m) => {
                    oks += 1;
                    // Whatever was read holds together.
                    m.validate(&mutated).unwrap();
                }
                Err(e) => {
                    errors += 1;
                    let text = e.to_string();
                    assert!(text.contains(&mutated.display().to_string()), "{text}");
                    caught += text.contains("its parser gave up") as usize;
                }
            }
        }
    }
    println!("mutated meshes: {errors} errors, {oks} still readable, {caught} of the errors a parser's panic caught");
    assert!(errors > 100);
}

#[test]
fn textures_and_normal_maps_round_trip_and_glb_images_come_out_as_files() {
    let dir = tempfile::tempdir().unwrap();
    let (colour, normal, alpha) =
        (dir.path().join("leaf.png"), dir.path().join("leaf_normal.png"), dir.path().join("leaf_alpha.png"));
    image::RgbImage::from_fn(4, 4, |x, y| image::Rgb([40 * x as u8, 40 * y as u8, 90])).save(&colour).unwrap();
    image::RgbImage::from_pixel(4, 4, image::Rgb([128, 128, 255])).save(&normal).unwrap();
    // Opaque in the left half only.
    image::GrayImage::from_fn(4, 4, |x, _| image::Luma([if x < 2 { 255 } else { 0 }])).save(&alpha).unwrap();
    let mut model = known();
    let mt = model.meshes[0].material.as_mut().unwrap();
    mt.base_color_texture = Some(colour.clone().into());
    mt.normal_texture = Some(normal.clone().into());
    mt.opacity_texture = Some(OpacityTexture::Own(alpha.clone().into()));
    let canonical = |i: &Option<windcap::mesh::Image>| i.as_ref().and_then(|i| std::fs::canonicalize(i.path()?).ok());
    for ext in ["obj", "usda"] {
        let path = dir.path().join(format!("m.{ext}"));
        match ext {
            "obj" => write_obj(&path, &model).unwrap(),
            _ => windcap::usd::binding::write_mesh_usda(&path, &model, "Plant").unwrap(),
        }
        let back = read_mesh(&path).unwrap();
        let m = back.meshes[0].material.clone().unwrap();
        assert_eq!(canonical(&m.base_color_texture), std::fs::canonicalize(&colour).ok(), "{ext}: colour");
        assert_eq!(canonical(&m.normal_texture), std::fs::canonicalize(&normal).ok(), "{ext}: normal map");
    }
    // The GLB embeds its images; glTF holds opacity in the colour's alpha, so the opacity map
    // becomes the colour texture's alpha.
    let glb = dir.path().join("m.glb");
    write_glb(&glb, &model, None).unwrap();
    let back = read_mesh(&glb).unwrap();
    let m = back.meshes[0].material.clone().unwrap();
    assert_eq!(m.opacity_texture, Some(OpacityTexture::BaseColorAlpha));
    let embedded = m.base_color_texture.clone().unwrap();
    assert!(embedded.path().is_none(), "a GLB's image is held, not a file: {embedded:?}");
    let rgba = embedded.decode().unwrap().to_rgba8();
    assert_eq!(rgba.get_pixel(1, 1).0, [40, 40, 90, 255]);
    assert_eq!(rgba.get_pixel(3, 1).0[3], 0, "the opacity map is the alpha");
    assert_eq!(m.normal_texture.as_ref().unwrap().decode().unwrap().to_rgb8().get_pixel(0, 0).0, [128, 128, 255]);
    // Placed beside an output, both become files inside its folder, and the USD refers to them.
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    let placed = windcap::mesh::images::place_images(&back, &out, "plant_textures").unwrap();
    let usda = out.join("plant.usda");
    windcap::usd::binding::write_mesh_usda(&usda, &placed, "Plant").unwrap();
    let text = std::fs::read_to_string(&usda).unwrap();
    for name in ["@plant_textures/", "inputs:opacity.connect", "inputs:normal.connect"] {
        assert!(text.contains(name), "{name} missing");
    }
    let again = read_mesh(&usda).unwrap();
    let m = again.meshes[0].material.clone().unwrap();
    let file = m.base_color_texture.unwrap();
    assert!(file.path().unwrap().starts_with(&out));
    assert_eq!(image::open(file.path().unwrap()).unwrap().to_rgba8(), rgba);
}

#[test]
fn a_point_instancer_reads_as_its_instances_each_a_rigid_piece() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p).to_str().unwrap().to_string();
    crate::common::ok(&crate::common::windcap(&[
        "synth-mesh",
        "--out",
        &d("plain"),
        "--triangles",
        "3000",
        "--levels",
        "3",
    ]));
    let args = ["synth-mesh", "--out", &d("inst"), "--triangles", "3000", "--levels", "3", "--instanced-leaves"];
    crate::common::ok(&crate::common::windcap(&args));
    let plain = read_mesh(&dir.path().join("plain/shrub.usda")).unwrap();
    let instanced = read_mesh(&dir.path().join("inst/shrub.usda")).unwrap();
    let names: Vec<&str> = instanced.meshes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["bark", "leaves_leaf0", "leaves_leaf1", "leaves_leaf2"]);
    let (a, b) = (&instanced.meshes[0], &plain.meshes[0]);
    assert!(
        a.points == b.points && a.face_vertex_indices == b.face_vertex_indices,
        "the bark is a plain mesh either way"
    );
    // The instances, expanded, are the plain shrub's leaf cards: every corner within the
    // precision of the half-float orientations.
    let key = |p: &[f32; 3]| p.map(|v| (v * 1e3).round() as i64);
    let mut theirs: Vec<[f32; 3]> = plain.meshes[1].points.clone();
    let mut ours: Vec<[f32; 3]> = instanced.meshes[1..].iter().flat_map(|m| m.points.clone()).collect();
    assert_eq!(ours.len(), theirs.len());
    theirs.sort_by_key(key);
    ours.sort_by_key(key);
    let mut worst = 0f32;
    for p in &ours {
        let nearest =
            theirs.iter().map(|q| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>()).fold(f32::MAX, f32::min);
        worst = worst.max(nearest.sqrt());
    }
    println!("instanced leaf corners against the plain cards: at most {worst:.2e} m apart");
    assert!(worst < 2e-4, "{worst}");
    // Each instance is one rigid piece of four corners; the material is the leaves'.
    for m in &instanced.meshes[1..] {
        let pieces = m.rigid_pieces.as_ref().unwrap();
        assert_eq!(pieces.len(), m.points.len());
        for c in pieces.chunks(4) {
            assert!(c.iter().all(|&p| p == c[0]), "{c:?}");
        }
        let mt = m.material.as_ref().unwrap();
        assert_eq!((mt.alpha_mode, mt.double_sided), (AlphaMode::Mask { cutoff: 0.5 }, true));
    }
}

#[test]
fn a_point_instancer_out_of_step_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let stage = |indices: &str, positions: &str| {
        format!(
            "#usda 1.0\n(\n    defaultPrim = \"P\"\n)\n\ndef Xform \"P\"\n{{\n    def PointInstancer \"I\"\n    {{\n        rel prototypes = [</P/I/Protos/card>]\n        int[] protoIndices = {indices}\n        point3f[] positions = {positions}\n        def Scope \"Protos\"\n        {{\n            def Mesh \"card\"\n            {{\n                point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0)]\n                int[] faceVertexCounts = [3]\n                int[] faceVertexIndices = [0, 1, 2]\n            }}\n        }}\n    }}\n}}\n"
        )
    };
    let cases = [
        ("[0, 3]", "[(0, 0, 0), (1, 0, 0)]", "proto index 3 of 1 prototypes"),
        ("[0, 0]", "[(0, 0, 0)]", "2 proto indices but 1 positions"),
    ];
    for (k, (indices, positions, says)) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("bad{k}.usda"));
        std::fs::write(&path, stage(indices, positions)).unwrap();
        let error = read_mesh(&path).unwrap_err().to_string();
        assert!(error.contains(&format!("bad{k}.usda")) && error.contains(says), "{error}");
    }
    // In step, the two instances are the card twice, one metre apart.
    let good = dir.path().join("good.usda");
    std::fs::write(&good, stage("[0, 0]", "[(0, 0, 0), (0, 0, 1)]")).unwrap();
    let model = read_mesh(&good).unwrap();
    assert_eq!(model.meshes.len(), 1);
    assert_eq!(model.meshes[0].points.len(), 6);
    assert_eq!(model.meshes[0].points[3], [0.0, 0.0, 1.0]);
    assert_eq!(model.meshes[0].rigid_pieces.as_deref(), Some(&[0, 0, 0, 1, 1, 1][..]));
}
