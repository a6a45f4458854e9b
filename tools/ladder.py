"""The ladder: which stage of windcap's front end loses the motion on a photoreal shot.

Each rung replaces one more stage's input with the shot's exact truth (tools/photoreal_truth.py)
and runs the rest of windcap on it with its defaults:

- `windcap`: `windcap extract` on the footage, as a user would; `its features on the plant`,
  the same rig measured on the features whose point is on the plant alone (what features on
  scenery cost);
- `a perfect 21 px window tracker` (7 px): the same features on the plant, each moved by the
  mean true motion of its window (`window_motion`): what any tracker that follows a window's
  motion, without drift or loss, gives the rest of windcap;
- `exact features`: the same features (those on the plant), each followed exactly from where it
  starts (the true projection of its point at every frame, hidden or not), then `windcap
  cluster` and `windcap skeleton`;
- `exact dense`: about DENSE points spread over the plant at the first frame, followed exactly;
- `true groups`: those dense tracks with the true groups (the trunk's children's subtrees, as
  bench_photoreal scores them) as the hierarchy's cut, then `windcap skeleton`; `a level
  finer`, the subtrees of the branches forking from those;
- `a similarity per true group`: what one free 2D similarity per true group and frame explains
  (the capture report's `group_similarity` on the rung above): the ceiling of a rig with one
  rigid part per group.

Per rung: the features used, the automatic cut's groups (and the true count), its ARI against
the true groups and the best ARI of any cut of its dendrogram, and the share of the motion one
rigid similarity per frame leaves that the rig reproduces: of the features' *true* motion (their
points followed exactly from where each track starts), and as the capture report says (against
the tracks themselves; the same on the exact rungs, whose tracks are the truth). The rig's predictions are the report's own
(each feature's replica point skinned by its tip joint and projected), recomputed here and
checked against `report.json`.

    .venv/bin/python tools/bench_photoreal.py --ladder [--only NAME ...]
    .venv/bin/python tools/ladder.py SHOT_DIR WORK_DIR     # one shot (a kept one: tests/data/photoreal/*)
"""

import copy
import json
import pathlib
import subprocess
import sys

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from cluster_truth import cut_agreement  # noqa: E402
from photoreal_truth import SCENERY, Shot  # noqa: E402
from skel_poses import skel_world  # noqa: E402

DENSE = 750
WINDOWS = [("a perfect 21 px window tracker", 10), ("a perfect 7 px window tracker", 3)]
RUNGS = ["windcap", "windcap, its features on the plant", *[r for r, _ in WINDOWS], "exact features", "exact dense", "true groups", "a similarity per true group",
         "true groups, a level finer", "a similarity per true group, a level finer"]


def run(windcap, *args):
    subprocess.run([str(windcap), *map(str, args)], check=True, capture_output=True, text=True)


def load(path):
    return json.loads(pathlib.Path(path).read_text())


def tracks_file(template, ids, positions):
    """A `tracks.json` like `template` holding the tracks `positions` (frames x n x 2) under
    `ids`: every feature complete, the camera still."""
    t = copy.deepcopy(template)
    t.pop("camera", None)
    t["camera_rms_px"], t["camera_references"] = 0.0, 0
    t["frames"] = positions.shape[0]
    t["plant_extent"] = t["plant_extent"][: t["frames"]]
    t.pop("source_times", None)
    t["features"] = [{"id": int(i), "positions": positions[:, j].tolist()} for j, i in enumerate(ids)]
    t["requested"] = t["complete"] = t["candidates"] = len(ids)
    t["noise_px"], t["still"] = 0.0, 0
    return t


def cast_features(shot, features, frames=None):
    """Per feature of a `tracks.json`, the object (0: the sky, or never tracked within the first
    `frames`) and the point in its own space that its position hits at its first tracked frame."""
    firsts = [next((t for t, p in enumerate(f["positions"][:frames]) if p is not None), -1) for f in features]
    objects, local = np.zeros(len(features), np.int64), np.zeros((len(features), 3))
    for f0 in sorted(set(firsts) - {-1}):
        sel = np.array(firsts) == f0
        starts = np.array([f["positions"][f0] for f, s in zip(features, sel) if s], np.float64)
        objects[sel], local[sel] = shot.cast(f0, starts)
    return objects, local


def plant_features(shot, tracks):
    """The features of a `tracks.json` whose point is on the plant: the features, their first
    tracked frames, and the objects and points (in the objects' own space) they start on."""
    n_frames = min(tracks["frames"], shot.frames)
    objects, local = cast_features(shot, tracks["features"], n_frames)
    role = shot.role[objects]
    on = (objects > 0) & (role > 0) & (role < SCENERY)
    features = [f for f, keep in zip(tracks["features"], on) if keep]
    firsts = [next(t for t, p in enumerate(f["positions"][:n_frames]) if p is not None) for f in features]
    return features, np.array(firsts), objects[on], local[on]


def exact_features(shot, tracks):
    """Tracks' features on the plant, each followed exactly from its first frame: their ids, the
    exact positions (frames x n x 2) and the objects they lie on."""
    features, _, objects, local = plant_features(shot, tracks)
    n_frames = min(tracks["frames"], shot.frames)
    return [f["id"] for f in features], shot.follow(objects, local)[:n_frames], objects


def window_motion(shot, frame, starts, half, samples=5):
    """Where a perfect window tracker takes windows centred on `starts` (n x 2) at `frame`, at
    every frame (frames x n x 2): each start moved by the Gaussian-weighted (sigma half the
    half-window, as windcap's refinement weighs) mean true motion of a `samples` x `samples`
    grid over its window, the sky weighing nothing. No drift, no loss: the best any tracker
    that follows a window's motion can do."""
    g = np.linspace(-half, half, samples)
    offsets = np.array([(x, y) for y in g for x in g])
    objects, local = shot.cast(frame, (starts[:, None, :] + offsets[None]).reshape(-1, 2))
    at = shot.follow(objects, local).reshape(shot.frames, len(starts), len(offsets), 2)
    weight = np.exp(-(offsets**2).sum(1) / (2 * (0.5 * half) ** 2))[None, :] * (objects.reshape(len(starts), -1) > 0)
    moved = np.nan_to_num(at - at[frame:frame + 1])
    return starts[None] + (moved * weight[None, :, :, None]).sum(2) / weight.sum(1)[None, :, None]


def window_features(shot, tracks, half):
    """Tracks' features on the plant followed by a perfect window tracker of side 2 half + 1
    from where each starts (`window_motion`): their ids, positions (frames x n x 2) and the
    objects they start on."""
    features, firsts, objects, _ = plant_features(shot, tracks)
    n_frames = min(tracks["frames"], shot.frames)
    out = np.zeros((n_frames, len(features), 2))
    for f0 in sorted(set(firsts.tolist())):
        sel = np.nonzero(firsts == f0)[0]
        starts = np.array([features[j]["positions"][f0] for j in sel], np.float64)
        out[:, sel] = window_motion(shot, f0, starts, half)[:n_frames]
    return [f["id"] for f in features], out, objects


def dense_points(shot, count=DENSE):
    """About `count` points spread over the plant at frame 0 (a grid over its pixels in the id
    pass), as (objects, local points)."""
    ids = shot.ids(0)
    plant = (shot.role[ids] > 0) & (shot.role[ids] < SCENERY)
    ys, xs = np.nonzero(plant)
    step = max(1, int(np.sqrt(len(xs) / count)))
    keep = (xs % step == 0) & (ys % step == 0)
    pixels = np.c_[xs[keep], ys[keep]].astype(np.float64) * shot.scale
    objects, local = shot.cast(0, pixels)
    on = objects > 0
    return objects[on], local[on]


def true_hierarchy(template, ids, positions, labels):
    """A `hierarchy.json` like `template` whose cut is the true groups `labels`: Ward's linkage
    of the first frame's screen distances with every pair of different groups set apart, so
    the groups merge last."""
    from scipy.cluster.hierarchy import linkage
    from scipy.spatial.distance import pdist

    d = pdist(positions[0])
    apart = pdist(labels[:, None], lambda a, b: float(a[0] != b[0]))
    z = linkage(d + apart * (10.0 * d.max() + 1.0), "ward")
    _, dense = np.unique(labels, return_inverse=True)
    h = copy.deepcopy(template)
    k = int(dense.max() + 1)
    h["features"] = [int(i) for i in ids]
    h["frames"] = positions.shape[0]
    h["inlier_frames"], h["rejected_frames"] = list(range(positions.shape[0] - 1)), []
    h["frame_means"] = [0.0] * (positions.shape[0] - 1)
    h["linkage"] = [[int(a), int(b), float(c), int(n)] for a, b, c, n in z]
    h["cuts"] = [{"groups": k, "labels": dense.tolist()}]
    h["terminal_labels"] = dense.tolist()
    h["cut_height"] = float((z[-k, 2] + z[-k + 1, 2]) / 2) if k > 1 else float(z[-1, 2] + 1)
    h["cut_reason"] = f"{k} groups: the true groups"
    return h


def figures(shot, work, truth_labels, exact=True):
    """The rung's figures from its `hierarchy.json`, `report.json` and rig, `truth_labels` the
    true group of each of the hierarchy's features."""
    h, r = load(work / "hierarchy.json"), load(work / "report.json")
    truth, recomputed, _ = rig_against_truth(shot, work, load(work / "tracks.json"), exact)
    assert abs(recomputed - r["fidelity"]["rig"]["beyond_one_similarity"]) < 1e-5, (work, recomputed)
    on = truth_labels >= 0
    cut, best = cut_agreement(truth_labels, h)
    return {
        "features": len(h["features"]),
        "groups": int(h["cuts"][0]["groups"]),
        "true_groups": int(len(set(truth_labels[on]))),
        "cut_ari": cut,
        "best_ari": best,
        "rig": truth,
        "report": r["fidelity"]["rig"]["beyond_one_similarity"],
        "group_similarity": r["fidelity"]["group_similarity"]["beyond_one_similarity"],
    }


def quaternion_matrix(q):
    """skeleton.json's [w, x, y, z] as a rotation matrix."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()


def rig_predictions(work):
    """Where the rig in `work` puts each measured feature at every frame, as the capture report
    does: its replica point, skinned by its tip joint and projected back by the skeleton's pixel
    scale, depth dropped. Returns {id: frames x 2}."""
    sk, report = load(work / "skeleton.json"), load(work / "report.json")
    upp, base = sk["scene_units_per_pixel"], np.array(sk["base_px"], np.float64)
    tips = {j["terminal_label"]: k for k, j in enumerate(sk["joints"]) if j["kind"] == "tip"}
    rotations, positions = skel_world(work / "skeleton.usda", sk["frames"])
    out = {}
    for f in report["per_feature"]:
        k = tips[f["group"]]
        bind = sk["bind_transforms"][k]
        at = np.array(sk["joints"][k]["replica_points"][f["point"]], np.float64)
        local = quaternion_matrix(bind["rotation"]).T @ (at - np.array(bind["translation"]))
        p = np.einsum("fab,b->fa", rotations[:, k], local) + positions[:, k]
        out[f["id"]] = np.stack([p[:, 0] / upp + base[0], base[1] - p[:, 1] / upp], axis=1)
    return out


def beyond_one_similarity(predicted, actual):
    """1 - SSE(rig) / SSE(one least-squares similarity per frame carrying every point from frame
    0), over the points and frames `actual` (frames x n x 2, NaN where not measured) holds."""
    rig = np.nansum((predicted - actual) ** 2)
    z = actual[..., 0] + 1j * actual[..., 1]
    one = 0.0
    for t in range(1, len(z)):
        ok = np.isfinite(z[0]) & np.isfinite(z[t])
        if ok.sum() < 2:
            continue
        a = np.c_[z[0, ok], np.ones(ok.sum())]
        coef, *_ = np.linalg.lstsq(a, z[t, ok], rcond=None)
        one += float(np.sum(np.abs(a @ coef - z[t, ok]) ** 2))
    return 1.0 - rig / one if one > 1e-12 else float("nan")


def rig_against_truth(shot, work, tracks, exact=False, on_plant=False):
    """The rig's share of what one similarity per frame leaves of the *true* motion of the
    features it measures (their points followed exactly from where each starts in `tracks`;
    the tracks themselves where they are `exact`; with `on_plant`, only those whose point is on
    the plant), and the same against the tracks (the capture report's figure, recomputed), and how many features they are measured on."""
    predicted = rig_predictions(work)
    by_id = {f["id"]: f for f in tracks["features"]}
    ids = [i for i in predicted if i in by_id]
    n = min(len(next(iter(predicted.values()))), shot.frames)
    seen = np.array([[p if p is not None else [np.nan, np.nan] for p in by_id[i]["positions"][:n]] for i in ids])
    seen = np.transpose(seen, (1, 0, 2)).astype(np.float64)
    rig = np.transpose(np.array([predicted[i][:n] for i in ids]), (1, 0, 2))
    if exact:
        return beyond_one_similarity(rig, seen), beyond_one_similarity(rig, seen), len(ids)
    objects, local = cast_features(shot, [by_id[i] for i in ids])
    truth = shot.follow(objects, local)[:n]
    truth[np.isnan(seen)] = np.nan
    if on_plant:
        role = shot.role[np.maximum(objects, 0)]
        keep = (objects > 0) & (role > 0) & (role < SCENERY)
        rig, truth, seen = rig[:, keep], truth[:, keep], seen[:, keep]
    return beyond_one_similarity(rig, truth), beyond_one_similarity(rig, seen), rig.shape[1]


def rig_from(windcap, tracks, work, hierarchy=None):
    """`windcap cluster` (unless `hierarchy` is given) and `windcap skeleton` on `tracks` in `work`."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "tracks.json").write_text(json.dumps(tracks))
    if hierarchy is None:
        run(windcap, "cluster", work / "tracks.json", "--out", work)
    else:
        (work / "hierarchy.json").write_text(json.dumps(hierarchy))
    run(windcap, "skeleton", work / "tracks.json", "--hierarchy", work / "hierarchy.json", "--out", work)


def ladder(windcap, shot_dir, footage, work, scale=1.0):
    """Every rung's figures on the shot at `shot_dir` (its clip `footage`), runs in `work`."""
    shot = Shot(shot_dir, scale)
    base = work / "windcap"
    if not (base / "report.json").is_file():
        run(windcap, "extract", footage, "--out", base)
    tracks, hierarchy = load(base / "tracks.json"), load(base / "hierarchy.json")
    by_id = {f["id"]: f for f in tracks["features"]}
    used = [by_id[i] for i in hierarchy["features"]]
    rows = {"windcap": figures(shot, base, label_of(shot, used), exact=False)}
    plant, report, count = rig_against_truth(shot, base, tracks, on_plant=True)
    rows["windcap, its features on the plant"] = dict(rows["windcap"], rig=plant, report=report, features=count)

    for rung, half in WINDOWS:
        ids, positions, objects = window_features(shot, tracks, half)
        folder = work / rung.replace(" ", "-")
        rig_from(windcap, tracks_file(tracks, ids, positions), folder)
        rows[rung] = figures(shot, folder, labels_for(folder, ids, shot.top_branch(objects)), exact=False)

    ids, positions, objects = exact_features(shot, tracks)
    rig_from(windcap, tracks_file(tracks, ids, positions), work / "exact-features")
    kept = labels_for(work / "exact-features", ids, shot.top_branch(objects))
    rows["exact features"] = figures(shot, work / "exact-features", kept)

    objects, local = dense_points(shot)
    positions = shot.follow(objects, local)[: tracks["frames"]]
    ids = np.arange(len(objects))
    dense = tracks_file(tracks, ids, positions)
    rig_from(windcap, dense, work / "exact-dense")
    truth = shot.top_branch(objects)
    rows["exact dense"] = figures(shot, work / "exact-dense", labels_for(work / "exact-dense", ids, truth))

    for depth, rung in [(1, "true groups"), (2, "true groups, a level finer")]:
        truth = true_groups(shot, objects, depth)
        on = truth >= 0
        folder = work / rung.replace(" ", "-").replace(",", "")
        rig_from(windcap, tracks_file(tracks, ids[on], positions[:, on]), folder,
                 true_hierarchy(hierarchy, ids[on], positions[:, on], truth[on]))
        rows[rung] = figures(shot, folder, truth[on])
        rows[f"a similarity per {rung.replace('true groups', 'true group')}"] = dict(
            rows[rung], rig=rows[rung]["group_similarity"], report=rows[rung]["group_similarity"])
    return rows


def true_groups(shot, objects, depth):
    """Per object, the branch at `depth` forks from the trunk that its own branch descends from
    (its own where it is shallower; -1 off the plant): depth 1 is bench_photoreal's true groups,
    the trunk's children's subtrees."""
    out = np.full(len(objects), -1)
    for j, o in enumerate(objects):
        b = shot.branch[o] if o > 0 else -1
        if b < 0:
            continue
        chain = [b]
        while shot.parent[chain[-1]] >= 0:
            chain.append(shot.parent[chain[-1]])
        # chain runs from the object's branch down to the trunk: the branch at `depth` is
        # chain[-1 - depth] where the chain is that deep.
        out[j] = chain[max(0, len(chain) - 1 - depth)]
    return out


def label_of(shot, features):
    """The true group of each of `features` (tracks.json's), from the object its first position
    lies on (-1 off the plant)."""
    return shot.top_branch(cast_features(shot, features)[0])


def labels_for(work, ids, truth):
    """The true labels `truth` (per id of `ids`) in the order of `work`'s hierarchy."""
    where = {int(i): t for i, t in zip(ids, truth)}
    return np.array([where[i] for i in load(work / "hierarchy.json")["features"]])


def table(shots):
    """A Markdown table: a row per shot and rung."""
    f = lambda v: "-" if v is None or v != v else f"{v:.2f}"  # noqa: E731
    lines = ["| shot | rung | features | groups (true) | cut ARI | best ARI | the rig reproduces: of the true motion; "
             "as the report says |", "|---|---|---|---|---|---|---|"]
    for name, rows in shots.items():
        for rung in RUNGS:
            r = rows[rung]
            lines.append(f"| {name} | {rung} | {r['features']} | {r['groups']} ({r['true_groups']}) | "
                         f"{f(r['cut_ari'])} | {f(r['best_ari'])} | {f(r['rig'])}; {f(r['report'])} |")
    return "\n".join(lines)


if __name__ == "__main__":
    shot_dir, work = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    windcap = ROOT / "target" / "release" / "windcap"
    rows = ladder(windcap, shot_dir, shot_dir / "frames", work)
    print(json.dumps(rows, indent=1))
    print(table({shot_dir.name: rows}))
