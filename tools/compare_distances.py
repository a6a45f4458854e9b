"""Compares the cluster stage's distances on synthetic shots against their true branches.

    .venv/bin/python tools/compare_distances.py [--seeds 1-8]

For each seed it makes the default synthetic shot, tracks it with the defaults, clusters it
with every `--distance` (and the default distance with `--linkage average`), and prints the
adjusted Rand index of the automatically chosen groups against the true terminal branches
(tools/cluster_truth.py), then the mean and the worst over the seeds. Build first:
cargo build --release.
"""

import argparse
import json
import pathlib
import subprocess
import tempfile

import numpy as np

from cluster_truth import agreement

ROOT = pathlib.Path(__file__).resolve().parents[1]
RUNS = [("rigid", "ward"), ("product", "ward"), ("sum", "ward"), ("position", "ward"), ("rigid", "average"),
        ("product", "average")]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", default="1-8", help="first-last")
    p.add_argument("--windcap", default=str(ROOT / "target" / "release" / "windcap"))
    a = p.parse_args()
    first, last = map(int, a.seeds.split("-"))
    run = lambda *args: subprocess.run([a.windcap, *map(str, args)], check=True, capture_output=True)  # noqa: E731
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="windcap-compare-"))
    names = [f"{d}/{m}" for d, m in RUNS]
    print(f"{'seed':>4s} {'branches':>8s} {'features':>8s} " + " ".join(f"{n:>16s}" for n in names))
    table = []
    for seed in range(first, last + 1):
        shot, track = tmp / f"shot{seed}", tmp / f"track{seed}"
        run("synth", "--seed", seed, "--out", shot)
        run("track", shot / "frames", "--background", shot / "background", "--out", track)
        tracks = json.loads((track / "tracks.json").read_text())
        row = []
        for distance, method in RUNS:
            out = tmp / f"c{seed}-{distance}-{method}"
            run("cluster", track / "tracks.json", "--out", out, "--distance", distance, "--linkage", method)
            h = json.loads((out / "hierarchy.json").read_text())
            s = agreement(shot, tracks, h)
            row.append((s["terminal"], h["cuts"][0]["groups"]))
        table.append([r[0] for r in row])
        print(f"{seed:4d} {s['true_branches']:8d} {len(h['features']):8d} "
              + " ".join(f"{ari:11.2f} ({k:2d})" for ari, k in row))
    t = np.array(table)
    print(f"{'mean':>22s} " + " ".join(f"{v:16.2f}" for v in t.mean(0)))
    print(f"{'worst':>22s} " + " ".join(f"{v:16.2f}" for v in t.min(0)))


if __name__ == "__main__":
    main()
