"""Benchmark: `windcap cluster` on many long tracks, its time and peak memory.

    .venv/bin/python tools/bench_cluster_speed.py [--windcap PATH] [--baseline PATH]
        [--repeat 3] [--tracks 2000] [--frames 250] [--distance rigid subspace] [--out DIR]

Makes `--tracks` tracks of `--frames` frames: 8 rigid bodies of random points turning in depth
about random axes at different rates, seen by an affine camera, with 0.2 px of noise (seed 1).
For each `--distance` it runs `windcap cluster` with its automatic cut and with `--groups 8`
under `/usr/bin/time`, `--repeat` times, and prints the median wall time, the peak memory and
the share of tracks misgrouped (the best matching of groups to bodies). With `--baseline`
(another build of windcap, say the last release's) each run of it alternates with one of
`--windcap`, and its median time and the ratio of the two are printed beside them.
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from bench_hopkins import misclassification, tracks_json  # noqa: E402

BODIES = 8


def bodies(tracks, frames, seed=1):
    """Points x frames x 2 positions, and each point's body."""
    rng = np.random.default_rng(seed)
    per = tracks // BODIES
    xy = np.zeros((per * BODIES, frames, 2))
    t = np.arange(frames)
    for g in range(BODIES):
        q = rng.normal(size=(per, 3)) * 20
        w = rng.normal(size=3)
        w /= np.linalg.norm(w)
        centre = rng.uniform(100, 500, size=2)
        cross = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        for f in t:
            a = 0.01 * f * (g + 1)
            rotation = np.eye(3) + np.sin(a) * cross + (1 - np.cos(a)) * cross @ cross
            xy[g * per:(g + 1) * per, f] = centre + (q @ rotation.T)[:, :2]
    xy += rng.normal(size=xy.shape) * 0.2
    return xy, np.repeat(np.arange(BODIES), per)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default=str(pathlib.Path(__file__).resolve().parent.parent / "target/release/windcap"))
    ap.add_argument("--baseline", help="another windcap build to time beside --windcap")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--tracks", type=int, default=2000)
    ap.add_argument("--frames", type=int, default=250)
    ap.add_argument("--distance", nargs="*", default=["rigid", "subspace"])
    ap.add_argument("--out", type=pathlib.Path)
    args = ap.parse_args()
    out = args.out or pathlib.Path(tempfile.mkdtemp())
    out.mkdir(parents=True, exist_ok=True)
    xy, truth = bodies(args.tracks, args.frames)
    tracks = out / "tracks.json"
    tracks.write_text(json.dumps(tracks_json(xy)))
    print(f"{len(truth)} tracks of {args.frames} frames, {BODIES} bodies; median of {args.repeat} runs")
    for distance in args.distance:
        for cut in ([], ["--groups", str(BODIES)]):
            work = out / f"{distance}{'-groups' if cut else ''}"
            times, base = [], []
            for _ in range(args.repeat):
                if args.baseline:
                    base.append(timed(args.baseline, tracks, out / "baseline", distance, cut)[0])
                seconds, kb = timed(args.windcap, tracks, work, distance, cut)
                times.append(seconds)
            h = json.loads((work / "hierarchy.json").read_text())
            wrong = misclassification(truth, np.array(h["terminal_labels"]))
            line = (f"{distance:>9} {' '.join(cut) or 'automatic cut':>13}: {np.median(times):5.2f} s, "
                    f"{kb / 1024:5.0f} MB, {h['cuts'][0]['groups']} groups, {100 * wrong:.1f}% misgrouped")
            if base:
                line += f"; baseline {np.median(base):5.2f} s, {np.median(times) / np.median(base):.2f} of it"
            print(line, flush=True)


def timed(windcap, tracks, work, distance, cut):
    """The wall time, seconds, and peak memory, KB, of one `windcap cluster` run."""
    run = subprocess.run(["/usr/bin/time", "-f", "%e %M", windcap, "cluster", str(tracks), "--out", str(work),
                          "--distance", distance, *cut], capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"{windcap} cluster --distance {distance} failed: {run.stderr.strip()}")
    seconds, kb = run.stderr.strip().splitlines()[-1].split()
    return float(seconds), int(kb)


if __name__ == "__main__":
    main()
