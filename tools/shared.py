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


def lk_forward_backward(prev, nxt, points, threshold=1.0):
    """OpenCV's pyramidal Lucas-Kanade of `points` from the grey image `prev` to `nxt` and back,
    with windcap's window (21), levels (3), iterations (30) and epsilon (0.01): where they went,
    and which held (found both ways, and back within `threshold` pixels of where they began)."""
    import cv2
    import numpy as np

    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
    to, st, _ = cv2.calcOpticalFlowPyrLK(prev, nxt, points, None, winSize=(21, 21), maxLevel=3, criteria=crit)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(nxt, prev, to, None, winSize=(21, 21), maxLevel=3, criteria=crit)
    return to, (st[:, 0] == 1) & (st2[:, 0] == 1) & (np.linalg.norm(back - points, axis=1) < threshold)
