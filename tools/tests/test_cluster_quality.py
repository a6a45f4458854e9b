"""Clustering against the default synthetic shot's truth and against SciPy.

One default shot (640x480, 150 frames, 8 terminal branches), tracked with the defaults and
clustered with each distance. The quality figures are printed (run pytest with -s to see them).
"""

import json

import numpy as np
import pytest
from scipy.cluster.hierarchy import linkage

from cluster_truth import adjusted_rand_index, agreement, gust_and_calm_overlap


@pytest.fixture(scope="module")
def default_shot(windcap, default_synth, tmp_path_factory):
    out = tmp_path_factory.mktemp("clusters")
    shot, track = default_synth, out / "track"
    windcap("track", shot / "frames", "--background", shot / "background", "--out", track)
    runs = {}
    for distance in ["rigid", "product", "sum", "position"]:
        d = out / distance
        windcap("cluster", track / "tracks.json", "--out", d, "--distance", distance, "--lod", "4,6,8",
                "--save-distances", d / "distances.f64")
        runs[distance] = d
    windcap("cluster", track / "tracks.json", "--out", out / "average", "--linkage", "average",
            "--save-distances", out / "average" / "distances.f64")
    runs["average"] = out / "average"
    return shot, json.loads((track / "tracks.json").read_text()), runs


def load(run):
    return json.loads((run / "hierarchy.json").read_text())


def test_adjusted_rand_index_known_values():
    assert adjusted_rand_index([0, 0, 1, 1], [5, 5, 2, 2]) == 1.0
    # Hubert and Arabie's index for these two labellings is 4/7.
    assert adjusted_rand_index([0, 0, 1, 1], [0, 0, 1, 2]) == pytest.approx(4 / 7)
    # Every pair split: index 0, expected 6 * 3 / 15 = 1.2, maximum 4.5, so -1.2 / 3.3 = -4/11.
    assert adjusted_rand_index([0, 0, 0, 1, 1, 1], [0, 1, 2, 0, 1, 2]) == pytest.approx(-4 / 11)


def test_default_groups_match_the_true_branches_and_beat_position_alone(default_shot):
    shot, tracks, runs = default_shot
    scores = {name: agreement(shot, tracks, load(run)) for name, run in runs.items()}
    for name, s in scores.items():
        print(f"{name}: ARI {s['terminal']:.3f} at {load(runs[name])['cuts'][0]['groups']} groups; "
              f"{s['true_branches']} true branches, {s['features_on_leaves']} features on leaves")
    assert scores["rigid"]["terminal"] >= 0.8
    assert scores["rigid"]["terminal"] > scores["position"]["terminal"] + 0.2
    assert scores["rigid"]["terminal"] > scores["product"]["terminal"]
    # Whatever the number of groups, motion beats position on this shot.
    for k in (4, 6, 8):
        assert scores["rigid"][k] > scores["position"][k], k


def test_rejected_frames_are_gusts_and_calm_above_chance(default_shot):
    shot, _, runs = default_shot
    h = load(runs["rigid"])
    o = gust_and_calm_overlap(shot, h)
    print(f"rejected {o['rejected']} of {len(h['frame_means'])} velocity frames: precision {o['precision']:.2f} "
          f"(chance {o['chance_precision']:.2f}), recall {o['recall']:.2f} of {o['gust_or_calm']} gust or calm frames")
    # The rule, recomputed: a frame whose mean lies beyond 2 standard deviations of the frame
    # means (windcap's default --reject-sigmas) is rejected, every other kept.
    means = np.array(h["frame_means"])
    beyond = np.abs(means - means.mean()) - 2.0 * means.std()
    clear = np.abs(beyond) > 1e-9 * means.std()
    assert [t for t in np.flatnonzero(clear) if beyond[t] > 0] == [t for t in h["rejected_frames"] if clear[t]]
    assert o["rejected"] == len(h["rejected_frames"])
    assert o["precision"] >= 1.4 * o["chance_precision"]
    assert sorted(h["inlier_frames"] + h["rejected_frames"]) == list(range(len(h["frame_means"])))


@pytest.mark.parametrize("name,method", [("rigid", "ward"), ("product", "ward"), ("average", "average")])
def test_linkage_of_the_shot_equals_scipy(default_shot, name, method):
    _, _, runs = default_shot
    h = load(runs[name])
    condensed = np.fromfile(runs[name] / "distances.f64", "<f8")
    n = len(h["features"])
    assert condensed.size == n * (n - 1) // 2
    ours, theirs = np.array(h["linkage"], dtype=float), linkage(condensed, method=method)
    np.testing.assert_allclose(ours[:, 2], theirs[:, 2], rtol=1e-9, atol=0)
    np.testing.assert_array_equal(ours[:, 3], theirs[:, 3])
    np.testing.assert_array_equal(np.sort(ours[:, :2], axis=1), np.sort(theirs[:, :2], axis=1))


def test_rigid_distance_equals_a_direct_computation(default_shot):
    """windcap's matrix against numpy's, term by term from the tracks, over the inlier frames."""
    _, tracks, runs = default_shot
    h = load(runs["rigid"])
    by_id = {f["id"]: f for f in tracks["features"]}
    p = np.array([by_id[i]["positions"] for i in h["features"]], dtype=np.float64)  # n x F x 2
    v = p[:, 1:] - p[:, :-1]
    still = np.hypot(v[..., 0], v[..., 1]) < 0.05
    direction = np.arctan2(v[..., 1], v[..., 0])
    iu = np.triu_indices(len(p), 1)
    dist = np.linalg.norm(p[iu[0]] - p[iu[1]], axis=2)  # pairs x F
    dev = np.abs(dist - dist.mean(axis=1, keepdims=True))[:, :-1]
    angle = np.abs(direction[iu[0]] - direction[iu[1]])
    angle = np.minimum(angle, 2 * np.pi - angle)
    angle[still[iu[0]] | still[iu[1]]] = np.pi / 2
    expect = (dev * angle)[:, h["inlier_frames"]].mean(axis=1) / (dev.std() * angle.std())
    ours = np.fromfile(runs["rigid"] / "distances.f64", "<f8")
    np.testing.assert_allclose(ours, expect, rtol=2e-4, atol=1e-6 * expect.max())
