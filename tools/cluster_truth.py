"""How well a hierarchy's groups match a synthetic shot's true branches.

Each clustered feature belongs to the terminal branch of the leaf on top at its frame-0 pixel
(`leaf_ids.png`, `truth.json`); features on the wood, on no leaf, are left out. The agreement
is the adjusted Rand index (Hubert and Arabie 1985): 1 for the same partition, about 0 for
chance. Used by the tests and by tools/bench_clustering.py; also a command:

    python tools/cluster_truth.py SHOT_DIR TRACKS_JSON HIERARCHY_JSON
"""

import json
import pathlib
import sys

import numpy as np

from track_truth import load_truth


def adjusted_rand_index(a, b):
    """The adjusted Rand index of two labellings of the same items."""
    a = np.unique(np.asarray(a), return_inverse=True)[1]
    b = np.unique(np.asarray(b), return_inverse=True)[1]
    table = np.zeros((a.max() + 1, b.max() + 1))
    np.add.at(table, (a, b), 1)
    pairs = lambda x: x * (x - 1) / 2  # noqa: E731
    both = pairs(table).sum()
    rows, cols, total = pairs(table.sum(1)).sum(), pairs(table.sum(0)).sum(), pairs(len(a))
    expected = rows * cols / total
    top = (rows + cols) / 2
    return 1.0 if top == expected else float((both - expected) / (top - expected))


def cut_agreement(truth, hierarchy):
    """The ARI against `truth` (a label per hierarchy feature, -1 for none) of the hierarchy's
    chosen cut, and the best ARI of any cut of its dendrogram into 2 to 30 groups (NaN where
    fewer than two features have a label)."""
    on = truth >= 0
    if on.sum() < 2:
        return float("nan"), float("nan")
    from scipy.cluster.hierarchy import fcluster
    cut = adjusted_rand_index(truth[on], np.array(hierarchy["terminal_labels"])[on])
    if not hierarchy["linkage"]:
        return cut, float("nan")
    z = np.array(hierarchy["linkage"], np.float64)[:, :4]
    return cut, max(adjusted_rand_index(truth[on], fcluster(z, k, "maxclust")[on]) for k in range(2, 31))


def true_branches(shot, tracks, hierarchy):
    """The true terminal joint of each clustered feature (-1 where it is on no leaf, or was
    found after the first frame)."""
    truth, ids, _ = load_truth(shot)
    by_id = {f["id"]: f for f in tracks["features"]}
    h, w = ids.shape
    out = []
    for fid in hierarchy["features"]:
        if by_id[fid]["positions"][0] is None:
            out.append(-1)
            continue
        x, y = by_id[fid]["positions"][0]
        leaf = ids[min(max(round(y), 0), h - 1), min(max(round(x), 0), w - 1)]
        out.append(truth["leaves"][leaf]["terminal"] if leaf >= 0 else -1)
    return np.array(out)


def agreement(shot, tracks, hierarchy):
    """Adjusted Rand index of every cut of `hierarchy` against the true branches, by number of
    groups, and of the chosen (terminal) cut under the key "terminal"."""
    branch = true_branches(shot, tracks, hierarchy)
    on_leaf = branch >= 0
    out = {c["groups"]: adjusted_rand_index(branch[on_leaf], np.array(c["labels"])[on_leaf])
           for c in hierarchy["cuts"]}
    out["terminal"] = adjusted_rand_index(branch[on_leaf], np.array(hierarchy["terminal_labels"])[on_leaf])
    out["true_branches"] = int(len(set(branch[on_leaf])))
    out["features_on_leaves"] = int(on_leaf.sum())
    return out


def gust_and_calm_overlap(shot, hierarchy):
    """Precision and recall of the rejected velocity frames against the shot's gust and calm
    frames (velocity frame t is rejected for the step t to t + 1; it counts as a gust or calm
    frame where either end is one), and what chance alone would give as precision."""
    truth = json.loads((pathlib.Path(shot) / "truth.json").read_text())
    special = set(truth["gust_frames"]) | set(truth["calm_frames"])
    velocity_frames = truth["frames"] - 1
    true = {t for t in range(velocity_frames) if t in special or t + 1 in special}
    rejected = set(hierarchy["rejected_frames"])
    hits = len(rejected & true)
    return {
        "precision": hits / len(rejected) if rejected else float("nan"),
        "recall": hits / len(true) if true else float("nan"),
        "chance_precision": len(true) / velocity_frames,
        "rejected": len(rejected),
        "gust_or_calm": len(true),
    }


if __name__ == "__main__":
    shot = sys.argv[1]
    tracks, hierarchy = (json.loads(pathlib.Path(p).read_text()) for p in sys.argv[2:4])
    print(json.dumps({"ari": agreement(shot, tracks, hierarchy), "frames": gust_and_calm_overlap(shot, hierarchy)},
                     indent=2))
