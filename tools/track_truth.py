"""Errors of feature tracks against a synthetic shot's ground truth.

Each feature sits, at frame 0, on the leaf on top at its pixel (`leaf_ids.png`); the truth's
per-frame affine of that leaf gives where that point of the leaf is at every later frame. Used
by the tests and by tools/bench_tracking.py; also a command:

    python tools/track_truth.py SHOT_DIR TRACKS_JSON
"""

import json
import pathlib
import sys

import numpy as np


def load_truth(shot):
    shot = pathlib.Path(shot)
    truth = json.loads((shot / "truth.json").read_text())
    import cv2

    ids = cv2.imread(str(shot / "leaf_ids.png"), cv2.IMREAD_UNCHANGED).astype(np.int64) - 1
    motion = np.array([leaf["motion"] for leaf in truth["leaves"]], dtype=np.float64)  # leaves x frames x 6
    return truth, ids, motion


def true_positions(truth, ids, motion, start):
    """Where the points `start` (n x 2, frame 0) truly are at every frame: frames x n x 2, NaN
    for points on no leaf."""
    n = len(start)
    h, w = ids.shape
    xi = np.clip(np.rint(start[:, 0]).astype(int), 0, w - 1)
    yi = np.clip(np.rint(start[:, 1]).astype(int), 0, h - 1)
    leaf = ids[yi, xi]
    out = np.full((motion.shape[1], n, 2), np.nan)
    ok = leaf >= 0
    m = motion[leaf[ok]]  # n_ok x frames x 6
    x, y = start[ok, 0][:, None], start[ok, 1][:, None]
    out[:, ok, 0] = (m[:, :, 0] * x + m[:, :, 1] * y + m[:, :, 2]).T
    out[:, ok, 1] = (m[:, :, 3] * x + m[:, :, 4] * y + m[:, :, 5]).T
    return out


def errors(shot, positions):
    """Per-frame, per-feature error (frames x n) of `positions` (frames x n x 2, NaN where
    lost); NaN where the feature is lost or on no leaf."""
    truth, ids, motion = load_truth(shot)
    expected = true_positions(truth, ids, motion, positions[0])
    return np.linalg.norm(positions - expected, axis=2)


def tracks_array(tracks):
    frames = tracks["frames"]
    feats = tracks["features"]
    out = np.full((frames, len(feats), 2), np.nan)
    for j, f in enumerate(feats):
        for t, p in enumerate(f["positions"]):
            if p is not None:
                out[t, j] = p
    return out


def summary(err):
    """Median and 90th percentile over all frames of complete tracks on a leaf."""
    complete = ~np.isnan(err).any(axis=0)
    e = err[:, complete].ravel()
    return {"tracks": int(complete.sum()), "median": float(np.median(e)), "p90": float(np.percentile(e, 90)),
            "final_median": float(np.median(err[-1, complete]))}


if __name__ == "__main__":
    shot, tracks = sys.argv[1], json.loads(pathlib.Path(sys.argv[2]).read_text())
    print(json.dumps(summary(errors(shot, tracks_array(tracks))), indent=2))
