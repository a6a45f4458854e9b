"""How whole a bound plant stays as Pixar's UsdSkel skins it, against its generator's record of
which piece hangs from which (ez-tree's `truth.json`; for windcap's synth shrub, each leaf card's
nearest bark): at FRAMES frames over the clip, against the first, as shares of the plant's
height, pieces touching at rest (a branch and its parent branch, a leaf and its branch) part by
`separation_p99`, edges stretch by `stretch_p99`, the trunk's foot moves by `foot`, and points
move by `motion_p95`. Used by tools/tests/test_wholeness.py and tools/bench_wholeness.py."""

import json

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel
from scipy.spatial import cKDTree

FRAMES = 12


def usd_skinned_world(stage, t):
    """Every mesh's points skinned by UsdSkel at clip frame t, taken to world space, in the
    order windcap writes them; and the meshes."""
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.TraverseInstanceProxies())
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root.GetPath()}/Skeleton"))
    query = cache.GetSkelQuery(skel)
    time = Usd.TimeCode(stage.GetStartTimeCode() + t)
    xforms = query.ComputeSkinningTransforms(time)
    world_from_skel = np.array(UsdGeom.Xformable(skel.GetPrim()).ComputeLocalToWorldTransform(time))
    meshes = [p for p in stage.GetPrimAtPath(f"{root.GetPath()}/Geom").GetChildren()]
    out = []
    for prim in meshes:
        points = UsdGeom.Mesh(prim).GetPointsAttr().Get()
        assert cache.GetSkinningQuery(prim).ComputeSkinnedPoints(xforms, points, time)
        p = np.c_[np.array(points, dtype=np.float64), np.ones(len(points))] @ world_from_skel
        out.append(p[:, :3])
    return out, meshes


def pieces_of(stage):
    """Each mesh's connected pieces (scipy's connected components over its faces), numbered
    over the plant, and which meshes are leaves."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    labels, leaf, base = [], [], 0
    for prim in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren():
        mesh = UsdGeom.Mesh(prim)
        n = len(mesh.GetPointsAttr().Get())
        counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
        idx = np.array(mesh.GetFaceVertexIndicesAttr().Get())
        starts = np.r_[0, np.cumsum(counts)[:-1]]
        a = np.concatenate([idx[s:s + c] for s, c in zip(starts, counts)])
        b = np.concatenate([np.roll(idx[s:s + c], -1) for s, c in zip(starts, counts)])
        _, lab = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
        labels.append(lab + base)
        base += lab.max() + 1
        leaf.append(np.full(n, prim.GetName() == "leaves"))
    return np.concatenate(labels), np.concatenate(leaf)


def hanging(truth, piece, leaf, rest):
    """Per piece, the piece it hangs from: ez-tree's own record; for the synth shrub, a leaf
    card hangs from the bark piece nearest it (its generator puts each card's stalk on a twig)."""
    parent = {}
    if truth is not None:
        branch_of = np.full(len(piece), -1)
        for k, b in enumerate(truth["branches"]):
            branch_of[b["first"]:b["first"] + b["count"]] = k
        piece_of_branch = {k: piece[b["first"]] for k, b in enumerate(truth["branches"])}
        for k, b in enumerate(truth["branches"]):
            if b["parent"] >= 0:
                parent[piece_of_branch[k]] = piece_of_branch[b["parent"]]
        for lf in truth["leaves"]:
            parent[piece[lf["first"]]] = piece_of_branch[lf["branch"]]
        return parent, branch_of == 0
    bark = ~leaf
    tree = cKDTree(rest[bark])
    for p in np.unique(piece[leaf]):
        _, i = tree.query(rest[piece == p])
        parent[p] = piece[np.flatnonzero(bark)[i[0]]]
    lowest = piece[bark][np.argmin(rest[bark][:, 1])]
    return parent, piece == lowest


def measure(path, truth):
    """The figures of the bound plant at `path` (a `plant.usda`), `truth` its generator's record
    (ez-tree's `truth.json`; None for windcap's shrub)."""
    stage = Usd.Stage.Open(str(path))
    span = int(stage.GetEndTimeCode() - stage.GetStartTimeCode())
    frames = [np.vstack(usd_skinned_world(stage, t)[0]) for t in np.linspace(0, span, FRAMES).round().astype(int)]
    rest = np.vstack([np.array(UsdGeom.Mesh(p).GetPointsAttr().Get(), dtype=np.float64)
                      for p in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren()])
    piece, leaf = pieces_of(stage)
    parent, trunk = hanging(truth, piece, leaf, rest)
    height = np.ptp(rest[:, 1])
    moved = np.max([np.linalg.norm(f - frames[0], axis=1) for f in frames], axis=0)
    # Touching at rest: pairs of points within 0.5% of the height, one piece hanging from the other.
    pairs = cKDTree(rest).query_pairs(0.005 * height, output_type="ndarray")
    pa, pb = piece[pairs[:, 0]], piece[pairs[:, 1]]
    related = np.array([parent.get(a) == b or parent.get(b) == a for a, b in zip(pa, pb)], dtype=bool)
    pairs = pairs[related]
    gap = lambda f: np.linalg.norm(f[pairs[:, 0]] - f[pairs[:, 1]], axis=1)  # noqa: E731
    separation = np.max([gap(f) - gap(frames[0]) for f in frames], axis=0).clip(0)
    # Edges of every polygon.
    edges, base = [], 0
    for prim in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren():
        mesh = UsdGeom.Mesh(prim)
        counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
        idx = np.array(mesh.GetFaceVertexIndicesAttr().Get())
        starts = np.r_[0, np.cumsum(counts)[:-1]]
        for s, c in zip(starts, counts):
            f = idx[s:s + c] + base
            edges.append(np.c_[f, np.roll(f, -1)])
        base += len(mesh.GetPointsAttr().Get())
    edges = np.vstack(edges)
    length = lambda f: np.linalg.norm(f[edges[:, 0]] - f[edges[:, 1]], axis=1)  # noqa: E731
    first = length(frames[0])
    keep = first > 1e-9 * height
    stretch = np.max([np.abs(length(f)[keep] / first[keep] - 1) for f in frames], axis=0)
    leaf_edges = leaf[edges[keep, 0]]
    foot = trunk & (rest[:, 1] < rest[trunk, 1].min() + 0.02 * height)
    return {
        "separation_p99": np.percentile(separation, 99) / height,
        "stretch_p99": np.percentile(stretch, 99),
        "leaf_stretch_p99": np.percentile(stretch[leaf_edges], 99),
        "foot": moved[foot].max() / height,
        "motion_p95": np.percentile(moved, 95) / height,
        "pairs": len(pairs),
    }


def joint_positions(stage):
    """The bound skeleton's joints at the bind pose, in world space."""
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/PlantAnim/Skeleton"))
    world_from_skel = np.array(UsdGeom.Xformable(skel.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    bind = np.array([np.array(m) for m in skel.GetBindTransformsAttr().Get()])
    at = np.c_[bind[:, 3, :3], np.ones(len(bind))] @ world_from_skel
    topology = UsdSkel.Topology(skel.GetJointsAttr().Get())
    return at[:, :3], [topology.GetParent(j) for j in range(len(bind))]


def axis_samples(stems, step):
    """Points along every stem's axis, `step` apart at most, and their stem."""
    out, stem = [], []
    for k, s in enumerate(stems):
        axis = np.array(s["axis"])
        for a, b in zip(axis[:-1], axis[1:]):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
            out.append(a + np.linspace(0, 1, n, endpoint=False)[:, None] * (b - a))
            stem.append(np.full(n, k))
        out.append(axis[-1:])
        stem.append([k])
    return np.vstack(out), np.concatenate(stem)


def obj_points(path):
    return np.array([[float(x) for x in line.split()[1:4]] for line in open(path) if line.startswith("v ")])


def measure_one_piece(path, folder):
    """The figures of a bound one-piece plant at `path` against its welder's record in `folder`
    (tools/plants/weld.py's `tree.obj` and `weld.json`), as shares of the height: how far each leaf's stalk
    (its point nearest its own stem's axis) moves off the nearest wood point of that stem (p99),
    how much wood edges of 0.05% of the height or more change length (p99, a ratio), the trunk's foot's
    motion, the points' and the crown's (the top third's) motion (p95), the share of stems whose
    tip moves, the share of stems longer than 5% of the height with a joint within 2% of the
    height of their pivot (their axis's first point), and how far bones lie off the axes (p90)."""
    weld = json.loads((folder / "weld.json").read_text())
    stage = Usd.Stage.Open(str(path))
    span = int(stage.GetEndTimeCode() - stage.GetStartTimeCode())
    meshes = stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren()
    bound = np.vstack([np.array(UsdGeom.Mesh(p).GetPointsAttr().Get(), dtype=np.float64) for p in meshes])
    # The bound meshes' points in the OBJ's order (the reader numbers them as the faces use them).
    distance, order = cKDTree(bound).query(obj_points(folder / "tree.obj"))
    assert distance.max() < 1e-5 * np.ptp(bound[:, 1]), "the bound plant's points are the OBJ's"
    frames = [np.vstack(usd_skinned_world(stage, t)[0])[order]
              for t in np.linspace(0, span, FRAMES).round().astype(int)]
    rest = frames[0]
    height = np.ptp(bound[:, 1])
    stems = weld["stems"]
    n_wood = weld["wood_points"]
    wood_stem = np.array(weld["wood_stem"])
    wood = rest[:n_wood]
    moved = np.max([np.linalg.norm(f - rest, axis=1) for f in frames], axis=0)
    # Each leaf's stalk (the corner or edge midpoint of its card nearest its stem's axis: cards
    # grow from the middle of an edge) and the nearest wood point of its own stem. A card's
    # points move together, so a midpoint moves as the mean of its corners.
    stalk, anchor = [], []
    by_stem = {k: np.flatnonzero(wood_stem == k) for k in range(len(stems))}
    trees = {}
    for lf in weld["leaves"]:
        k = lf["stem"]
        if len(by_stem[k]) == 0:
            continue
        card = np.arange(lf["first"], lf["first"] + lf["count"])
        axis, _ = axis_samples([stems[k]], 0.001 * height)
        ends = [(a, a) for a in card] + [(a, b) for a, b in zip(card, np.roll(card, -1))]
        at = np.array([0.5 * (rest[a] + rest[b]) for a, b in ends])
        s = ends[np.argmin(cKDTree(axis).query(at)[0])]
        if k not in trees:
            trees[k] = cKDTree(wood[by_stem[k]])
        stalk.append(s)
        anchor.append(by_stem[k][trees[k].query(0.5 * (rest[s[0]] + rest[s[1]]))[1]])
    stalk, anchor = np.array(stalk), np.array(anchor)
    gap = lambda f: np.linalg.norm(0.5 * (f[stalk[:, 0]] + f[stalk[:, 1]]) - f[anchor], axis=1)  # noqa: E731
    off = np.max([np.abs(gap(f) - gap(rest)) for f in frames], axis=0)
    # Wood edges.
    idx = np.array([[int(v) - 1 for v in line.split()[1:]] for line in open(folder / "tree.obj")
                    if line.startswith("f ")][:weld["wood_faces"]])
    edges = np.unique(np.sort(np.vstack([idx[:, [0, 1]], idx[:, [1, 2]], idx[:, [2, 0]]]), axis=1), axis=0)
    length = lambda f: np.linalg.norm(f[edges[:, 0]] - f[edges[:, 1]], axis=1)  # noqa: E731
    first = length(rest)
    keep = first >= 0.0005 * height
    stretch = np.max([np.abs(length(f)[keep] / first[keep] - 1) for f in frames], axis=0)
    lowest = wood[:, 1].min()
    trunk = by_stem[0]
    foot = moved[trunk][wood[trunk, 1] < wood[trunk, 1].min() + 0.02 * height].max() / height
    crown = rest[:, 1] > lowest + 2 / 3 * height
    # Each stem's tip: its wood point nearest its axis's end.
    tips = [by_stem[k][cKDTree(wood[by_stem[k]]).query(np.array(s["axis"][-1]))[1]]
            for k, s in enumerate(stems) if len(by_stem[k])]
    tips_moving = np.mean(moved[tips] > 0.001 * height)
    # Joints at the true pivots, bones on the axes.
    joints, parents = joint_positions(stage)
    long = [s for s in stems[1:] if np.sum(np.linalg.norm(np.diff(s["axis"], axis=0), axis=1)) > 0.05 * height]
    near = cKDTree(joints).query(np.array([s["axis"][0] for s in long]))[0] if long else np.zeros(0)
    samples, _ = axis_samples(stems, 0.001 * height)
    bone_points = np.vstack([joints[p] + t * (joints[j] - joints[p])
                             for j, p in enumerate(parents) if p >= 0 for t in np.linspace(0, 1, 9)])
    bone_off = cKDTree(samples).query(bone_points)[0]
    return {
        "stalk_p99": np.percentile(off, 99) / height,
        "stalk_p90": np.percentile(off, 90) / height,
        "wood_stretch_p99": np.percentile(stretch, 99),
        "foot": foot,
        "motion_p95": np.percentile(moved, 95) / height,
        "crown_p95": np.percentile(moved[crown], 95) / height,
        "tips_moving": float(tips_moving),
        "pivots_found": float(np.mean(near <= 0.02 * height)) if long else 1.0,
        "bone_off_p90": np.percentile(bone_off, 90) / height,
        "stems": len(stems),
        "long_stems": len(long),
    }
