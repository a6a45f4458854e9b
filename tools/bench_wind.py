"""Benchmark: `windcap wind` against the issue's targets, on shots its fit has not seen.

    .venv/bin/python tools/bench_wind.py [--windcap PATH] [--work DIR] [--seeds 31 32 33]

For each seed (chosen before any result was seen) `windcap synth` makes a 30 s shot (750 frames,
640x480, the default shrub and wind), and for the first seed also the same plant at twice the
wind (`--wind 1.5`: at 2 the tracker keeps too few tracks) and with the wind turned round (`--wind-direction 180`); `windcap extract`
makes each one's skeleton with its defaults. Shots and skeletons are kept in --work (default
target/bench-wind/). Then, with tools/wind_measure.py's figures (medians over the leaf joints:
RMS sway, the centroid of the sway velocity's spectrum, the ground-plane direction):

- each capture against 120 s of new wind at its settings (seeds 101-103), beside its own two
  halves, and the log-spectral distance (RMS over 0.2-5 Hz of the difference of the leaf
  joints' median log spectra) of the new wind to the capture beside that of the halves;
- no replay: 10 minutes from the 30 s capture, its autocorrelation's highest peak past 2 s,
  beside the capture played twenty times over;
- `--loop`: the seam's step against the largest step inside;
- `--strength 1.5` against the `--wind 1.5` shot; `--direction 180` against the turned shot: the
  ground-plane direction of the leaf joints' mean shift from the capture (tips' mean
  positions, a share of the height) against the turned shot's shift;
- OpenCV's `tree.avi` (real footage, when WINDCAP_REAL_FOOTAGE or target/real-footage holds
  it): fitted on the whole clip (a half is too few frames to fit) and compared with it, beside
  its own halves;
- speed: fitting and synthesising 10 minutes for a 233-joint bound plant's skeleton (the
  wholeness tests' ez-tree Bush 1, seed 7, when target/wholeness holds it).
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from skel_poses import skel_world  # noqa: E402
from wind_measure import autocorrelation_peak, figures, leaf_sway  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
# The stronger shot's wind: at 2 the default shrub's leaves move too fast for extract's tracker
# to keep 10 tracks on seed 31.
STRONG = 1.5


def run(*args):
    return subprocess.run([str(a) for a in args], check=True, capture_output=True, text=True)


def shot(windcap, work, name, seed, *flags):
    folder = work / name
    if not (folder / "x" / "skeleton.usda").is_file():
        run(windcap, "synth", "--out", folder / "shot", "--frames", 750, "--seed", seed, *flags)
        run(windcap, "extract", folder / "shot" / "frames", "--background", folder / "shot" / "background",
            "--out", folder / "x")
    return folder / "x" / "skeleton.usda"


def log_spectral_distance(a, b):
    """RMS over 0.2-5 Hz of the difference of two figures' median log spectra."""
    fa, fb = a["freqs"], b["freqs"]
    grid = np.linspace(0.2, 5.0, 60)
    la = np.interp(grid, fa, np.median(a["log_power"], axis=1))
    lb = np.interp(grid, fb, np.median(b["log_power"], axis=1))
    # The spectra's shape: their levels matched.
    d = (la - la.mean()) - (lb - lb.mean())
    return float(np.sqrt(np.mean(d ** 2)))


def tips_mean(usda):
    """The leaf joints' mean position over the clip (x, z), a share of the plant's height."""
    from pxr import Usd, UsdSkel
    stage = Usd.Stage.Open(str(usda))
    root = stage.GetDefaultPrim()
    joints = list(UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root.GetPath()}/Skeleton")).GetJointsAttr().Get())
    leaves = [i for i, j in enumerate(joints) if not any(k.startswith(j + "/") for k in joints)]
    _, p = skel_world(usda)
    height = np.ptp(p[:, :, 1])
    m = p[:, leaves].mean(axis=(0, 1)) / height
    return np.array([m[0], m[2]])


def blow(windcap, skeleton, out, *flags):
    r = run(windcap, "--json", "wind", skeleton, "--out", out, *flags)
    return json.loads(r.stdout)["counts"]


def compare(label, capture, made):
    (a, fps), (b, _) = leaf_sway(capture), leaf_sway(made)
    fa, fb = figures(a, fps), figures(b, fps)
    print(f"| {label} | {fa['rms']:.4f} | {fb['rms']:.4f} ({fb['rms'] / fa['rms'] - 1:+.0%}) | "
          f"{fa['frequency']:.3f} | {fb['frequency']:.3f} ({fb['frequency'] / fa['frequency'] - 1:+.0%}) | "
          f"{log_spectral_distance(fa, fb):.3f} |", flush=True)
    return fa, fb


def halves(capture):
    s, fps = leaf_sway(capture)
    n = len(s) // 2
    h1, h2 = figures(s[:n], fps), figures(s[n:], fps)
    print(f"| its halves | {h1['rms']:.4f} | {h2['rms']:.4f} ({h2['rms'] / h1['rms'] - 1:+.0%}) | "
          f"{h1['frequency']:.3f} | {h2['frequency']:.3f} ({h2['frequency'] / h1['frequency'] - 1:+.0%}) | "
          f"{log_spectral_distance(h1, h2):.3f} |", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default=str(ROOT / "target" / "release" / "windcap"))
    ap.add_argument("--work", type=pathlib.Path, default=ROOT / "target" / "bench-wind")
    ap.add_argument("--seeds", type=int, nargs="+", default=[31, 32, 33])
    args = ap.parse_args()
    work, w = args.work, args.windcap
    work.mkdir(parents=True, exist_ok=True)
    out = work / "out"
    out.mkdir(exist_ok=True)
    print("| shot | capture RMS (rad) | new wind RMS | capture frequency (Hz) | new wind | log-spectral distance |")
    print("|---|---|---|---|---|---|")
    for seed in args.seeds:
        cap = shot(w, work, f"seed{seed}", seed)
        for s in (101, 102, 103):
            blow(w, cap, out / f"s{seed}-{s}.usda", "--seconds", 120, "--seed", s)
            compare(f"seed {seed}, new wind seed {s}", cap, out / f"s{seed}-{s}.usda")
        halves(cap)
    seed = args.seeds[0]
    cap = shot(w, work, f"seed{seed}", seed)
    blow(w, cap, out / "long.usda", "--seconds", 600, "--seed", 104)
    (b, fps), (a, _) = leaf_sway(out / "long.usda"), leaf_sway(cap)
    print(f"\nno replay: 10 min from the 30 s capture peaks at {autocorrelation_peak(b, fps):.2f} past 2 s; "
          f"the capture played 20 times over at {autocorrelation_peak(np.concatenate([a] * 20), fps):.2f}")
    c = blow(w, cap, out / "loop.usda", "--seconds", 20, "--loop", "--seed", 105)
    print(f"loop: seam {c['seam_step']:.5f} m, largest step inside {c['largest_step']:.5f} m")
    strong = shot(w, work, f"seed{seed}-wind{STRONG}", seed, "--wind", STRONG)
    blow(w, cap, out / "x2.usda", "--seconds", 120, "--strength", STRONG, "--seed", 101)
    print(f"\n| --strength {STRONG} against the --wind {STRONG} shot | the wind-1 capture RMS | the stronger shot's | "
          "new wind's | frequency: wind 1 | stronger | new wind |")
    print("|---|---|---|---|---|---|---|")
    f1, f2, fx = (figures(*leaf_sway(p)) for p in (cap, strong, out / "x2.usda"))
    print(f"| seed {seed} | {f1['rms']:.4f} | {f2['rms']:.4f} | {fx['rms']:.4f} ({fx['rms'] / f2['rms'] - 1:+.0%}) | "
          f"{f1['frequency']:.3f} | {f2['frequency']:.3f} | {fx['frequency']:.3f} "
          f"({fx['frequency'] / f2['frequency'] - 1:+.0%}) |")
    turned = shot(w, work, f"seed{seed}-turned", seed, "--wind-direction", 180)
    blow(w, cap, out / "d180.usda", "--seconds", 120, "--direction", 180, "--seed", 101)
    base = tips_mean(cap)
    truth, made = tips_mean(turned) - base, tips_mean(out / "d180.usda") - base
    angle = lambda v: np.degrees(np.arctan2(v[1], v[0])) % 360  # noqa: E731
    ft, fd = figures(*leaf_sway(turned)), figures(*leaf_sway(out / "d180.usda"))
    print(f"\n--direction 180: the tips' mean shift {made.round(4)} ({angle(made):.0f} deg) against the turned shot's "
          f"{truth.round(4)} ({angle(truth):.0f} deg), {abs((angle(made) - angle(truth) + 180) % 360 - 180):.0f} deg "
          f"apart, {np.linalg.norm(made) / np.linalg.norm(truth):.0%} of its length; sway direction "
          f"{fd['direction']:.0f} against {ft['direction']:.0f} deg (an axis)")
    real = pathlib.Path(os.environ.get("WINDCAP_REAL_FOOTAGE", ROOT / "target" / "real-footage")) / "tree.avi"
    if real.is_file():
        # windcap reads the clip as 68 frames over its 27 s (2.5 fps): a half (34 frames) is
        # fewer than a joint's model needs (42), so the whole clip is fitted, and its halves
        # are the reference.
        if not (work / "tree" / "skeleton.usda").is_file():
            run(w, "extract", real, "--out", work / "tree")
        blow(w, work / "tree" / "skeleton.usda", out / "tree.usda", "--seconds", 120, "--seed", 101)
        print("\n| tree.avi | RMS (rad) | new wind RMS | frequency (Hz) | new wind | log-spectral distance |")
        print("|---|---|---|---|---|---|")
        compare("fitted on the clip, against it", work / "tree" / "skeleton.usda", out / "tree.usda")
        halves(work / "tree" / "skeleton.usda")
    big = ROOT / "target" / "wholeness" / "plants" / "Bush-1-7" / "bind-default" / "plant_skeleton.usda"
    if big.is_file():
        times = []
        for _ in range(3):
            t = time.perf_counter()
            c = blow(w, big, out / "big.usda", "--seconds", 600)
            times.append(time.perf_counter() - t)
        print(f"\nspeed: {c['joints']} joints, fitted on {c['capture_frames']} frames and 10 min synthesised "
              f"({c['frames']} frames) and written: {np.median(times):.2f} s (median of 3)")


if __name__ == "__main__":
    main()
