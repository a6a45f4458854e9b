//! The bind stage through the library: a plant whose structure is known (a trunk, a branch
//! growing from it, a leaf card on the branch) read as its plant graph, driven by the golden
//! skeleton, skinned as UsdSkel does and measured whole; its glTF carries the USD's influences.

use nalgebra::Vector3;
use windcap::mesh::{Mesh, Model};
use windcap::plant::compute_plant_graph;
use windcap::skin::bind::{Placement, compute_placement};
use windcap::skin::retarget::{compute_structure_weights, first_joints, match_branches, retarget};
use windcap::skin::wholeness::measure_wholeness;

/// An open tube of 8 sides around `a`-`b`, radius `r`, 11 rings.
fn tube(a: Vector3<f64>, b: Vector3<f64>, r: f64) -> Mesh {
    let axis = (b - a).normalize();
    let u = axis.cross(&if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::z() }).normalize();
    let v = axis.cross(&u);
    let mut m = Mesh { name: "tube".into(), ..Mesh::default() };
    for ring in 0..=10 {
        let c = a + (b - a) * (ring as f64 / 10.0);
        for s in 0..8 {
            let t = std::f64::consts::TAU * s as f64 / 8.0;
            let p = c + (u * t.cos() + v * t.sin()) * r;
            m.points.push([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    for ring in 0..10u32 {
        for s in 0..8u32 {
            let (p, q) = (ring * 8 + s, ring * 8 + (s + 1) % 8);
            m.face_vertex_counts.push(4);
            m.face_vertex_indices.extend([p, q, q + 8, p + 8]);
        }
    }
    m
}

fn plant() -> Model {
    let trunk = tube(Vector3::zeros(), Vector3::new(0.0, 1.0, 0.0), 0.05);
    let branch = tube(Vector3::new(0.0, 0.6, 0.0), Vector3::new(0.5, 1.0, 0.0), 0.02);
    let leaf = Mesh {
        name: "leaf".into(),
        points: vec![[0.5, 1.0, 0.0], [0.56, 1.0, 0.0], [0.56, 1.09, 0.0], [0.5, 1.09, 0.0]],
        face_vertex_counts: vec![4],
        face_vertex_indices: vec![0, 1, 2, 3],
        ..Mesh::default()
    };
    Model { meshes: vec![trunk, branch, leaf] }
}

fn golden_skeleton() -> windcap::model::Skeleton {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/input/skeleton.usda");
    windcap::usd::skel_read::read_skeleton_asset(&path).unwrap()
}

#[test]
fn a_plant_of_known_structure_is_read_driven_and_stays_whole() {
    let model = plant();
    let graph = compute_plant_graph(&model).unwrap();
    // The trunk, the branch hanging from it at its pivot, the leaf on the branch.
    assert_eq!(graph.branches.len(), 2, "{:?}", graph.branches);
    assert_eq!((graph.branches[1].parent, graph.branches[1].leaves), (Some(0), 1));
    // Its pivot: where it meets the trunk's surface (radius 0.05), within a ring of its start.
    assert!((graph.branches[1].base - Vector3::new(0.0, 0.6, 0.0)).norm() < 0.08, "{:?}", graph.branches[1]);
    assert_eq!(graph.leaf_pieces, [false, false, true]);
    assert_eq!(graph.piece_parents, [None, Some(0), Some(1)]);
    let s = golden_skeleton();
    let placed = s.placed(&compute_placement(&s, &model, &Placement::Height).unwrap()).unwrap();
    let drives = match_branches(&graph, &placed);
    let rig = retarget(&graph, &placed, &drives);
    assert_eq!(rig.joints.len(), 1 + 2 + 1, "the anchor, two branches, the branch's tip");
    let weights = compute_structure_weights(&graph);
    // Every point on one or two joints, weights summing to 1; the leaf rigid on its branch.
    for w in &weights {
        for point in w.joint_weights.chunks(w.element_size) {
            assert!((point.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        }
    }
    let leaf = &weights[2];
    let first = first_joints(&graph);
    let on_branch = |j: u32| (first[1]..first[1] + graph.branches[1].segments()).contains(&(j as usize));
    assert!(leaf.joint_indices.chunks(leaf.element_size).all(|j| on_branch(j[0])));
    let w = measure_wholeness(&model, &rig, &weights, &graph);
    assert_eq!(w.foot, 0.0, "the trunk's foot stays put");
    assert!(w.separation_p99 < 1e-3 && w.leaf_stretch_p99 < 1e-5, "{w:?}");
    assert!(w.motion_p95 > 0.01 && w.branches_moving == 1.0, "it moves: {w:?}");
}

#[test]
fn the_glb_holds_the_usds_influences_in_its_order_and_unit_rotations() {
    let model = plant();
    let graph = compute_plant_graph(&model).unwrap();
    let s = golden_skeleton();
    let placed = s.placed(&compute_placement(&s, &model, &Placement::Height).unwrap()).unwrap();
    let rig = retarget(&graph, &placed, &match_branches(&graph, &placed));
    let weights = compute_structure_weights(&graph);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plant.glb");
    let skin = windcap::mesh::gltf_out::GltfSkin { skeleton: &rig, weights: &weights };
    windcap::mesh::gltf_out::write_glb(&path, &model, Some(&skin)).unwrap();
    let glb = gltf::Gltf::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let doc = &glb.document;
    for (mesh, w) in doc.meshes().zip(&weights) {
        let primitive = mesh.primitives().next().unwrap();
        let reader = primitive.reader(|_| glb.blob.as_deref());
        let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
        let glb_weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
        for (v, (j, gw)) in joints.iter().zip(&glb_weights).enumerate() {
            // The USD's influences of the vertex, in its order (it holds at most four).
            let k = w.element_size;
            let usd: Vec<(u32, f32)> = (0..k)
                .map(|s| (w.joint_indices[v * k + s], w.joint_weights[v * k + s]))
                .filter(|p| p.1 > 0.0)
                .collect();
            assert!(k <= 4);
            for slot in 0..4 {
                match usd.get(slot) {
                    Some(&(joint, weight)) => assert_eq!((j[slot] as u32, gw[slot]), (joint, weight), "vertex {v}"),
                    None => assert_eq!((j[slot], gw[slot]), (0, 0.0), "an unused slot: joint 0, vertex {v}"),
                }
            }
            assert!((gw.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        }
    }
    for node in doc.nodes() {
        let (_, rotation, _) = node.transform().decomposed();
        let norm: f32 = rotation.iter().map(|c| c * c).sum::<f32>().sqrt();
        assert!(rotation.iter().all(|c| c.abs() <= 1.0) && (norm - 1.0).abs() < 1e-6, "{rotation:?}");
    }
}
