"""Plants that stay whole, judged as Pixar's UsdSkel skins them: plants windcap did not model
(ez-tree's oak and bush, from its npm package, with the generator's own hierarchy as the truth
of which piece hangs from which) and windcap's own synth-mesh shrub, bound with default options
to skeletons from the default shot and from real footage (tree.avi). At 12 frames over the clip,
against the first, as shares of the plant's height: pieces touching at rest (a branch and its
parent branch, a leaf and its branch) stay together, edges keep their length (leaves rigid), the
trunk's foot stays put, and the crown moves at least as much as with --retarget capture."""

import json
import pathlib
import subprocess

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from scipy.spatial import cKDTree

from test_bind import usd_skinned_world
from usdcheck import validate

ROOT = pathlib.Path(__file__).resolve().parents[2]
FRAMES = 12


@pytest.fixture(scope="module")
def plants(windcap, tmp_path_factory):
    """Each plant's mesh and, per point (in the order windcap writes the meshes' points), the
    piece it belongs to, the piece that piece hangs from, whether it is a leaf, whether it is
    the trunk's."""
    out = tmp_path_factory.mktemp("plants")
    found = {}
    for name, preset in [("oak", "Oak Medium"), ("bush", "Bush 1")]:
        subprocess.run(["node", ROOT / "tools" / "plants" / "ez_tree.mjs", preset, "7", out / name], check=True)
        truth = json.loads((out / name / "truth.json").read_text())
        found[name] = (out / name / "tree.obj", truth)
    windcap("synth-mesh", "--out", out / "shrub")
    found["shrub"] = (out / "shrub" / "shrub.glb", None)
    return found


@pytest.fixture(scope="module")
def skeletons(windcap, default_extract, tmp_path_factory):
    folder = pathlib.Path(__import__("os").environ.get("WINDCAP_REAL_FOOTAGE", ROOT / "target" / "real-footage"))
    out = tmp_path_factory.mktemp("tree")
    windcap("extract", folder / "tree.avi", "--out", out)
    return {"default": default_extract / "skeleton.usda", "tree.avi": out / "skeleton.usda"}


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


def hanging(name, truth, piece, leaf, rest):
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


def measure(path, name, truth):
    stage = Usd.Stage.Open(str(path))
    span = int(stage.GetEndTimeCode() - stage.GetStartTimeCode())
    frames = [np.vstack(usd_skinned_world(stage, t)[0]) for t in np.linspace(0, span, FRAMES).round().astype(int)]
    rest = np.vstack([np.array(UsdGeom.Mesh(p).GetPointsAttr().Get(), dtype=np.float64)
                      for p in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren()])
    piece, leaf = pieces_of(stage)
    parent, trunk = hanging(name, truth, piece, leaf, rest)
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


@pytest.fixture(scope="module")
def measured(windcap, plants, skeletons, tmp_path_factory):
    """Each plant bound to each skeleton, by its structure and by the capture, measured."""
    done = {}

    def get(name, skeleton):
        if (name, skeleton) not in done:
            mesh, truth = plants[name]
            out = tmp_path_factory.mktemp(f"{name}-{skeleton}")
            results = {}
            for retarget in ["structure", "capture"]:
                path = out / retarget / "plant.usda"
                run = windcap("bind", "--skeleton", skeletons[skeleton], "--mesh", mesh, "--out", path,
                              "--retarget", retarget, "--json")
                assert validate(path) == []
                results[retarget] = (measure(path, name, truth), json.loads(run.stdout)["counts"])
            assert (out / "structure" / "plant_retarget.png").is_file()
            print(f"{name} on {skeleton}: structure {results['structure'][0]}; capture {results['capture'][0]}; "
                  f"windcap says {results['structure'][1]['wholeness']}")
            done[(name, skeleton)] = results
        return done[(name, skeleton)]

    return get


@pytest.mark.parametrize("skeleton", ["default", "tree.avi"])
@pytest.mark.parametrize("name", ["oak", "bush", "shrub"])
def test_a_plant_bound_by_its_own_structure_keeps_its_shape_and_moves(measured, name, skeleton):
    results = measured(name, skeleton)
    (ours, counts), (theirs, _) = results["structure"], results["capture"]
    assert ours["stretch_p99"] <= 0.05 and ours["leaf_stretch_p99"] <= 0.001
    assert ours["foot"] <= 0.005, "the trunk's foot stays put"
    assert ours["motion_p95"] >= theirs["motion_p95"]
    assert counts["wholeness"]["branches_moving"] >= 0.9
    # windcap's own figures are UsdSkel's (the same skinning, the same edges).
    w = counts["wholeness"]
    assert abs(w["stretch_p99"] - ours["stretch_p99"]) <= 0.01
    assert abs(w["motion_p95"] - ours["motion_p95"]) <= 0.02


@pytest.mark.parametrize("skeleton", ["default", "tree.avi"])
@pytest.mark.parametrize("name", ["oak", "bush", "shrub"])
def test_touching_pieces_stay_together(measured, name, skeleton):
    """Against the generator's own hierarchy: a stem windcap hangs from another piece than the
    one it grew from parts from it."""
    (ours, _), (theirs, _) = measured(name, skeleton)["structure"], measured(name, skeleton)["capture"]
    assert ours["pairs"] > 0, "the plant has pieces touching at rest to judge"
    assert ours["separation_p99"] <= 0.005
