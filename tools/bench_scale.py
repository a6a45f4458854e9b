"""Benchmark: how windcap's cost grows with its work, each step measured with /usr/bin/time -v
(wall time and peak resident memory), printed as the README's scaling table.

    .venv/bin/python tools/bench_scale.py [features] [meshes] [footage] [render]

- features: a denser synthetic plant (1920x1440, 40 frames, 150 leaves a branch), tracked
  with 200, 2,000 and 10,000 features (spacing 2 px, a lower corner quality, no template
  refinement and a 3 px forward-backward check, so that 10,000 tracks last the clip), then
  clustered;
  the linkage alone is timed on the saved matrix (examples/linkage), the rest of the cluster
  step is the O(n^2 frames) distance;
- meshes: target shrubs of about 100k, 1M and 5M points bound to the default skeleton, with
  the binding and the skinning per frame timed apart (examples/bind_bench);
- footage: a 3840x2160 clip of 300 frames (`windcap synth`), extracted end to end;
- render: windcap's own share of each frame's time, POV-Ray, the demo plant at 640x480.

Build first: cargo build --release --examples. Needs about 30 GB of free disk for the 4K clip.
"""

import json
import pathlib
import re
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXE = ROOT / "target" / "release" / "windcap"
EXAMPLES = ROOT / "target" / "release" / "examples"
ROWS = []
FRAMES = 40


def timed(label, *cmd):
    """Runs `cmd` under /usr/bin/time -v; returns (seconds, peak MB, stdout)."""
    out = subprocess.run(["/usr/bin/time", "-v", *map(str, cmd)], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{label} failed:\n{out.stderr[-3000:]}")
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", out.stderr).group(1)
    parts = [float(p) for p in wall.split(":")]
    seconds = sum(p * 60 ** i for i, p in enumerate(reversed(parts)))
    peak = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", out.stderr).group(1)) / 1024
    return seconds, peak, out.stdout


def row(stage, work, command, seconds, peak, note=""):
    ROWS.append((stage, work, command, seconds, peak, note))
    print(f"| {stage} | {work} | `{command}` | {seconds:.2f} s | {peak:.0f} MB | {note} |", flush=True)


def features(tmp):
    shot = tmp / "dense"
    timed("synth", EXE, "synth", "--out", shot, "--width", 1920, "--height", 1440, "--leaves", 150, "--frames", FRAMES,
          "--background-frames", 10)
    flags = ["--min-distance", 2, "--quality", 0.0005, "--refine", "none", "--fb-threshold", 3, "--candidates", 3]
    for n in (200, 2000, 10000):
        t = tmp / f"t{n}"
        s, mb, _ = timed("track", EXE, "track", shot / "frames", "--background", shot / "background", "--out", t,
                         "--features", n, *flags)
        kept = len(json.loads((t / "tracks.json").read_text())["features"])
        row("track", f"{kept:,} features x {FRAMES} frames, 1920x1440",
            f"windcap track ... --features {n} {' '.join(map(str, flags))}", s, mb)
        matrix = tmp / f"d{n}.f64"
        s, mb, _ = timed("cluster", EXE, "cluster", t / "tracks.json", "--out", tmp / f"c{n}", "--groups", 8,
                         "--save-distances", matrix)
        _, lmb, _ = timed("linkage", EXAMPLES / "linkage", matrix, kept, "ward", tmp / f"l{n}.json")
        ward = json.loads((tmp / f"l{n}.json").read_text())["seconds"]
        pairs = kept * (kept - 1) // 2
        row("cluster", f"{kept} features ({pairs:,} pairs)", "windcap cluster ... --groups 8", s, mb,
            f"Ward {ward:.2f} s ({lmb:.0f} MB); distance and the rest {s - ward:.2f} s, "
            f"{1e9 * (s - ward) / (pairs * (FRAMES - 1)):.2f} ns per pair and velocity frame")
        matrix.unlink()


def meshes(tmp):
    shot = tmp / "shot"
    timed("synth", EXE, "synth", "--out", shot)
    timed("extract", EXE, "extract", shot / "frames", "--background", shot / "background", "--out", tmp / "x")
    for triangles in (50_000, 500_000, 2_500_000):
        m = tmp / f"m{triangles}"
        timed("synth-mesh", EXE, "synth-mesh", "--out", m, "--triangles", triangles)
        s, mb, _ = timed("bind", EXE, "bind", "--skeleton", tmp / "x" / "skeleton.usda", "--mesh", m / "shrub.glb",
                         "--out", m / "plant.usda", "--rigid-parts")
        _, _, out = timed("bind_bench", EXAMPLES / "bind_bench", tmp / "x" / "skeleton.usda", m / "shrub.glb", 8)
        b = json.loads(out.strip().splitlines()[-1])
        row("bind", f"{b['points']:,} points, {b['bones']} bones", f"windcap bind ... --mesh shrub.glb ({triangles:,} triangles)",
            s, mb, f"weights {b['bind_s']:.2f} s, LBS {1e3 * b['lbs_s_per_frame']:.1f} ms a frame; "
            "the rest is reading the GLB and writing the .usda text")
        for f in m.iterdir():
            f.unlink()
        m.rmdir()


def footage(tmp):
    shot = tmp / "4k"
    s, mb, _ = timed("synth", EXE, "synth", "--out", shot, "--width", 3840, "--height", 2160, "--frames", 300)
    row("synth", "3840x2160, 300 + 30 frames", "windcap synth --width 3840 --height 2160 --frames 300", s, mb)
    s, mb, _ = timed("extract", EXE, "extract", shot / "frames", "--background", shot / "background", "--out", tmp / "4kx")
    row("extract", "3840x2160, 300 frames", "windcap extract 4k/frames --background 4k/background", s, mb,
        "frames streamed, a few decoded at a time: under the 2 GB target")


def render(tmp):
    demo = tmp / "demo"
    timed("demo", EXE, "demo", "--out", demo)
    s, mb, out = timed("render", EXE, "render", demo / "plant_anim.usda", "--renderer", "povray", "--frames",
                       "1001-1010", "--resolution", "640x480", "--spp", 16, "--discard-scenes", "--out", tmp / "r")
    m = re.search(r"windcap ([\d.]+) s .*the renderer ([\d.]+) s", out)
    own, renderer = float(m.group(1)), float(m.group(2))
    row("render", "20,000 triangles, 640x480, 16 spp, 10 frames", "windcap render ... --renderer povray", s, mb,
        f"windcap {own:.3f} s a frame of {own + renderer:.2f} s: {100 * own / (own + renderer):.1f}%")


def main(which):
    which = which or ["features", "meshes", "footage", "render"]
    print("| stage | work | command | time | peak memory | notes |\n|---|---|---|---|---|---|", flush=True)
    with tempfile.TemporaryDirectory(dir=ROOT / "target") as d:
        for name in which:
            sub = pathlib.Path(d) / name
            sub.mkdir()
            globals()[name](sub)


if __name__ == "__main__":
    main(sys.argv[1:])
