"""Benchmark: grouping tracks by their motion on the field's benchmark, Hopkins 155 (Tron and
Vidal, CVPR 2007; `../shared/data/hopkins155.npz`, 156 sequences with `dancing`).

    .venv/bin/python tools/bench_hopkins.py [--windcap PATH] [--data FILE] [--distance D ...]
        [--linkage L] [--only NAME ...] [--out DIR] [--prototype] [--own-count]

Each sequence is written as windcap's `tracks.json` (every point tracked in every frame, the
image's size from the points' extent) and grouped by `windcap cluster --groups K` with the
true number of motions, for each `--distance`. The benchmark's measure is the
misclassification rate: the share of points in the wrong group under the best one-to-one
matching of groups to motions (scipy's linear_sum_assignment). Printed per category
(checkerboard, traffic, articulated and non-rigid, as the data's README sorts them), mean and
median, beside the published figures of LSA (Yan and Pollefeys 2006) and SSC (Elhamifar and
Vidal 2013). `--own-count` also lets windcap's automatic cut choose the number of groups
(between 2 and 5) and prints the same figures and the share of sequences where it chose right.

`--prototype` also groups each sequence by a numpy prototype of windcap's `subspace` distance
(an independent check of it): the least-squares self-expression (Lu et al. 2012, `C = (X^T X +
lambda I)^-1 X^T X` over the unit-length trajectories, affinity `|C| + |C^T|`) times `exp(-d /
(10 median d))` of windcap's own rigid distance `d` (`--save-distances`) times the squared
cosines between the unit-length rows of the trajectories' first r right singular vectors; the
top K eigenvectors of the normalised affinity, row-normalised, grouped by Ward's linkage, at
the rank r (up to 16 evenly spaced from K to 4K) whose groups have the smallest normalised
cut. It also prints the prototype at the rank whose groups the truth scores best: a bound on
any rule that chooses the rank.
"""

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
from scipy.optimize import linear_sum_assignment

ROOT = pathlib.Path(__file__).resolve().parent.parent
ARTICULATED = ("arm", "articulated", "head", "people1", "people2", "two_cranes", "dancing", "kanatani")
# Published mean misclassification over the 155 sequences (Tron and Vidal 2007; Elhamifar and
# Vidal 2013), percent.
PUBLISHED = {"LSA": 4.94, "SSC": 2.18}


def category(name):
    if name[0].isdigit():
        return "checkerboard"
    if name.startswith(ARTICULATED):
        return "articulated"
    return "traffic"


def misclassification(truth, labels):
    """The share of points in the wrong group under the best one-to-one matching."""
    t = np.unique(truth, return_inverse=True)[1]
    g = np.unique(labels, return_inverse=True)[1]
    table = np.zeros((g.max() + 1, t.max() + 1))
    np.add.at(table, (g, t), 1)
    rows, cols = linear_sum_assignment(-table)
    return 1.0 - table[rows, cols].sum() / len(truth)


def tracks_json(xy):
    """windcap's tracks.json of points x frames x 2 pixel positions, all tracked throughout."""
    n, frames, _ = xy.shape
    lo = xy.reshape(-1, 2).min(0)
    pts = xy - np.minimum(lo, 0.0)
    w, h = (int(np.ceil(v)) + 2 for v in pts.reshape(-1, 2).max(0))
    return {
        "format": "windcap-tracks", "version": 1, "width": w, "height": h, "fps": 25.0, "first_frame": 0,
        "frames": frames, "requested": n, "candidates": n, "complete": n,
        "losses": {"matching": 0, "forward_backward": 0, "residual": 0, "background": 0},
        "plant_extent": [None] * frames,
        "features": [{"id": i, "positions": pts[i].astype(float).tolist()} for i in range(n)],
    }


CATEGORIES = ("checkerboard", "traffic", "articulated")


def mean_by_category(errors):
    """The mean of `errors` (by sequence name) over all sequences (key None) and per category."""
    return {c: float(np.mean([v for n, v in errors.items() if c is None or category(n) == c]))
            for c in (None, *CATEGORIES)}


def cluster(windcap, tracks, out, *options):
    """`windcap cluster` of `tracks` into `out` with `options`; its hierarchy.json, or the exit
    naming what failed."""
    run = subprocess.run([windcap, "cluster", str(tracks), "--out", str(out), "--min-groups", "2",
                          *map(str, options)], capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"{tracks}: windcap cluster {' '.join(map(str, options))} failed: {run.stderr.strip()}")
    return json.loads((out / "hierarchy.json").read_text())


LAMBDA = 1e-5
RIGID_SCALE = 10.0


def normalised_cut(a, labels):
    """The normalised cut of the affinity `a` (zero on its diagonal) by the groups `labels`."""
    degree = a.sum(1) + 1e-12
    return sum(1.0 - a[labels == g][:, labels == g].sum() / degree[labels == g].sum() for g in np.unique(labels))


def spectral_groups(a, k):
    """Ward's K groups of the unit-length rows of the top K eigenvectors of the normalised
    affinity `a`."""
    from scipy.cluster.hierarchy import fcluster, linkage

    a = a.copy()
    np.fill_diagonal(a, 0.0)
    degree = a.sum(1) + 1e-12
    _, v = np.linalg.eigh(a / np.sqrt(degree[:, None] * degree[None]))
    e = v[:, -k:]
    e /= np.linalg.norm(e, axis=1, keepdims=True) + 1e-12
    return fcluster(linkage(e, "ward"), k, "maxclust")


def prototype(xy, rigid, k, truth):
    """The prototype's K groups of the trajectories `xy` (points x frames x 2), `rigid` the
    square matrix of windcap's rigid distances, and the misclassification of the rank that
    `truth` (each point's motion) would choose: a bound on what any rule choosing the rank
    could reach."""
    n, frames, _ = xy.shape
    x = xy.transpose(1, 2, 0).reshape(2 * frames, n)
    unit = x / (np.linalg.norm(x, axis=0, keepdims=True) + 1e-12)
    g = unit.T @ unit
    c = np.linalg.solve(g + LAMBDA * np.eye(n), g)
    np.fill_diagonal(c, 0.0)
    expressed = np.abs(c) + np.abs(c.T)
    base = expressed / expressed.max() * np.exp(-rigid / (RIGID_SCALE * np.median(rigid[rigid > 0])))
    np.fill_diagonal(base, 0.0)
    _, _, vt = np.linalg.svd(x, full_matrices=False)
    most = min(4 * k, vt.shape[0])
    ranks = sorted(set(k + (s * (most - k) + 7) // 15 for s in range(16))) if most > k else [most]
    best, bound = None, 1.0
    for r in ranks:
        rows = vt[:r].T / (np.linalg.norm(vt[:r].T, axis=1, keepdims=True) + 1e-12)
        a = (rows @ rows.T) ** 2 * base
        labels = spectral_groups(a, k)
        cut = normalised_cut(a, labels)
        if best is None or cut < best[0]:
            best = (cut, labels)
        bound = min(bound, misclassification(truth, labels))
    return best[1], bound


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default=str(ROOT / "target" / "release" / "windcap"))
    ap.add_argument("--data", type=pathlib.Path, default=ROOT.parent / "shared" / "data" / "hopkins155.npz")
    ap.add_argument("--distance", nargs="*", default=["rigid"])
    ap.add_argument("--linkage", default="ward")
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--out", type=pathlib.Path)
    ap.add_argument("--prototype", action="store_true", help="also the numpy prototype of a subspace-aware affinity")
    ap.add_argument("--own-count", action="store_true",
                    help="also let windcap choose the number of groups (its automatic cut, 2 to 5 groups)")
    args = ap.parse_args()
    d = np.load(args.data)
    names = [str(n) for n in d["names"]]
    if args.only:
        names = [n for n in names if n in args.only]
    out = args.out or pathlib.Path(tempfile.mkdtemp())
    errors = {dist: {} for dist in args.distance}
    if args.prototype:
        errors["prototype"] = {}
        errors["prototype, rank by the truth"] = {}
    chosen = {dist: {} for dist in args.distance} if args.own_count else {}
    for name in names:
        xy, s = d["x_" + name].astype(np.float64), d["s_" + name]
        k = len(np.unique(s))
        work = out / name
        work.mkdir(parents=True, exist_ok=True)
        (work / "tracks.json").write_text(json.dumps(tracks_json(xy)))
        row = []
        tracks = work / "tracks.json"
        for dist in args.distance:
            h = cluster(args.windcap, tracks, work / dist, "--groups", k, "--distance", dist, "--linkage", args.linkage)
            errors[dist][name] = misclassification(s, np.array(h["terminal_labels"]))
            row.append(f"{dist} {100 * errors[dist][name]:5.1f}%")
            if args.own_count:
                h = cluster(args.windcap, tracks, work / "own", "--distance", dist, "--linkage", args.linkage,
                            "--max-groups", 5)
                chosen[dist][name] = (misclassification(s, np.array(h["terminal_labels"])), h["cuts"][0]["groups"] == k)
                row.append(f"own count {h['cuts'][0]['groups']} ({100 * chosen[dist][name][0]:.1f}%)")
        if args.prototype:
            from scipy.spatial.distance import squareform

            saved = work / "rigid.f64"
            cluster(args.windcap, tracks, work / "for-prototype", "--groups", k, "--save-distances", saved)
            labels, bound = prototype(xy, squareform(np.fromfile(saved, "<f8")), k, s)
            errors["prototype"][name] = misclassification(s, labels)
            errors["prototype, rank by the truth"][name] = bound
            row.append(f"prototype {100 * errors['prototype'][name]:5.1f}%")
        print(f"{name:>24} ({category(name)}, {k} motions, {len(s)} points): " + ", ".join(row), flush=True)
    print()
    print("| distance | all, mean | all, median | checkerboard | traffic | articulated |")
    print("|---|---|---|---|---|---|")
    counts = {c: sum(category(n) == c for n in names) for c in CATEGORIES}
    for dist, e in errors.items():
        m = mean_by_category(e)
        label = {"prototype": "its numpy prototype (`--prototype`)",
                 "prototype, rank by the truth": "the prototype at the rank the truth chooses (a bound)"}.get(
            dist, f"windcap `{dist}`")
        print(f"| {label} | {100 * m[None]:.2f}% | {100 * np.median(list(e.values())):.2f}% | "
              + " | ".join(f"{100 * m[c]:.2f}% ({counts[c]})" for c in CATEGORIES) + " |")
    for dist, c in chosen.items():
        e = {n: v[0] for n, v in c.items()}
        m = mean_by_category(e)
        right = np.mean([v[1] for v in c.values()])
        print(f"| windcap `{dist}`, its own count (right on {100 * right:.0f}%) | {100 * m[None]:.2f}% | "
              f"{100 * np.median(list(e.values())):.2f}% | " + " | ".join(f"{100 * m[cat]:.2f}%" for cat in CATEGORIES)
              + " |")
    for method, v in PUBLISHED.items():
        print(f"| {method}, as published | {v:.2f}% | | | | |")


if __name__ == "__main__":
    main()
