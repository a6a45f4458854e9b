"""Benchmark: does the capture report's grade tell a good capture from a bad one? The grade is
measured without truth; here it is set beside what each shot's truth says.

    .venv/bin/python tools/bench_grade.py [--windcap PATH] [--out DIR] [--cache DIR] [--json FILE]
        [--sets synth,photoreal] [--only NAME ...]

Shots: synthetic ones far from the default (`windcap synth`: tools/bench_rig.py's settings, 4
to 14 branches, sparse to dense leaves, light to strong wind, splits toward the camera; and as
filmed: shake, flicker, scenery, H.264, motion blur), and the photoreal sweep
(tools/bench_photoreal.py, Blender Cycles renders of ez-tree plants; rendered into its cache
when missing, which takes a while) with the tests' kept small shot. `windcap extract` runs on each with its defaults, no plate.

The truth grade follows issue 28's targets: **good** when the tracking error against the exact
point is at most 0.5 px at the median and 1.5 px at p90, at least 98% of the rigged features
start on the plant (within a pixel of it, as windcap keeps features on its mask), the automatic cut's ARI is at least 0.7 and the replica explains at least 70%
of the non-rigid motion; **poor** when any of them is far off (tracking p90 above 3 px, under
90% on the plant, ARI under 0.4, replica under 40%); **fair** between. Printed: per shot the
truth's figures, both grades and windcap's concerns; then the share of shots where they agree.
"""

import argparse
import json
import pathlib
import subprocess
import sys

import cv2
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import bench_photoreal  # noqa: E402
from bench_rig import settings  # noqa: E402
from cluster_truth import agreement  # noqa: E402
from track_truth import errors  # noqa: E402

SYNTH_SHOTS = 10
AS_FILMED = 4
FRAMES = 72


def truth_grade(t):
    """The grade the truth's figures `t` give, with the targets missed."""
    checks = [
        ("tracking median", t["track_median"], 0.5, None, "le"),
        ("tracking p90", t["track_p90"], 1.5, 3.0, "le"),
        ("on the plant", t["on_plant"], 0.98, 0.90, "ge"),
        ("ARI", t["ari"], 0.7, 0.4, "ge"),
        ("replica", t["replica"], 0.7, 0.4, "ge"),
    ]
    missed, poor = [], False
    for name, value, good, bad, sense in checks:
        ok = value <= good if sense == "le" else value >= good
        if not ok:
            missed.append(name)
        if bad is not None and (value > bad if sense == "le" else value < bad):
            poor = True
    return ("poor" if poor else "fair" if missed else "good"), missed


def near_plant(plant, points):
    """The share of `points` (n x 2, pixels) with plant within one pixel (the 3x3
    neighbourhood, as windcap keeps features on its mask): a corner at a leaf's tip lies just
    off it and follows it."""
    near = cv2.dilate(plant.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    h, w = near.shape
    xi = np.clip(np.rint(points[:, 0]).astype(int), 0, w - 1)
    yi = np.clip(np.rint(points[:, 1]).astype(int), 0, h - 1)
    return float(near[yi, xi].mean())


def photoreal_near_plant(shot_dir, work, scale):
    """`near_plant` of a photoreal capture's rigged features that start at frame 0."""
    shot = bench_photoreal.Shot(shot_dir, scale)
    load = lambda name: json.loads((work / name).read_text())  # noqa: E731
    by_id = {f["id"]: f for f in load("tracks.json")["features"]}
    p0 = np.array([by_id[i]["positions"][0] for i in load("hierarchy.json")["features"]
                   if by_id[i]["positions"][0] is not None])
    ids = shot.ids(0)
    plant = (shot.role[ids] > 0) & (shot.role[ids] < bench_photoreal.SCENERY)
    if scale != 1.0:
        size = (round(plant.shape[1] * scale), round(plant.shape[0] * scale))
        plant = cv2.resize(plant.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
    return near_plant(plant, p0)


def synth_truth(shot, work):
    """The truth's figures of a synthetic shot's capture in `work`."""
    load = lambda name: json.loads((work / name).read_text())  # noqa: E731
    tracks, hierarchy, report = load("tracks.json"), load("hierarchy.json"), load("report.json")
    by_id = {f["id"]: f for f in tracks["features"]}
    used = [by_id[i] for i in hierarchy["features"] if by_id[i]["positions"][0] is not None]
    pos = np.array([[p if p is not None else [np.nan, np.nan] for p in f["positions"]] for f in used]).transpose(1, 0, 2)
    err = errors(shot, pos)[1:]
    cover = cv2.imread(str(sorted((shot / "coverage").glob("*.png"))[0]), cv2.IMREAD_GRAYSCALE)
    e = err[np.isfinite(err)]
    return {
        "track_median": float(np.median(e)), "track_p90": float(np.percentile(e, 90)),
        "on_plant": near_plant(cover > 127, pos[0]),
        "ari": agreement(shot, tracks, hierarchy)["terminal"],
        "replica": report["fidelity"]["rig"]["beyond_one_similarity"],
    }


def run(windcap, *args):
    subprocess.run([windcap, *map(str, args)], check=True, capture_output=True, text=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default=str(ROOT / "target" / "release" / "windcap"))
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "target" / "bench-grade")
    ap.add_argument("--cache", type=pathlib.Path, default=ROOT / "target" / "photoreal")
    ap.add_argument("--json", type=pathlib.Path, help="write every shot's figures and report here")
    ap.add_argument("--sets", default="synth,photoreal", help="which shots: synth, photoreal or both")
    ap.add_argument("--only", nargs="*", help="only these shots, by name")
    args = ap.parse_args()
    rows = {}
    sets = args.sets.split(",")
    shots = [(f"synth{s:02}", settings(s), False) for s in range(1, SYNTH_SHOTS + 1)]
    shots += [(f"filmed{s:02}", settings(s), True) for s in range(SYNTH_SHOTS + 1, SYNTH_SHOTS + AS_FILMED + 1)]
    wanted = lambda name: not args.only or name in args.only  # noqa: E731
    for name, s, filmed in shots if "synth" in sets else []:
        if not wanted(name):
            continue
        shot = args.out / name
        if not (shot / "truth.json").is_file():
            run(args.windcap, "synth", "--out", shot, "--frames", FRAMES, "--seed", s["seed"], "--terminals",
                s["terminals"], "--leaves", s["leaves"], "--wind", s["wind"], "--toward-camera", s["toward_camera"],
                *(["--as-filmed"] if filmed else []))
        work = args.out / f"{name}-extract"
        clip = shot / "clip.mp4" if (shot / "clip.mp4").is_file() else shot / "frames"
        run(args.windcap, "extract", clip, "--out", work)
        rows[name] = (synth_truth(shot, work), json.loads((work / "report.json").read_text()))
        show(name, *rows[name])
    # The sweep, then the tests' kept small shot (tests/data/photoreal/bush-small).
    photoreal = [(name, None) for name in bench_photoreal.SWEEP]
    photoreal.append(("bush-small", ROOT / "tests" / "data" / "photoreal" / "bush-small"))
    for name, kept in photoreal if "photoreal" in sets else []:
        if not wanted(name):
            continue
        shot = kept or bench_photoreal.render(args.cache, name)
        scale = bench_photoreal.SWEEP.get(name, {}).get("scale", 1.0)
        work = args.out / f"{name}-extract"
        run(args.windcap, "extract", bench_photoreal.footage(shot), "--out", work)
        s = bench_photoreal.score(shot, work, scale)
        s["ari"] = s.pop("cut_ari")
        s["on_plant_exact"] = s["on_plant"]
        s["on_plant"] = photoreal_near_plant(shot, work, scale)
        rows[name] = (s, json.loads((work / "report.json").read_text()))
        show(name, *rows[name])
    agree = [truth_grade(t)[0] == r["grade"] for t, r in rows.values()]
    print(f"grade agrees with the truth on {sum(agree)} of {len(agree)} shots ({100 * np.mean(agree):.0f}%)")
    if args.json:
        args.json.write_text(json.dumps({k: {"truth": t, "report": {x: r[x] for x in r if x != "per_feature"}}
                                         for k, (t, r) in rows.items()}, indent=1))


def show(name, t, report):
    g, missed = truth_grade(t)
    print(f"{name:>24}: track {t['track_median']:.2f}/{t['track_p90']:.2f} px, on plant {100 * t['on_plant']:.0f}%"
          f"{' (%.0f%% by the exact pixel)' % (100 * t['on_plant_exact']) if 'on_plant_exact' in t else ''}, "
          f"ARI {t['ari']:.2f}, replica {100 * t['replica']:.0f}%: truth {g}"
          f"{' (' + ', '.join(missed) + ')' if missed else ''}; windcap {report['grade']}"
          f"{': ' + '; '.join(report['concerns']) if report['concerns'] else ''}", flush=True)


if __name__ == "__main__":
    main()
