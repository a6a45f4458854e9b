"""What the oracle tests and the benchmarks share, so that each is written once: the options the
default shot is extracted with, and making an ez-tree plant."""

import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[1]


def default_extract_args(synth, out):
    """`windcap extract`'s arguments for the default shot made by `windcap synth --out SYNTH`:
    its clean plate, levels of detail and the studio frame numbering."""
    return ["extract", synth / "frames", "--background", synth / "background", "--out", out, "--lod", "3,6",
            "--start-frame", 1001]


def ez_tree(preset, seed, out):
    """ez-tree's plant `preset` at `seed` in `out` (tools/plants/ez_tree.mjs: tree.obj, its
    textures, truth.json)."""
    subprocess.run(["node", str(ROOT / "tools" / "plants" / "ez_tree.mjs"), preset, str(seed), str(out)], check=True,
                   capture_output=True)
