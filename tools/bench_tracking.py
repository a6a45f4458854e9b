"""Benchmark: windcap's tracker against OpenCV's on the same synthetic frames and points.

    .venv/bin/python tools/bench_tracking.py [--shot DIR] [--windcap PATH]

Makes the default synthetic shot (unless --shot names one), then for 200 features (200
candidates, and the default 8 candidates per feature) and 2,000 candidates, with 1 thread and
with all cores:
- windcap: `windcap track` end to end (decode, mask, pyramids, selection, LK with the
  forward-backward check, and, in the `affine` rows, the template refinement);
- OpenCV: decode, `goodFeaturesToTrack`-free (it is given windcap's own candidate points), then
  `calcOpticalFlowPyrLK` forward and back on every frame with the same window (21), levels (3),
  iterations (30), epsilon (0.01) and forward-backward threshold (1 px).
It prints wall time per frame (the best of --repeat runs, as the machines are noisy), the ratio
OpenCV time / windcap time (above 1: windcap faster), and both trackers' errors against the
shot's exact truth (complete tracks on a leaf, all frames).
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import track_truth  # noqa: E402
from shared import lk_forward_backward  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def run_windcap(exe, shot, out, threads, features, candidates, min_distance, refine):
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    args = [exe, "track", shot / "frames", "--background", shot / "background", "--out", out,
            "--features", features, "--candidates", candidates, "--min-distance", min_distance,
            "--refine", refine, "--all-tracks"]
    t0 = time.perf_counter()
    subprocess.run([str(a) for a in args], check=True, env=env, capture_output=True)
    return time.perf_counter() - t0, json.loads((out / "tracks.json").read_text())


def run_opencv(shot, points, threads, frames_count):
    cv2.setNumThreads(threads)
    files = sorted((shot / "frames").glob("*.png"))[:frames_count]
    t0 = time.perf_counter()
    prev = cv2.cvtColor(cv2.imread(str(files[0])), cv2.COLOR_BGR2GRAY)
    n = len(points)
    pos = np.full((len(files), n, 2), np.nan)
    pos[0] = points
    cur = points.astype(np.float32).copy()
    alive = np.ones(n, bool)
    for t in range(1, len(files)):
        nxt_img = cv2.cvtColor(cv2.imread(str(files[t])), cv2.COLOR_BGR2GRAY)
        idx = np.where(alive)[0]
        c = cur[idx]
        nxt, ok = lk_forward_backward(prev, nxt_img, c)
        alive[idx[~ok]] = False
        cur[idx] = nxt
        pos[t, alive] = cur[alive]
        prev = nxt_img
    return time.perf_counter() - t0, pos


def accuracy(shot, pos):
    s = track_truth.summary(track_truth.errors(shot, pos))
    return f"{s['tracks']:5d} complete, median {s['median']:.3f} px, p90 {s['p90']:.3f} px"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shot", type=pathlib.Path)
    ap.add_argument("--windcap", default=str(ROOT / "target" / "release" / "windcap"))
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    work = pathlib.Path(tempfile.mkdtemp(prefix="windcap-bench-"))
    shot = a.shot
    if shot is None:
        shot = work / "shot"
        subprocess.run([a.windcap, "synth", "--out", str(shot)], check=True, capture_output=True)
    cores = os.cpu_count()
    print(f"machine: {cores} cores; OpenCV {cv2.__version__}; shot {shot}")
    print(f"{'case':34s} {'threads':>7s} {'windcap ms/f':>12s} {'OpenCV ms/f':>12s} {'ratio':>6s}  accuracy (windcap | OpenCV)")
    for features, candidates, min_distance in [(200, 1, 15), (200, 8, 15), (2000, 1, 6)]:
        for refine in ["none", "affine"]:
            for threads in sorted({1, cores}):
                out = work / f"w{features}{refine}{threads}"
                runs = [run_windcap(a.windcap, shot, out, threads, features, candidates, min_distance, refine)
                        for _ in range(a.repeat)]
                wt, tracks = min(r[0] for r in runs), runs[0][1]
                frames = tracks["frames"]
                wpos = track_truth.tracks_array(tracks)
                points = wpos[0].astype(np.float32)
                cruns = [run_opencv(shot, points, threads, frames) for _ in range(a.repeat)]
                ct, cpos = min(r[0] for r in cruns), cruns[0][1]
                case = f"{len(points)} candidates, refine {refine}"
                print(f"{case:34s} {threads:7d} {1000 * wt / frames:12.2f} {1000 * ct / frames:12.2f} {ct / wt:6.2f}  "
                      f"{accuracy(shot, wpos)} | {accuracy(shot, cpos)}")


if __name__ == "__main__":
    main()
