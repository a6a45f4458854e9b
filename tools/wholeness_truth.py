"""How whole a bound plant stays as Pixar's UsdSkel skins it, against its generator's record of
which piece hangs from which (ez-tree's `truth.json`; for windcap's synth shrub, each leaf card's
nearest bark): at FRAMES frames over the clip, against the first, as shares of the plant's
height, pieces touching at rest (a branch and its parent branch, a leaf and its branch) part by
`separation_p99`, edges stretch by `stretch_p99`, the trunk's foot moves by `foot`, and points
move by `motion_p95`. Used by tools/tests/test_wholeness.py and tools/bench_wholeness.py."""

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
