"""Benchmark: scene assembly at scale. Scatters 1,000 and 10,000 instances of a bound, looped
plant and prints, for each, the patch layer's size, windcap's time to write it, and usd-core's
time to open the stage and to compose every instance's meshes (a traversal through instance
proxies, counting meshes and reading each one's points).

    .venv/bin/python tools/bench_patch.py [--windcap PATH] [--out DIR]

It makes its plant first: `windcap synth` (default shot), `extract`, `loop --length 60`,
`synth-mesh`, `bind` of the loop.
"""

import argparse
import pathlib
import subprocess
import tempfile
import time

from pxr import Usd, UsdGeom


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default="target/release/windcap")
    ap.add_argument("--out", type=pathlib.Path)
    args = ap.parse_args()
    out = args.out or pathlib.Path(tempfile.mkdtemp())
    run = lambda *a: subprocess.run([args.windcap, *map(str, a)], check=True, capture_output=True)  # noqa: E731
    plant = out / "plant.usda"
    if not plant.is_file():
        run("synth", "--out", out / "s")
        run("extract", out / "s" / "frames", "--background", out / "s" / "background", "--out", out / "x",
            "--lod", "3,6", "--start-frame", 1001)
        run("loop", out / "x" / "skeleton.usda", "--length", 60, "--repeats", 3, "--out", out / "loop.usda")
        run("synth-mesh", "--out", out / "m")
        run("bind", "--skeleton", out / "loop.usda", "--mesh", out / "m" / "shrub.glb", "--out", plant)
    print(f"{'plants':>7} | {'layer':>8} | {'per plant':>9} | {'scatter':>8} | {'open':>7} | {'compose':>8} | meshes, prototypes")
    for count, side in ((1000, 60), (10000, 200)):
        patch = out / f"patch{count}.usda"
        start = time.perf_counter()
        run("scatter", plant, "--count", count, "--area", f"{side}x{side}", "--out", patch)
        scatter_s = time.perf_counter() - start
        start = time.perf_counter()
        stage = Usd.Stage.Open(str(patch))
        open_s = time.perf_counter() - start
        start = time.perf_counter()
        meshes = points = 0
        for prim in Usd.PrimRange(stage.GetDefaultPrim(), Usd.TraverseInstanceProxies()):
            if prim.IsA(UsdGeom.Mesh):
                meshes += 1
                points += len(UsdGeom.Mesh(prim).GetPointsAttr().Get())
        compose_s = time.perf_counter() - start
        size = patch.stat().st_size
        print(f"{count:>7} | {size / 1e6:>6.2f} MB | {size / count / 1e3:>6.2f} KB | {scatter_s:>6.2f} s | "
              f"{open_s:>5.2f} s | {compose_s:>6.2f} s | {meshes}, {len(stage.GetPrototypes())}")


if __name__ == "__main__":
    main()
