"""Benchmark: windcap's binding and linear blend skinning, against pxr's own UsdSkel skinning on
the same mesh and frames.

    .venv/bin/python tools/bench_bind.py

It makes the default demo shot's tracks, clusters them into 32 groups (a skeleton of 63 branch
bones), makes target shrubs of about 100k and 1M points (`windcap synth-mesh`), and for each:
times windcap's weights and its skinning (examples/bind_bench.rs, 8 frames) and its binding by
the plant's own structure (the plant graph, the retargeted skeleton, its weights), binds it with
`windcap bind --retarget capture` and times UsdSkel's `ComputeSkinnedPoints` on the result for
the same frames.
Prints points, bones, seconds and the vertex-influences per second per core, side by side.
Build first: cargo build --release --examples.
"""

import json
import os
import pathlib
import subprocess
import tempfile
import time

import numpy as np
from pxr import Usd, UsdSkel

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXE = ROOT / "target" / "release" / "windcap"
BENCH = ROOT / "target" / "release" / "examples" / "bind_bench"
FRAMES = 8
CORES = os.cpu_count()


def run(*args):
    subprocess.run([str(EXE), *map(str, args)], check=True, capture_output=True)


def usdskel_seconds_per_frame(path, frames):
    stage = Usd.Stage.Open(str(path))
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root.GetPath()}/Skeleton")))
    meshes = stage.GetPrimAtPath(f"{root.GetPath()}/Geom").GetChildren()
    rest = [prim.GetAttribute("points").Get() for prim in meshes]
    skinning = [cache.GetSkinningQuery(prim) for prim in meshes]
    start_code = stage.GetStartTimeCode()
    t0 = time.perf_counter()
    for f in frames:
        t = Usd.TimeCode(start_code + f)
        xforms = query.ComputeSkinningTransforms(t)
        for q, pts in zip(skinning, rest):
            p = type(pts)(pts)
            q.ComputeSkinnedPoints(xforms, p, t)
    return (time.perf_counter() - t0) / len(frames)


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="windcap-bench-bind-"))
    run("synth", "--out", tmp / "shot")
    run("track", tmp / "shot" / "frames", "--background", tmp / "shot" / "background", "--out", tmp / "t")
    run("cluster", tmp / "t" / "tracks.json", "--out", tmp / "c", "--groups", 32)
    run("skeleton", tmp / "t" / "tracks.json", "--hierarchy", tmp / "c" / "hierarchy.json", "--out", tmp / "k")
    skeleton = tmp / "k" / "skeleton.usda"
    frames_total = json.loads((tmp / "k" / "skeleton.json").read_text())["frames"]
    frames = [k * (frames_total - 1) // (FRAMES - 1) for k in range(FRAMES)]
    print(f"machine: {CORES} cores; {FRAMES} frames skinned per mesh")
    print(f"{'points':>9s} {'bones':>5s} {'bind s':>7s} {'structure s':>11s} {'windcap LBS s/frame':>20s} "
          f"{'UsdSkel s/frame':>16s} {'UsdSkel/windcap':>15s} {'windcap Minf/s/core':>20s} {'UsdSkel Minf/s':>15s}")
    for triangles in [50_000, 500_000]:
        mesh = tmp / f"m{triangles}"
        run("synth-mesh", "--out", mesh, "--triangles", triangles)
        runs = [json.loads(subprocess.run([str(BENCH), str(skeleton), str(mesh / "shrub.glb"), str(FRAMES)],
                                          check=True, capture_output=True, text=True).stdout) for _ in range(3)]
        bind_s = min(r["bind_s"] for r in runs)
        structure_s = min(r["structure_s"] for r in runs)
        lbs_s = min(r["lbs_s_per_frame"] for r in runs)
        r = runs[0]
        out = tmp / f"b{triangles}" / "plant_anim.usda"
        # The same binding as timed above: the captured skeleton's, 4 influences.
        run("bind", "--skeleton", skeleton, "--mesh", mesh / "shrub.glb", "--out", out, "--retarget", "capture")
        usd_s = min(usdskel_seconds_per_frame(out, frames) for _ in range(3))
        influences = r["points"] * r["influences"]
        print(f"{r['points']:9d} {r['bones']:5d} {bind_s:7.3f} {structure_s:11.3f} {lbs_s:20.4f} {usd_s:16.4f} "
              f"{usd_s / lbs_s:15.2f} "
              f"{influences / lbs_s / CORES / 1e6:20.1f} {influences / usd_s / 1e6:15.1f}")


if __name__ == "__main__":
    main()
