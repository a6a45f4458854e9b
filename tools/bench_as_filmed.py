"""Benchmark: footage as a camera gives it, far from windcap's clean default.

    .venv/bin/python tools/bench_as_filmed.py [--windcap PATH] [--seed 1] [--out DIR]

Makes `windcap synth --as-filmed` (H.264 through ffmpeg, a 3-pixel camera shake, 8% exposure
flicker, out-of-focus vegetation, a post and the ground behind the plant), runs `windcap extract`
on `clip.mp4` with no background given, with `--stabilize auto` (the default) and `none`, and
prints against the truth:
- tracking error of the features used, in the footage's coordinates (where tracked);
- the camera's motion as estimated against the true shake (at the image's corners and centre);
- the automatic cut's adjusted Rand index against the true terminal branches;
- each tip joint's RMS motion against its nearest true terminal's own motion, the camera's
  removed (the ratio: 1 is right, above 1 the camera's shake went into the rig);
- the capture report's headline.
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from cluster_truth import agreement  # noqa: E402
from track_truth import errors  # noqa: E402


def similarity_apply(s, p):
    a, b, tx, ty = s
    return np.array([a * p[0] - b * p[1] + tx, b * p[0] + a * p[1] + ty])


def similarity_inverse_apply(s, p):
    a, b, tx, ty = s
    m = np.array([[a, -b], [b, a]])
    return np.linalg.solve(m, np.asarray(p) - [tx, ty])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default="target/release/windcap")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=pathlib.Path)
    args = ap.parse_args()
    out = args.out or pathlib.Path(tempfile.mkdtemp())
    shot = out / "shot"
    run = lambda *a: subprocess.run([args.windcap, *map(str, a)], check=True, capture_output=True, text=True)
    if not (shot / "truth.json").is_file():
        run("synth", "--out", shot, "--as-filmed", "--seed", args.seed)
    truth = json.loads((shot / "truth.json").read_text())
    shake = truth["camera_motion"]
    terminals = [truth["joints"][t] for t in truth["terminals"]]
    own = {t["id"]: np.array([similarity_inverse_apply(s, p) for s, p in zip(shake, t["positions_2d"])]) for t in terminals}
    for stabilize in ["auto", "none"]:
        work = out / f"extract-{stabilize}"
        result = run("extract", shot / "clip.mp4", "--out", work, "--stabilize", stabilize)
        load = lambda name: json.loads((work / name).read_text())
        tracks, hierarchy, skeleton, report = load("tracks.json"), load("hierarchy.json"), load("skeleton.json"), load("report.json")
        by_id = {f["id"]: f for f in tracks["features"]}
        used = [by_id[i] for i in hierarchy["features"]]
        positions = np.array([[p if p is not None else [np.nan, np.nan] for p in f["positions"]] for f in used],
                             dtype=np.float64).transpose(1, 0, 2)
        e = errors(shot, positions)
        e = e[~np.isnan(e)]
        line = f"--stabilize {stabilize}: {len(used)} features, tracking error median {np.median(e):.3f} px, p90 {np.percentile(e, 90):.3f} px"
        if tracks.get("camera"):
            corners = [[0, 0], [truth["width"] - 1, 0], [0, truth["height"] - 1], [truth["width"] - 1, truth["height"] - 1]]
            ce = [np.linalg.norm(similarity_apply(s, p) - similarity_apply(g, p)) for s, g in zip(tracks["camera"], shake) for p in corners]
            line += f"; camera {tracks['camera_rms_px']:.2f} px RMS, error median {np.median(ce):.3f} px, max {np.max(ce):.3f} px"
        agree = agreement(shot, tracks, hierarchy)
        line += (f"; automatic cut {hierarchy['cuts'][0]['groups']} groups for {agree['true_branches']} true branches, "
                 f"ARI {agree['terminal']:.3f}")
        ratios = []
        for j in skeleton["joints"]:
            if j["kind"] != "tip":
                continue
            path = np.array(j["image_positions"], dtype=np.float64)
            nearest = min(own, key=lambda k: np.linalg.norm(own[k][0] - path[0]))
            rms = lambda p: np.sqrt(np.mean(np.sum((p - p[0]) ** 2, axis=1)))
            ratios.append(rms(path) / max(rms(own[nearest]), 1e-9))
        line += f"; tip motion / true branch motion: median {np.median(ratios):.2f} ({', '.join(f'{r:.2f}' for r in ratios)})"
        print(line)
        print("  " + [l for l in result.stdout.splitlines() if l.startswith("report: a ")][0])


if __name__ == "__main__":
    main()
