"""Real footage no one here made: OpenCV's sample clip of a tree in wind (tree.avi from the Debian
package opencv-doc, which tools/test.sh installs under target/real-footage/; 320x240 Cinepak, 68
frames with irregular time stamps over 29.6 s, no clean plate, a window post at the left edge and
bright sky at the top right). windcap must rig the tree, not its surroundings, play the wind as
fast as it was filmed, and keep more usable features on the tree than OpenCV's plain pipeline
keeps complete."""

import json
import os
import pathlib

import cv2
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tree_avi():
    folder = pathlib.Path(os.environ.get("WINDCAP_REAL_FOOTAGE", ROOT / "target" / "real-footage"))
    clip = folder / "tree.avi"
    assert clip.is_file(), f"{clip} is missing: tools/test.sh installs it (Debian opencv-doc)"
    return clip


def first_seen(track):
    """Where a track was first tracked (a feature found after the first frame starts later)."""
    return next(p for p in track["positions"] if p is not None)


def off_the_plant(x, y):
    """The clip's surroundings, drawn by hand from its first frame: the window post at the left
    edge (its right side slants from x = 52 at the top to 35 at the bottom) and the bright sky
    right of the crown."""
    return x < 52 - 17 * y / 240 + 2 or (x > 265 and y < 140)


@pytest.fixture(scope="module")
def extracted(windcap, tree_avi, tmp_path_factory):
    out = tmp_path_factory.mktemp("tree")
    run = windcap("extract", tree_avi, "--out", out)
    load = lambda name: json.loads((out / name).read_text())
    return out, run.stdout, load("tracks.json"), load("hierarchy.json"), load("skeleton.json"), load("report.json")


def test_the_wind_plays_as_fast_as_it_was_filmed(extracted):
    _, _, tracks, _, skeleton, report = extracted
    filmed = tracks["source_times"][-1]
    assert len(tracks["source_times"]) == 68 and filmed == pytest.approx(29.53, abs=0.01)
    duration = (skeleton["frames"] - 1) / skeleton["fps"]
    print(f"filmed over {filmed:.2f} s; the animation spans {duration:.2f} s ({skeleton['frames']} frames at {skeleton['fps']} fps)")
    assert abs(duration - filmed) <= 1 / skeleton["fps"]
    assert report["timing"] == "resampled" and report["duration_s"] == pytest.approx(duration)


def test_the_rig_is_on_the_tree_not_its_surroundings(extracted):
    out, _, tracks, hierarchy, skeleton, report = extracted
    by_id = {f["id"]: f for f in tracks["features"]}
    starts = [first_seen(by_id[i]) for i in hierarchy["features"]]
    on_plant = sum(not off_the_plant(*p) for p in starts)
    tips = [j for j in skeleton["joints"] if j["kind"] == "tip"]
    tips_off = [j["name"] for j in tips if off_the_plant(*j["image_positions"][0])]
    print(f"{len(starts)} features rigged, {on_plant} on the tree ({100 * on_plant / len(starts):.0f}%), "
          f"{report['features']['partial']} of them partial; {len(tips)} tips, {len(tips_off)} off the tree; "
          f"{report['features']['static_rejected']} static features rejected")
    assert len(starts) >= 100
    assert on_plant >= 0.9 * len(starts)
    assert tips and not tips_off
    assert (out / "report.png").is_file()


def opencv_complete_tracks(clip, max_corners, min_distance):
    """OpenCV's plain pipeline: Shi-Tomasi corners in the first frame, pyramidal Lucas-Kanade
    (21x21 window, 3 levels) frame to frame, a 1-pixel forward-backward check; the start of
    every track that survives the whole clip."""
    video = cv2.VideoCapture(str(clip))
    ok, frame = video.read()
    assert ok
    prev = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    points = cv2.goodFeaturesToTrack(prev, max_corners, 0.01, min_distance, blockSize=3)
    start = points.reshape(-1, 2).copy()
    alive = np.ones(len(start), bool)
    params = dict(winSize=(21, 21), maxLevel=3, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))
    while True:
        ok, frame = video.read()
        if not ok:
            break
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        forward, st1, _ = cv2.calcOpticalFlowPyrLK(prev, gray, points, None, **params)
        back, st2, _ = cv2.calcOpticalFlowPyrLK(gray, prev, forward, None, **params)
        fb = np.linalg.norm((back - points).reshape(-1, 2), axis=1)
        alive &= (st1.ravel() == 1) & (st2.ravel() == 1) & (fb <= 1.0)
        points, prev = forward, gray
    return start[alive]


def test_twice_as_many_usable_features_on_the_tree_as_opencvs_plain_pipeline(windcap, tree_avi, tmp_path):
    # The same candidate budget for both: 1600 corners at least 5.1 px apart.
    windcap("track", tree_avi, "--out", tmp_path, "--features", 1600, "--candidates", 1)
    tracks = json.loads((tmp_path / "tracks.json").read_text())
    least = int(np.ceil(0.6 * tracks["frames"]))
    usable = [f for f in tracks["features"] if not f.get("still") and sum(p is not None for p in f["positions"]) >= least]
    ours = sum(not off_the_plant(*first_seen(f)) for f in usable)
    complete = sum(all(p is not None for p in f["positions"]) for f in usable)
    theirs_all = opencv_complete_tracks(tree_avi, 1600, 5.1)
    theirs = sum(not off_the_plant(x, y) for x, y in theirs_all)
    print(f"usable moving features on the tree: windcap {ours} ({complete} complete, {len(usable) - complete} partial) "
          f"against OpenCV's plain pipeline's {theirs} complete ({len(theirs_all)} in all): {ours / theirs:.2f} times")
    assert ours >= 2 * theirs


def test_the_capture_report_of_partial_tracks_agrees_with_usdskel(extracted):
    from test_report import check_fidelity

    out, _, tracks, hierarchy, _, report = extracted
    # Partial: the clustered features with a frame they were not tracked in (real footage has
    # them: leaves turn away and back).
    by_id = {t["id"]: t for t in tracks["features"]}
    gaps = sum(any(p is None for p in by_id[i]["positions"]) for i in hierarchy["features"])
    assert report["features"]["used"] == len(hierarchy["features"])
    assert report["features"]["partial"] == gaps and gaps >= 0.2 * len(hierarchy["features"])
    check_fidelity(out)
