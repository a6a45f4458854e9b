"""Benchmark: the automatic cut and the rig over many synthetic shots, far from the default.

    .venv/bin/python tools/bench_rig.py [--windcap PATH] [--shots 20] [--out DIR] [--frames 100]
        [--rigs fitted,paper] [--distance rigid]

Makes `--shots` shots with `windcap synth`, each with its own seed (1 to 20) and its own
settings: 4 to 14 terminal branches, 12 to 60 leaves a branch (sparse to dense), wind from 0.5
to 2.5 times the default (light to strong), and every split or none turned to lean its children
towards and away from the camera. On each it runs `windcap extract` (every cut from 2 to 16
groups kept as a level of detail, for the last rig) with the default rig and with `--rig paper`,
and prints (`--distance` chooses the cluster stage's distance, windcap's default if not given):

- the automatic cut's number of groups against the true number of terminal branches, its
  adjusted Rand index against them, and the best any cut of the same dendrogram reaches;
- the capture report's fidelity for both rigs: the share of the motion one rigid plant leaves
  that the replica explains (`beyond_one_similarity`), beside a free similarity per group;
- the first rig's motion in depth against the truth's (`tools/rig_truth.py`): the share of the
  tips' true motion towards and away from the camera it explains, their correlation, the root
  mean square of both (pixels), and how far any joint tilts out of the image plane.

Then the summary lines the targets are read from. Shots are kept in `--out` and reused.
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
from rig_truth import depth_agreement  # noqa: E402

LEAVES = [12, 24, 36, 60]
WIND = [0.5, 1.0, 1.6, 2.5]
TOWARD = [0.0, 0.5, 1.0]


def settings(seed):
    """The synth settings of shot `seed` (1 to 20): every combination range is visited."""
    return {
        "seed": seed,
        "terminals": 4 + (seed * 7) % 11,
        "leaves": LEAVES[seed % 4],
        "wind": WIND[(seed // 4) % 4],
        "toward_camera": TOWARD[seed % 3],
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default="target/release/windcap")
    ap.add_argument("--shots", type=int, default=20)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--out", type=pathlib.Path)
    ap.add_argument("--rigs", default="fitted,paper", help="rigs to compare, comma-separated")
    ap.add_argument("--distance", help="the cluster stage's distance (windcap's default if not given)")
    args = ap.parse_args()
    out = args.out or pathlib.Path(tempfile.mkdtemp())
    run = lambda *a: subprocess.run([args.windcap, *map(str, a)], check=True, capture_output=True, text=True)
    rigs = args.rigs.split(",")
    distance = ["--distance", args.distance] if args.distance else []
    rows = []
    print(f"{'shot':>4} {'term':>4} {'leaves':>6} {'wind':>4} {'toward':>6} | {'groups':>6} {'ARI':>5} {'best':>5} "
          + " ".join(f"{r + ' beyond':>13}" for r in rigs)
          + f" {'group sim':>9} {'depth':>6} {'corr':>5} {'dz px':>11} {'tilt':>4}")
    for seed in range(1, args.shots + 1):
        s = settings(seed)
        shot = out / f"shot{seed:02}"
        if not (shot / "truth.json").is_file():
            run("synth", "--out", shot, "--frames", args.frames, "--seed", s["seed"], "--terminals", s["terminals"],
                "--leaves", s["leaves"], "--wind", s["wind"], "--toward-camera", s["toward_camera"])
        row = dict(s)
        for rig in rigs:
            work = out / f"extract{seed:02}-{rig}{'-' + args.distance if args.distance else ''}"
            # Every cut of the dendrogram is kept as a level of detail for the last rig only (the
            # cuts do not depend on the rig; each level of detail costs a fit).
            lod = ["--lod", ",".join(map(str, range(2, 17)))] if rig == rigs[-1] else []
            run("extract", shot / "frames", "--out", work, "--rig", rig, *distance, *lod)
            load = lambda name: json.loads((work / name).read_text())
            report = load("report.json")
            row[rig] = report["fidelity"]["rig"]["beyond_one_similarity"]
            if rig == rigs[0]:
                row["group_similarity"] = report["fidelity"]["group_similarity"]["beyond_one_similarity"]
                row["depth"] = depth_agreement(shot, work)
            if rig == rigs[-1]:
                tracks, hierarchy = load("tracks.json"), load("hierarchy.json")
                agree = agreement(shot, tracks, hierarchy)
                row["true"] = agree["true_branches"]
                row["groups"] = hierarchy["cuts"][0]["groups"]
                row["ari"] = agree["terminal"]
                row["best"] = max(v for k, v in agree.items() if isinstance(k, int))
        rows.append(row)
        print(f"{seed:>4} {row['true']:>4} {s['leaves']:>6} {s['wind']:>4} {s['toward_camera']:>6} | "
              f"{row['groups']:>6} {row['ari']:5.3f} {row['best']:5.3f} "
              + " ".join(f"{row[r]:13.3f}" for r in rigs) + f" {row['group_similarity']:9.3f} "
              f"{row['depth']['explained']:6.2f} {row['depth']['correlation']:5.2f} "
              f"{row['depth']['rig_px']:5.1f}/{row['depth']['true_px']:<5.1f} "
              f"{row['depth']['largest_tilt']:4.0f}", flush=True)
    ari = np.array([r["ari"] for r in rows])
    gap = np.array([r["best"] - r["ari"] for r in rows])
    within_one = np.mean([abs(r["groups"] - r["true"]) <= 1 for r in rows])
    print(f"automatic cut: ARI mean {ari.mean():.3f}, worst {ari.min():.3f}; below the best cut by at most "
          f"{gap.max():.3f}; groups within one of the true count on {100 * within_one:.0f}% of shots")
    for rig in rigs:
        b = np.array([r[rig] for r in rows])
        print(f"rig {rig}: beyond one similarity mean {b.mean():.3f}, worst {b.min():.3f}")
    depth = {k: np.array([r["depth"][k] for r in rows]) for k in rows[0]["depth"]}
    print(f"rig {rigs[0]} in depth (tips against their true branch ends): explained mean "
          f"{depth['explained'].mean():.2f}, worst {depth['explained'].min():.2f}; correlation mean "
          f"{depth['correlation'].mean():.2f}; motion {depth['rig_px'].mean():.1f} px RMS against the truth's "
          f"{depth['true_px'].mean():.1f}; a joint's largest tilt out of the image plane "
          f"{depth['largest_tilt'].mean():.0f} degrees mean, {depth['largest_tilt'].max():.0f} at most")
    if len(rigs) > 1:
        wins = np.mean([r[rigs[0]] > r[rigs[1]] for r in rows])
        print(f"rig {rigs[0]} above {rigs[1]} on {100 * wins:.0f}% of shots")


if __name__ == "__main__":
    main()
