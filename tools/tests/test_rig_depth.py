"""The rig's motion in depth against the synthetic shot's truth (tools/rig_truth.py, which
tools/bench_rig.py reports over 20 shots): the camera sees depth only through foreshortening and
parallax, so this is the part of the rig the image cannot check by itself."""

from rig_truth import depth_agreement


def test_a_rig_in_the_image_plane_does_not_move_in_depth(windcap, default_synth, tmp_path):
    windcap("extract", default_synth / "frames", "--background", default_synth / "background", "--out", tmp_path,
            "--depth", "plane")
    d = depth_agreement(default_synth, tmp_path)
    assert d["rig_px"] == 0.0 and d["explained"] == 0.0 and d["largest_tilt"] < 1e-6
    assert d["true_px"] > 1.0, "the default shot's branches move in depth"


def test_the_rig_does_not_swing_far_beyond_the_plant_in_depth(default_synth, default_extract):
    d = depth_agreement(default_synth, default_extract)
    print(d)
    # The tips' motion towards and away from the camera, root mean square over the clip: within
    # three times the true branch ends' (the default shot: 13.6 px against 6.4).
    assert 0.0 < d["rig_px"] <= 3.0 * d["true_px"], d
    # And it moves with the truth, not at random: toward the camera when the branch end does
    # (Pearson 0.31 on the default shot; 0 for motion unrelated to it).
    assert d["correlation"] >= 0.2, d
