"""windcap's front end on a photoreal shot no one here drew: ez-tree's bush (npm
@dgreenheck/ez-tree) in turbulent wind, rendered by Blender Cycles with sun, shadows, scenery
(soil, stones, a wall, a static green tree line), depth of field, render noise and JPEG frames
(tools/photoreal.py; the shot is kept in tests/data/photoreal/bush-small, made by the command
in its truth.json), and an oak of the same kind whose bare trunk shows (oak-small). Scored
against the shot's exact truth (tools/photoreal_truth.py: the pinhole ray through a feature's
first pixel, carried by the object it hits), and OpenCV's plain pyramidal LK from the same
start points.

With WINDCAP_BLENDER_TESTS=1, Blender rebuilds the shot's scene and its truth must be the kept
one's."""

import json
import os
import pathlib
import subprocess

import cv2
import numpy as np
import pytest

from bench_grade import truth_grade
from bench_photoreal import score
from photoreal_truth import SCENERY, Shot, check
from shared import ez_tree

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHOT = ROOT / "tests" / "data" / "photoreal" / "bush-small"
# An oak whose bare trunk shows under its crown (the same kind of shot, moderate wind).
OAK = ROOT / "tests" / "data" / "photoreal" / "oak-small"


@pytest.fixture(scope="module")
def extracted(windcap, tmp_path_factory):
    work = tmp_path_factory.mktemp("photoreal") / "extract"
    windcap("extract", SHOT / "frames", "--out", work)
    windcap("mask", SHOT / "frames", "--out", work / "mask")
    return work


def test_the_shots_truth_agrees_with_its_own_id_pass():
    # The ray cast (numpy, from the kept geometry) and Cycles' id pass are independent
    # accounts of what each pixel shows; they differ only on a few pixels' sub-pixel edges.
    c = check(SHOT)
    assert c["agree_frame0"] >= 0.97, c
    assert c["plant_points"] >= 20, c


def test_the_mask_leaves_out_still_vegetation_and_moving_shadows(extracted):
    shot = Shot(SHOT)
    masks = sorted((extracted / "mask" / "masks").glob("*.png"))
    assert len(masks) == shot.frames
    # The static tree line: scenery objects far behind the wall.
    far = np.nonzero((shot.role == SCENERY) & (shot.matrices[0, :, 1, 3] > 8.0))[0]
    ground = np.nonzero((shot.role == SCENERY) & (shot.matrices[0, :, 2, 3] < 0.0))[0]
    # The kept shot's tree line is 9 objects, its ground one.
    assert len(far) == 9 and len(ground) == 1
    on_trees, on_ground, plant_kept = [], [], []
    for f in range(0, shot.frames, 4):
        m = cv2.imread(str(masks[f]), cv2.IMREAD_GRAYSCALE) > 127
        ids = shot.ids(f)
        trees, soil = np.isin(ids, far), np.isin(ids, ground)
        plant = (shot.role[ids] > 0) & (shot.role[ids] < SCENERY)
        on_trees.append(m[trees].mean())
        on_ground.append(m[soil].mean())
        plant_kept.append(m[plant].mean())
    # Green, but never moving: scenery. Before, the whole tree line was plant.
    assert max(on_trees) < 0.01, on_trees
    # Nor, nearly all of it, the ground the plant casts its moving shadow on.
    assert np.mean(on_ground) < 0.03, on_ground
    assert np.mean(plant_kept) > 0.3, plant_kept


def test_tracking_follows_the_exact_points_no_worse_than_plain_lk(extracted):
    s = score(SHOT, extracted)
    print(json.dumps(s))
    assert s["features"] >= 30, s
    # Four in five on the plant (the rest mostly wall and soil seen through the sparse bush,
    # their windows full of moving leaves): issue 28's target of 98% is not met yet.
    assert s["on_plant"] >= 0.75, s
    # windcap's refined tracks against OpenCV's plain LK, each against the exact truth.
    assert s["track_median"] <= 1.1 * s["lk_median"], s
    assert s["track_p90"] <= 1.1 * s["lk_p90"], s
    # Closer to the exact points than standing still would be.
    assert s["track_median"] < s["motion_median"], s


def test_the_report_grades_the_shot_poor_as_its_truth_does_and_says_why(extracted):
    # The truth: tracking 1.2 / 2.9 px, an automatic cut of ARI about 0.2 against the true
    # branches. Before its calibration the report called this capture fair.
    s = score(SHOT, extracted)
    truth, missed = truth_grade(dict(s, ari=s["cut_ari"]))
    assert truth == "poor" and "ARI" in missed, (truth, missed, s)
    report = json.loads((extracted / "report.json").read_text())
    assert report["grade"] == "poor", report["concerns"]
    assert any("reproduces only" in c for c in report["concerns"]), report["concerns"]


def test_the_base_is_the_bare_trunks_foot(windcap, tmp_path):
    # The trunk neither moves nor is green; the crown above it does both. Before the trunk was
    # followed, the base sat on the crown's lowest leaves, 39 px above the foot.
    shot = Shot(OAK)
    windcap("extract", OAK / "frames", "--out", tmp_path / "extract")
    base = np.array(json.loads((tmp_path / "extract" / "skeleton.json").read_text())["base_px"])
    foot = shot.pixels(shot.base[None], 0)[0]
    assert np.linalg.norm(base - foot) <= 5.0, (base, foot)


@pytest.mark.skipif(os.environ.get("WINDCAP_BLENDER_TESTS") != "1",
                    reason="Blender is opt-in: WINDCAP_BLENDER_TESTS=1 tools/test.sh")
def test_blender_rebuilds_the_kept_shots_truth(tmp_path):
    meta = json.loads((SHOT / "truth.json").read_text())
    p = meta["parameters"]
    plant = tmp_path / "plant"
    ez_tree(*meta["ez_tree"], plant)
    args = [str(ROOT / ".venv-blender" / "bin" / "python"), str(ROOT / "tools" / "photoreal.py"), str(plant),
            str(tmp_path / "shot"), "--truth-only"]
    for k in ("wind", "toward_camera", "frames", "fps", "width", "height", "samples", "distance", "height_m",
              "sun_elevation", "sun_azimuth", "fstop", "seed", "leaf_share"):
        args += [f"--{k.replace('_', '-')}", str(p[k])]
    subprocess.run(args, check=True, capture_output=True)
    kept, made = np.load(SHOT / "truth.npz"), np.load(tmp_path / "shot" / "truth.npz")
    for name in ("tri_local", "tri_object", "matrices", "projection", "role", "branch", "parent"):
        np.testing.assert_allclose(made[name], kept[name], atol=1e-5, err_msg=name)


def test_on_the_true_groups_the_rig_reproduces_what_a_similarity_per_group_does(tmp_path):
    """The ladder's last rungs on the kept bush: exact dense tracks cut into the true groups
    (two levels of the plant's own branching), the rig built by `windcap skeleton` reproduces
    what one free similarity per true group and frame explains, or more (its joints chain the
    groups' motion); and its report's figure is the ladder's recomputation from skeleton.json."""
    from ladder import ladder

    exe = os.environ.get("WINDCAP", str(ROOT / "target" / "release" / "windcap"))
    rows = ladder(exe, SHOT, SHOT / "frames", tmp_path)
    for level in ["", ", a level finer"]:
        rig, ceiling = rows["true groups" + level], rows["a similarity per true group" + level]
        assert rig["cut_ari"] == 1.0 and rig["groups"] == rig["true_groups"] > 1
        assert rig["rig"] >= 0.9 * ceiling["rig"] > 0, (level, rig, ceiling)
    # A window tracker follows its window's mean motion, not its centre's: on this bush even a
    # perfect one gives the rig less than the same features followed exactly.
    assert rows["a perfect 21 px window tracker"]["rig"] < rows["exact features"]["rig"]


def test_a_window_of_one_point_moves_as_its_point():
    """The perfect window tracker's motion, shrunk to its centre, is the centre point's own."""
    from ladder import window_motion
    from photoreal_truth import SCENERY, Shot

    shot = Shot(SHOT)
    role = shot.role[shot.ids(0)]
    ys, xs = np.nonzero((role > 0) & (role < SCENERY))
    starts = np.c_[xs, ys][:: max(1, len(xs) // 5)][:5].astype(np.float64)
    centre = shot.follow(*shot.cast(0, starts))
    assert np.isfinite(centre).all() and np.ptp(centre[:, :, 0], axis=0).max() > 0.1
    np.testing.assert_allclose(window_motion(shot, 0, starts, 1e-6), centre, atol=1e-4)
