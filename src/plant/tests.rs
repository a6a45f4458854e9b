//! The plant graph on meshes whose structure is known.

use super::*;
use crate::mesh::Mesh;

/// An open tube of `sides` around the segment `a`-`b`, `rings` + 1 rings.
pub fn tube(a: V3, b: V3, r: f64, rings: usize, sides: usize) -> Mesh {
    tapered(a, b, [r, r], rings, sides)
}

/// The same, its radius going from `r[0]` at `a` to `r[1]` at `b`.
fn tapered(a: V3, b: V3, r: [f64; 2], rings: usize, sides: usize) -> Mesh {
    let axis = (b - a).normalize();
    let side = if axis.x.abs() < 0.9 { V3::x() } else { V3::z() };
    let u = axis.cross(&side).normalize();
    let v = axis.cross(&u);
    let mut m = Mesh { name: "tube".into(), ..Mesh::default() };
    for ring in 0..=rings {
        let c = a + (b - a) * (ring as f64 / rings as f64);
        let r = r[0] + (r[1] - r[0]) * ring as f64 / rings as f64;
        for s in 0..sides {
            let t = std::f64::consts::TAU * s as f64 / sides as f64;
            let p = c + (u * t.cos() + v * t.sin()) * r;
            m.points.push([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    join_rings(&mut m, rings, sides);
    m
}

/// Quads joining each of `rings` + 1 rings of `sides` points in `m` to the next.
fn join_rings(m: &mut Mesh, rings: usize, sides: usize) {
    let n = sides as u32;
    for ring in 0..rings as u32 {
        for s in 0..n {
            let (p, q) = (ring * n + s, ring * n + (s + 1) % n);
            m.face_vertex_counts.push(4);
            m.face_vertex_indices.extend([p, q, q + n, p + n]);
        }
    }
}

fn merged(meshes: &[Mesh]) -> Model {
    Model { meshes: vec![crate::model::mesh::merge(meshes)] }
}

#[test]
fn separate_tubes_and_a_card_make_a_trunk_a_branch_and_a_leaf() {
    let trunk = tube(V3::zeros(), V3::new(0.0, 1.0, 0.0), 0.05, 6, 8);
    let branch = tube(V3::new(0.0, 0.6, 0.0), V3::new(0.5, 1.0, 0.0), 0.02, 4, 6);
    let leaf = Mesh {
        points: vec![[0.5, 1.0, 0.0], [0.55, 1.0, 0.0], [0.55, 1.08, 0.0], [0.5, 1.08, 0.0]],
        face_vertex_counts: vec![4],
        face_vertex_indices: vec![0, 1, 2, 3],
        ..Mesh::default()
    };
    let g = compute_plant_graph(&merged(&[trunk, branch, leaf])).unwrap();
    assert_eq!(g.branches.len(), 2, "{:?}", g.branches);
    assert_eq!(g.branches[0].parent, None);
    assert_eq!(g.branches[1].parent, Some(0));
    assert_eq!(g.branches[1].order, 1);
    assert!(g.branches[0].base.y < 0.1, "the trunk starts at its foot: {:?}", g.branches[0].base);
    assert!((g.branches[1].base - V3::new(0.0, 0.6, 0.0)).norm() < 0.1, "{:?}", g.branches[1].base);
    assert_eq!(g.branches[1].leaves, 1, "the leaf hangs from the branch it touches");
    assert_eq!(g.leaf_pieces.iter().filter(|&&l| l).count(), 1);
    let owners = &g.owners[0];
    assert!(owners[owners.len() - 4..].iter().all(|o| o.branch == 1 && o.to_parent == 0.0), "a rigid leaf");
}

#[test]
fn a_branch_hangs_by_its_wide_end() {
    // A stem off the trunk with a gap at its base, a thinner piece continuing it from its
    // tip, and another stem whose tip comes nearer the continuation's base than the first
    // stem's base comes to the trunk. By distance alone the continuation would hang from the
    // other stem and the first stem from the continuation's base, by its narrow tip.
    let trunk = tapered(V3::zeros(), V3::new(0.0, 1.0, 0.0), [0.05, 0.02], 10, 8);
    let stem = tapered(V3::new(0.08, 0.5, 0.0), V3::new(0.4, 0.9, 0.0), [0.02, 0.005], 10, 6);
    let more = tapered(V3::new(0.4, 0.9, 0.0), V3::new(0.7, 1.2, 0.0), [0.005, 0.002], 10, 6);
    let other = tapered(V3::new(0.0, 0.8, 0.0), V3::new(0.38, 0.905, 0.015), [0.02, 0.004], 10, 6);
    let g = compute_plant_graph(&merged(&[trunk, stem, more, other])).unwrap();
    // Each piece's branch, by the branch carrying its middle ring (11 rings of 8, then of 6).
    let of = |piece: usize| g.owners[0][88 + 66 * piece + 33].branch as usize;
    let (stem, more, other) = (of(0), of(1), of(2));
    assert_eq!(g.branches[stem].parent, Some(0), "{:?}", g.branches);
    assert_eq!(g.branches[more].parent, Some(stem), "{:?}", g.branches);
    assert_eq!(g.branches[other].parent, Some(0), "{:?}", g.branches);
}

#[test]
fn a_forked_mesh_in_one_piece_gets_its_branches_from_level_sets() {
    // A Y of three tubes sharing their rings' points is one piece: weld the forks onto the
    // trunk's top ring by merging points that coincide.
    let trunk = tube(V3::zeros(), V3::new(0.0, 1.0, 0.0), 0.05, 10, 8);
    let left = tube(V3::new(0.0, 1.0, 0.0), V3::new(-0.6, 1.8, 0.0), 0.04, 10, 8);
    let right = tube(V3::new(0.0, 1.0, 0.0), V3::new(0.6, 1.8, 0.0), 0.04, 10, 8);
    let mut m = crate::model::mesh::merge(&[trunk, left, right]);
    // Tie each fork's first ring to the trunk's last by a strip of faces.
    let n = 8u32;
    for fork in [1u32, 2] {
        let base = fork * 11 * n;
        for s in 0..n {
            m.face_vertex_counts.push(4);
            m.face_vertex_indices.extend([10 * n + s, 10 * n + (s + 1) % n, base + (s + 1) % n, base + s]);
        }
    }
    let g = compute_plant_graph(&Model { meshes: vec![m] }).unwrap();
    assert_eq!(g.pieces[0].iter().max(), Some(&0), "one piece");
    // The largest fork (the first, on a tie) continues the trunk; the other is a branch of its
    // own from the trunk's top.
    assert_eq!(g.branches.len(), 2, "{:?}", g.branches);
    let (trunk, fork) = (&g.branches[0], &g.branches[1]);
    assert!(trunk.base.norm() < 1e-6 && (trunk.end - V3::new(-0.6, 1.8, 0.0)).norm() < 1e-6, "{trunk:?}");
    assert_eq!((fork.parent, fork.order), (Some(0), 1));
    assert!((fork.end - V3::new(0.6, 1.8, 0.0)).norm() < 1e-6, "{fork:?}");
    let forks: Vec<&PlantBranch> = g.branches.iter().filter(|b| b.parent.is_some()).collect();
    for f in forks {
        assert!(f.base.y > 0.9 && f.end.y > 1.5, "a fork from the top of the trunk: {f:?}");
        // Its pivot on the axis it grows from, where the stems join (the trunk's top, 1.0).
        let axis = trunk.axis();
        let on_axis = axis.windows(2).map(|w| crate::model::mesh::segment_distance(&f.base, &w[0], &w[1]));
        assert!(on_axis.fold(f64::INFINITY, f64::min) < 0.01 && (f.base.y - 1.0).abs() < 0.05, "{f:?}");
        // The trunk has a joint there, the fork hangs from the segment after it.
        let first = g.branches[0].axis();
        assert!(first[f.parent_segment].y <= f.base.y + 1e-9, "{:?} {f:?}", g.branches[0]);
    }
    // The trunk bends where it turns into its larger fork: each bone lies on the axis.
    let trunk_axis = g.branches[0].axis();
    assert!(trunk_axis.iter().any(|p| (p - V3::new(0.0, 1.0, 0.0)).norm() < 0.05), "{trunk_axis:?}");
}

#[test]
fn a_file_nesting_its_meshes_says_which_branch_hangs_from_which() {
    // A stem starting on another stem: by contact it hangs from that stem; the file nests it
    // under the trunk's mesh, which it does not touch.
    let trunk = tube(V3::zeros(), V3::new(0.0, 1.0, 0.0), 0.08, 10, 8);
    let stem = tube(V3::new(0.0, 0.5, 0.0), V3::new(0.5, 0.9, 0.0), 0.02, 10, 6);
    let nested = tube(V3::new(0.3, 0.74, 0.0), V3::new(0.3, 0.9, 0.4), 0.02, 10, 6);
    let twig = |x: f64| tube(V3::new(x, 0.2, 0.0), V3::new(x, 0.4, 0.1), 0.01, 4, 6);
    let parent_of = |model: &Model, mesh: usize| {
        let g = compute_plant_graph(model).unwrap();
        let branch = g.owners[mesh][g.owners[mesh].len() / 2].branch as usize;
        g.branches[branch].parent.map(|p| p == g.owners[0][0].branch as usize)
    };
    let mut model = Model { meshes: vec![trunk, stem, nested] };
    assert_eq!(parent_of(&model, 2), Some(false), "by contact, from the other stem");
    model.meshes[2].parent = Some(0);
    assert_eq!(parent_of(&model, 2), Some(true), "as the file says, from the trunk");
    // A nesting the geometry does not bear out (most nested meshes far from their parent's) is
    // not followed.
    model.meshes.extend([twig(-0.9), twig(0.9)]);
    model.meshes[3].parent = Some(0);
    model.meshes[4].parent = Some(0);
    assert_eq!(parent_of(&model, 2), Some(false));
}

/// A graph of unit edges between the pairs `pairs` over `n` points.
fn unit_edges(n: usize, pairs: &[(usize, usize)]) -> Vec<Vec<(usize, f64)>> {
    let mut edges = vec![Vec::new(); n];
    for &(a, b) in pairs {
        edges[a].push((b, 1.0));
        edges[b].push((a, 1.0));
    }
    edges
}

#[test]
fn geodesic_distances_follow_the_edges_from_the_nearest_root() {
    let mut edges = vec![Vec::new(); 5];
    for (a, b, d) in [(0, 1, 1.0), (1, 2, 2.0), (2, 3, 0.5)] {
        edges[a].push((b, d));
        edges[b].push((a, d));
    }
    assert_eq!(level_sets::geodesic_distances(&edges, &[0]), [0.0, 1.0, 3.0, 3.5, f64::INFINITY]);
    assert_eq!(level_sets::geodesic_distances(&edges, &[0, 3]), [0.0, 1.0, 0.5, 0.0, f64::INFINITY]);
}

#[test]
fn a_fork_spanning_two_bands_starts_a_branch_and_a_stub_stays_with_its_parent() {
    // A stem 0-1-2-3 forking at 3 into 4-5 and the longer 6-7-8; a stub 9 off point 2.
    let edges = unit_edges(10, &[(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (3, 6), (6, 7), (7, 8), (2, 9)]);
    let level: Vec<i64> = level_sets::geodesic_distances(&edges, &[0]).iter().map(|&d| d as i64).collect();
    assert_eq!(level, [0, 1, 2, 3, 4, 5, 4, 5, 6, 3]);
    let tree = level_sets::band_tree(&edges, &level, 0);
    assert_eq!(tree.root, 0);
    assert_eq!(tree.children[2], [3, 9], "the stub's band part is its own node, on the band below");
    assert_eq!(tree.children[3], [4, 6]);
    assert_eq!(tree.order, [0, 1, 2, 3, 9, 4, 6, 5, 7, 8]);
    let chains = level_sets::branch_chains(&tree, &level, 2);
    let found: Vec<_> = chains.iter().map(|c| (c.parent, c.spine.clone(), c.carried.clone())).collect();
    assert_eq!(
        found,
        [(None, vec![0, 1, 2, 3, 6, 7, 8], vec![9]), (Some(0), vec![4, 5], vec![])],
        "the stub is carried off the trunk's axis"
    );
}

#[test]
fn points_in_one_band_joined_by_an_edge_are_one_node() {
    // A ring 1-2 at one level above 0: one node, named by its smaller point.
    let edges = unit_edges(4, &[(0, 1), (0, 2), (1, 2), (1, 3)]);
    let tree = level_sets::band_tree(&edges, &[0, 1, 1, 2], 0);
    assert_eq!(tree.members[1], [1, 2]);
    assert!(tree.members[2].is_empty());
    assert_eq!(tree.children[0], [1]);
    assert_eq!(tree.children[1], [3]);
}

/// An open tube of `sides` along the arc of radius `radius` about `centre` in the XY plane,
/// from angle `from` to `to` (radians), `rings` + 1 rings of radius `r`.
fn arc(centre: V3, radius: f64, [from, to]: [f64; 2], r: f64, rings: usize, sides: usize) -> Mesh {
    let mut m = Mesh { name: "arc".into(), ..Mesh::default() };
    for ring in 0..=rings {
        let a = from + (to - from) * ring as f64 / rings as f64;
        let out = V3::new(a.cos(), a.sin(), 0.0);
        for s in 0..sides {
            let t = std::f64::consts::TAU * s as f64 / sides as f64;
            let p = centre + out * radius + (out * t.cos() + V3::z() * t.sin()) * r;
            m.points.push([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    join_rings(&mut m, rings, sides);
    m
}

#[test]
fn a_stem_curving_in_one_plane_is_a_branch_not_a_leaf() {
    // A thin stem bowed into a half circle is as flat as a card, and its faces, looking out all
    // round it, face along its thin axis by 2/pi on average: a card's face all along it.
    let trunk = tube(V3::zeros(), V3::new(0.0, 1.0, 0.0), 0.05, 10, 8);
    let bow = arc(V3::new(0.2, 0.5, 0.0), 0.15, [std::f64::consts::PI, 0.0], 0.004, 60, 8);
    let g = compute_plant_graph(&merged(&[trunk, bow])).unwrap();
    assert_eq!(g.leaf_pieces, [false, false]);
    assert_eq!(g.branches.len(), 2, "{:?}", g.branches);
    assert_eq!(g.branches[1].parent, Some(0));
    assert!((g.branches[1].base - V3::new(0.05, 0.5, 0.0)).norm() < 0.03, "{:?}", g.branches[1].base);
}

#[test]
fn a_stem_growing_from_its_parents_very_base_hangs_from_it() {
    // A twig starting where its parent stem leaves the trunk, touching nothing else as near:
    // another stem passes 0.02 from it and the trunk is 0.04 away. Hung from either it would
    // tear away from the stem it grows on.
    let trunk = tube(V3::zeros(), V3::new(0.0, 1.0, 0.0), 0.05, 10, 8);
    let stem = tapered(V3::new(0.06, 0.5, 0.0), V3::new(0.4, 0.8, 0.0), [0.015, 0.005], 10, 6);
    let twig = tapered(V3::new(0.09, 0.53, 0.012), V3::new(0.2, 0.6, 0.3), [0.006, 0.002], 10, 6);
    let other = tapered(V3::new(0.0, 0.62, 0.1), V3::new(0.3, 0.62, 0.1), [0.01, 0.004], 10, 6);
    let g = compute_plant_graph(&merged(&[trunk, stem, twig, other])).unwrap();
    // Each piece's branch, by the branch carrying its middle ring (11 rings of 8, then of 6).
    let of = |piece: usize| g.owners[0][88 + 66 * piece + 33].branch as usize;
    assert_eq!(g.branches[of(0)].parent, Some(0), "{:?}", g.branches);
    assert_eq!(g.branches[of(1)].parent, Some(of(0)), "{:?}", g.branches);
    assert_eq!(g.branches[of(2)].parent, Some(0), "{:?}", g.branches);
}

#[test]
fn a_stem_closing_to_a_point_hangs_by_its_base_and_the_trunk_stays_the_trunk() {
    // The stem's last ring is one point over: its edges there have no length. Were they skipped,
    // its tip would look as wide as its long edges, its base the narrow end, and the cheapest
    // tree would hang the trunk from it, its foot swinging with the stem.
    let trunk = tapered(V3::zeros(), V3::new(0.0, 1.0, 0.0), [0.05, 0.03], 4, 4);
    let stem = tapered(V3::new(0.05, 0.3, 0.0), V3::new(0.5, 0.55, 0.0), [0.02, 0.0], 3, 4);
    let g = compute_plant_graph(&merged(&[trunk, stem])).unwrap();
    assert_eq!(g.branches.len(), 2, "{:?}", g.branches);
    assert!(g.branches[0].base.y < 0.05, "the trunk starts at its foot: {:?}", g.branches[0]);
    assert_eq!(g.branches[1].parent, Some(0));
    assert!((g.branches[1].base - V3::new(0.05, 0.3, 0.0)).norm() < 0.05, "{:?}", g.branches[1]);
    assert_eq!(g.owners[0][..20].iter().map(|o| o.branch).max(), Some(0), "the trunk's points are its own");
}

#[test]
fn a_piece_that_is_one_stem_stays_one_straight_bone_however_it_bends() {
    // An L of one piece (up 1, then out 0.6) and no fork: one stem, modelled to move as one, so
    // its leaves lying along it stay on it.
    let up = tube(V3::zeros(), V3::new(0.0, 1.0, 0.0), 0.04, 10, 8);
    let out = tube(V3::new(0.0, 1.0, 0.0), V3::new(0.6, 1.0, 0.0), 0.04, 6, 8);
    let mut m = crate::model::mesh::merge(&[up, out]);
    let n = 8u32;
    for s in 0..n {
        m.face_vertex_counts.push(4);
        m.face_vertex_indices.extend([10 * n + s, 10 * n + (s + 1) % n, 11 * n + (s + 1) % n, 11 * n + s]);
    }
    let g = compute_plant_graph(&Model { meshes: vec![m] }).unwrap();
    assert_eq!(g.branches.len(), 1, "one stem: {:?}", g.branches);
    assert!(g.branches[0].bends.is_empty(), "one stem of one piece moves as one: {:?}", g.branches[0]);
}

#[test]
fn a_branch_grown_from_welded_wood_gets_a_joint_on_its_parent_where_it_grows() {
    let stem = |parent: Option<usize>, base: V3, end: V3| PlantBranch {
        parent,
        order: usize::from(parent.is_some()),
        base,
        bends: Vec::new(),
        end,
        parent_segment: 0,
        thickness: 0.01,
        leaves: 0,
    };
    let mut branches = vec![
        stem(None, V3::zeros(), V3::new(0.0, 1.0, 0.0)),
        stem(Some(0), V3::new(0.0, 0.6, 0.0), V3::new(0.4, 0.9, 0.0)),
        // Within the gap of the first's joint: no second joint.
        stem(Some(0), V3::new(0.0, 0.61, 0.0), V3::new(-0.4, 0.9, 0.0)),
        stem(Some(1), V3::new(0.2, 0.75, 0.0), V3::new(0.3, 1.0, 0.0)),
    ];
    super::stems::add_junction_joints(&mut branches, &[true, false, false, false], 1.0);
    assert_eq!(branches[0].bends, [V3::new(0.0, 0.6, 0.0)]);
    assert!(branches[1].bends.is_empty(), "a stem of its own moves as one");
    assert_eq!(branches.iter().map(|b| b.parent_segment).collect::<Vec<_>>(), [0, 0, 1, 0]);
}
