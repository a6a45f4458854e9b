"""Oracle tests of the capture report (report.json): its fidelity figures recomputed
independently, the rig's points skinned by Pixar's UsdSkel (PyPI usd-core) from skeleton.usda
and the baselines fitted by numpy's least squares, against the tracks in tracks.json."""

import json

import jsonschema
import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel


def similarity_sse(start, path):
    """Sum over frames of the squared residuals of the least-squares 2D similarity (x' = a x - b y
    + tx, y' = b x + a y + ty) from the points at frame 0 (`start`, n x 2) to each frame's
    (`path`, frames x n x 2, NaN where a partial track was not tracked), fitted at each frame
    to the points tracked there."""
    total = 0.0
    for frame in path:
        here = ~np.isnan(frame[:, 0])
        a, b = start[here], frame[here]
        n = len(a)
        design = np.zeros((2 * n, 4))
        design[0::2] = np.column_stack([a[:, 0], -a[:, 1], np.ones(n), np.zeros(n)])
        design[1::2] = np.column_stack([a[:, 1], a[:, 0], np.zeros(n), np.ones(n)])
        target = b.reshape(-1)
        params, *_ = np.linalg.lstsq(design, target, rcond=None)
        total += float(((design @ params - target) ** 2).sum())
    return total


def stabilised(tracks, positions):
    """`positions` (frames x 2) mapped back through the inverse of each frame's camera motion."""
    camera = tracks.get("camera")
    if camera is None:
        return positions
    out = np.empty_like(positions)
    for t, (a, b, tx, ty) in enumerate(camera):
        m = np.array([[a, -b], [b, a]])
        out[t] = np.linalg.solve(m, positions[t] - [tx, ty])
    return out


@pytest.fixture(scope="module")
def capture(default_extract):
    load = lambda name: json.loads((default_extract / name).read_text())
    return default_extract, load("report.json"), load("tracks.json"), load("skeleton.json")


def test_report_validates_and_its_headline_counts_match_the_other_files(capture, schema):
    out, report, tracks, skeleton = capture
    validator = jsonschema.Draft202012Validator(schema("report.schema.json"))
    validator.validate(report)
    hierarchy = json.loads((out / "hierarchy.json").read_text())
    assert report["features"]["used"] == len(hierarchy["features"])
    assert report["features"]["measured"] == len(report["per_feature"]) <= report["features"]["used"]
    assert report["features"]["static_rejected"] == tracks["still"]
    assert report["groups"] == hierarchy["cuts"][0]["groups"] == len(report["per_group"])
    assert report["joints"] == len(skeleton["joints"])
    assert report["frames"] == skeleton["frames"] == tracks["frames"]
    assert report["duration_s"] == pytest.approx((tracks["frames"] - 1) / tracks["fps"])
    assert report["coverage"] == pytest.approx(tracks["coverage"])
    with pytest.raises(jsonschema.ValidationError):
        validator.validate(dict(report, grade="excellent"))


def test_fidelity_equals_usdskels_skinned_replica_against_the_tracks(capture):
    check_fidelity(capture[0])


def check_fidelity(out):
    """Recomputes report.json's fidelity in `out` from skeleton.usda (UsdSkel) and tracks.json."""
    load = lambda name: json.loads((out / name).read_text())
    report, tracks, skeleton = load("report.json"), load("tracks.json"), load("skeleton.json")
    stage = Usd.Stage.Open(str(out / "skeleton.usda"))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache.Populate(root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Plant/Skeleton")))
    frames, start = skeleton["frames"], skeleton["start_time_code"]
    upp, (bx, by) = skeleton["scene_units_per_pixel"], skeleton["base_px"]
    by_id = {f["id"]: f for f in tracks["features"]}
    rig, seen, groups = [], [], []
    for label in sorted({g["label"] for g in report["per_group"]}):
        prim = stage.GetPrimAtPath(f"/Plant/Replica/g{label}")
        skinning = cache.GetSkinningQuery(prim)
        measured = sorted((f["point"], f["id"]) for f in report["per_feature"] if f["group"] == label)
        points_of, members = [p for p, _ in measured], [i for _, i in measured]
        per_frame = []
        for t in range(frames):
            time = Usd.TimeCode(start + t)
            points = UsdGeom.Points(prim).GetPointsAttr().Get()
            assert skinning.ComputeSkinnedPoints(query.ComputeSkinningTransforms(time), points, time)
            p = np.array(points, dtype=np.float64)
            p = p[points_of]
            per_frame.append(np.column_stack([p[:, 0] / upp + bx, by - p[:, 1] / upp]))
        rig.append(np.stack(per_frame, axis=1))  # members x frames x 2
        positions = [[p if p is not None else [np.nan, np.nan] for p in by_id[i]["positions"]] for i in members]
        seen.append(np.stack([stabilised(tracks, np.array(p, dtype=np.float64)) for p in positions]))
        groups.append(label)
    rig_all, seen_all = np.concatenate(rig), np.concatenate(seen)
    sse_rig = float(np.nansum((rig_all - seen_all) ** 2))
    motion = float(np.nansum((seen_all - seen_all[:, :1]) ** 2))
    sse_one = similarity_sse(seen_all[:, 0], seen_all.transpose(1, 0, 2))
    sse_groups = sum(similarity_sse(s[:, 0], s.transpose(1, 0, 2)) for s in seen)
    f = report["fidelity"]
    samples = int((~np.isnan(seen_all[:, :, 0])).sum())
    print(f"rig explains {1 - sse_rig / motion:.4f} of the motion, {1 - sse_rig / sse_one:.4f} beyond one similarity; "
          f"report says {f['rig']['explained']:.4f}, {f['rig']['beyond_one_similarity']:.4f}")
    assert f["motion_px2"] == pytest.approx(motion / samples, rel=1e-6)
    assert f["rig"]["explained"] == pytest.approx(1 - sse_rig / motion, abs=1e-4)
    assert f["rig"]["beyond_one_similarity"] == pytest.approx(1 - sse_rig / sse_one, abs=1e-4)
    assert f["rig"]["rms_px"] == pytest.approx(np.sqrt(sse_rig / samples), rel=1e-4)
    assert f["one_similarity"]["explained"] == pytest.approx(1 - sse_one / motion, abs=1e-6)
    assert f["group_similarity"]["beyond_one_similarity"] == pytest.approx(1 - sse_groups / sse_one, abs=1e-6)


def test_the_grade_agrees_with_the_default_shots_truth(default_synth, default_extract):
    # tools/bench_grade.py's truth grade: tracking against the shot's exact leaf motion, the
    # features on the plant, the automatic cut's ARI against the true branches, the replica.
    from bench_grade import synth_truth, truth_grade

    truth = synth_truth(default_synth, default_extract)
    assert truth_grade(truth) == ("good", []), truth
    report = json.loads((default_extract / "report.json").read_text())
    assert report["grade"] == "good", report["concerns"]
