"""Benchmark: `windcap batch` against the same stages run as commands one after another.

    .venv/bin/python tools/bench_batch.py [--windcap PATH] [--out DIR] [--runs 3]

One clip (the default shot, extracted, then the 20,000-triangle target shrub bound to its
skeleton): the median of `--runs` runs of `windcap batch --jobs 1` beside the median of
`windcap extract` then `windcap bind` typed one after the other, and their ratio (the target:
within 10%). Then two clips (seeds 1 and 2): `--jobs 1` against `--jobs 2`. The footage and
the mesh are made once, before any timing; every timed run writes into a fresh folder.
"""

import argparse
import json
import pathlib
import shutil
import statistics
import subprocess
import tempfile
import time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default="target/release/windcap")
    ap.add_argument("--out", type=pathlib.Path)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    out = args.out or pathlib.Path(tempfile.mkdtemp())
    run = lambda *a: subprocess.run([args.windcap, *map(str, a)], check=True, capture_output=True)  # noqa: E731
    for seed in (1, 2):
        if not (out / f"shot{seed}" / "truth.json").is_file():
            run("synth", "--out", out / f"shot{seed}", "--seed", seed)
    if not (out / "mesh" / "shrub.glb").is_file():
        run("synth-mesh", "--out", out / "mesh")

    def manifest(name, seeds):
        clips = [{"name": f"clip{s}", "clip": f"shot{s}/frames", "background": f"shot{s}/background",
                  "meshes": ["mesh/shrub.glb"]} for s in seeds]
        path = out / f"{name}.json"
        path.write_text(json.dumps({"format": "windcap-batch", "version": 1, "clips": clips}))
        return path

    def timed(body):
        seconds = []
        for _ in range(args.runs):
            work = out / "work"
            shutil.rmtree(work, ignore_errors=True)
            start = time.perf_counter()
            body(work)
            seconds.append(time.perf_counter() - start)
        shutil.rmtree(out / "work", ignore_errors=True)
        return statistics.median(seconds)

    def commands(work):
        run("extract", out / "shot1" / "frames", "--background", out / "shot1" / "background",
            "--out", work / "extract")
        run("bind", "--skeleton", work / "extract" / "skeleton.usda", "--mesh", out / "mesh" / "shrub.glb",
            "--out", work / "bind" / "shrub.usda")

    one, two = manifest("one", [1]), manifest("two", [1, 2])
    by_hand = timed(commands)
    batch1 = timed(lambda work: run("batch", one, "--out", work, "--jobs", 1))
    two1 = timed(lambda work: run("batch", two, "--out", work, "--jobs", 1))
    two2 = timed(lambda work: run("batch", two, "--out", work, "--jobs", 2))
    print(f"median of {args.runs} runs, seconds")
    print(f"{'':40} | {'s':>6} | ratio")
    print(f"{'one clip: extract, bind as commands':40} | {by_hand:6.2f} | 1.00")
    print(f"{'one clip: windcap batch --jobs 1':40} | {batch1:6.2f} | {batch1 / by_hand:.2f}")
    print(f"{'two clips: windcap batch --jobs 1':40} | {two1:6.2f} | 1.00")
    print(f"{'two clips: windcap batch --jobs 2':40} | {two2:6.2f} | {two2 / two1:.2f}")


if __name__ == "__main__":
    main()
