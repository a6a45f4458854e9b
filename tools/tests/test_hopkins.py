"""Grouping tracks by their motion on the field's benchmark, Hopkins 155 (Tron and Vidal 2007),
on 18 of its sequences kept in tests/data/hopkins (10 checkerboard, 4 traffic, 4 articulated):
each written as windcap's tracks.json and grouped by `windcap cluster --groups K` with the
true number of motions, scored against the benchmark's true motion of every point (the share
misclassified under the best matching of groups). tools/bench_hopkins.py runs all 156."""

import json
import pathlib

import numpy as np
import pytest

from bench_hopkins import mean_by_category, misclassification, tracks_json

DATA = pathlib.Path(__file__).resolve().parents[2] / "tests" / "data" / "hopkins" / "subset.npz"


@pytest.fixture(scope="module")
def errors(windcap, tmp_path_factory):
    d = np.load(DATA)
    out = tmp_path_factory.mktemp("hopkins")
    found = {"rigid": {}, "subspace": {}, "rigid, own count": {}, "subspace, own count": {}}
    for name in (str(n) for n in d["names"]):
        xy, truth = d["x_" + name].astype(np.float64), d["s_" + name]
        k = len(np.unique(truth))
        (out / f"{name}.json").write_text(json.dumps(tracks_json(xy)))
        for method in found:
            distance, own = method.split(",")[0], method.endswith("own count")
            work = out / name / method.replace(", ", "-").replace(" ", "-")
            count = ["--max-groups", 5] if own else ["--groups", k]
            windcap("cluster", out / f"{name}.json", "--out", work, *count, "--distance", distance, "--min-groups", 2)
            labels = np.array(json.loads((work / "hierarchy.json").read_text())["terminal_labels"])
            found[method][name] = misclassification(truth, labels)
    return found


def test_the_subspace_distance_groups_bodies_turning_in_depth(errors):
    assert all(len(e) == 18 for e in errors.values())
    rigid, subspace = mean_by_category(errors["rigid"]), mean_by_category(errors["subspace"])
    print({"rigid": rigid, "subspace": subspace})
    # The checkerboards turn in depth: the 2D rigid distance misplaces 11.6% of their points
    # here, three sequences by 28-38%.
    assert rigid["checkerboard"] > 0.08
    assert subspace["checkerboard"] < 0.03
    # Over the 18 (all 156: rigid 10.70%, subspace 1.48%; LSA, as published, 4.94%).
    assert subspace[None] < 0.5 * rigid[None]


def test_the_subspace_affinity_counts_the_motions(errors):
    """windcap chooses the number of motions (2 to 5): the subspace affinity's normalised cut
    counts them so that fewer points are misgrouped than by the rigid distance's own count
    (all 156: 3.87% against 17.22%), the checkerboards above all."""
    rigid, subspace = mean_by_category(errors["rigid, own count"]), mean_by_category(errors["subspace, own count"])
    print({"rigid, own count": rigid, "subspace, own count": subspace})
    assert subspace["checkerboard"] < 0.05 < rigid["checkerboard"]
    assert subspace[None] < 0.8 * rigid[None]
