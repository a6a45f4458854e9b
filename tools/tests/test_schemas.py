"""Every JSON file windcap writes validates against its schema in schemas/, and the schemas
are strict enough to reject a broken file."""

import copy
import json

import jsonschema
import pytest


def validator(schema, name):
    s = schema(name)
    jsonschema.Draft202012Validator.check_schema(s)
    return jsonschema.Draft202012Validator(s)


def test_truth_json_validates(schema, small_shot):
    truth = json.loads((small_shot / "synth" / "truth.json").read_text())
    v = validator(schema, "truth.schema.json")
    v.validate(truth)
    assert len(truth["joints"][0]["positions_2d"]) == truth["frames"] == 6
    broken = copy.deepcopy(truth)
    del broken["leaves"][0]["motion"]
    with pytest.raises(jsonschema.ValidationError):
        v.validate(broken)
    broken = copy.deepcopy(truth)
    broken["leaves"][0]["motion"][0] = [1, 0, 0]
    with pytest.raises(jsonschema.ValidationError):
        v.validate(broken)


def test_mask_json_validates(schema, small_shot):
    report = json.loads((small_shot / "mask" / "mask.json").read_text())
    v = validator(schema, "mask.schema.json")
    v.validate(report)
    assert report["frames"] == len(report["names"]) == len(report["foreground_fraction"]) == 6
    broken = dict(report, background="guess")
    with pytest.raises(jsonschema.ValidationError):
        v.validate(broken)


def test_mask_json_of_the_segmentation_and_of_a_matte_validate(windcap, schema, small_shot, tmp_path):
    v = validator(schema, "mask.schema.json")
    windcap("mask", small_shot / "synth" / "frames", "--out", tmp_path / "seg")
    seg = json.loads((tmp_path / "seg" / "mask.json").read_text())
    v.validate(seg)
    assert seg["background"] == "segment" and "threshold" not in seg and seg["noise_sigma"] > 0
    windcap("mask", small_shot / "synth" / "frames", "--matte", small_shot / "synth" / "coverage",
            "--out", tmp_path / "matte")
    matte = json.loads((tmp_path / "matte" / "mask.json").read_text())
    v.validate(matte)
    assert matte["background"] == "matte"
    with pytest.raises(jsonschema.ValidationError):
        v.validate(dict(seg, coverage=1.5))


def test_tracks_json_validates(schema, small_shot):
    tracks = json.loads((small_shot / "track" / "tracks.json").read_text())
    v = validator(schema, "tracks.schema.json")
    v.validate(tracks)
    assert tracks["frames"] == 6
    assert all(len(f["positions"]) == 6 for f in tracks["features"])
    # --all-tracks keeps lost features: null from their loss on, never a guess after it.
    for f in tracks["features"]:
        p = f["positions"]
        if None in p:
            assert all(q is None for q in p[p.index(None):])
            assert f["lost"]["frame"] == p.index(None)
        else:
            assert "lost" not in f
    broken = copy.deepcopy(tracks)
    broken["features"][0]["positions"][0] = [1.0]
    with pytest.raises(jsonschema.ValidationError):
        v.validate(broken)


def test_hierarchy_json_validates_and_its_cuts_nest(schema, small_shot):
    h = json.loads((small_shot / "cluster" / "hierarchy.json").read_text())
    v = validator(schema, "hierarchy.schema.json")
    v.validate(h)
    n = len(h["features"])
    assert len(h["linkage"]) == n - 1
    assert sorted(h["inlier_frames"] + h["rejected_frames"]) == list(range(h["frames"] - 1))
    cuts = {c["groups"]: c["labels"] for c in h["cuts"]}
    assert cuts[h["cuts"][0]["groups"]] == h["terminal_labels"]
    assert set(cuts) >= {2, 4}
    for fine, coarse in [(4, 2)]:
        for g in set(cuts[fine]):
            assert len({cuts[coarse][i] for i in range(n) if cuts[fine][i] == g}) == 1
    broken = dict(h, linkage_method="single")
    with pytest.raises(jsonschema.ValidationError):
        v.validate(broken)


def test_skeleton_json_validates(schema, small_shot):
    s = json.loads((small_shot / "skeleton" / "skeleton.json").read_text())
    v = validator(schema, "skeleton.schema.json")
    v.validate(s)
    # Every level's animation is the .usda's alone.
    assert s["frames"] == 6 and s["levels_of_detail"]
    assert all("animation" not in level for level in [s, *s["levels_of_detail"]])
    assert s["joints"][0]["parent"] == -1 and all(0 <= j["parent"] < i for i, j in enumerate(s["joints"]) if i)
    tips = [j for j in s["joints"] if j["kind"] == "tip"]
    assert tips and all(len(j["ellipses"]) == 6 and j["ellipses"][0][2] >= j["ellipses"][0][3] > 0 for j in tips)
    broken = copy.deepcopy(s)
    broken["joints"][0]["name"] = "a joint"
    with pytest.raises(jsonschema.ValidationError):
        v.validate(broken)


def test_plane_edits_schema_accepts_what_windcap_reads(schema, windcap, small_shot, tmp_path):
    edits = {"format": "windcap-plane-edits", "version": 1, "frame": 2, "edits": [{"joint": "trunk", "angle_deg": 30}]}
    v = validator(schema, "plane-edits.schema.json")
    v.validate(edits)
    path = tmp_path / "edits.json"
    path.write_text(json.dumps(edits))
    windcap("skeleton", small_shot / "track" / "tracks.json", "--hierarchy", small_shot / "cluster" / "hierarchy.json",
            "--out", tmp_path / "edited", "--plane-edits", path, "--depth", "plane")
    with pytest.raises(jsonschema.ValidationError):
        v.validate(dict(edits, edits=[{"joint": "trunk"}]))


def test_levels_of_detail_loops_and_patches_validate(schema, windcap, small_shot, tmp_path):
    s = json.loads((small_shot / "skeleton" / "skeleton.json").read_text())
    v = validator(schema, "skeleton.schema.json")
    lods = s["levels_of_detail"]
    hierarchy = json.loads((small_shot / "cluster" / "hierarchy.json").read_text())
    assert len(lods) == len(hierarchy["cuts"]) - 1 >= 1
    assert [s["variant"], *(l["variant"] for l in lods)] == [f"groups{c['groups']}" for c in hierarchy["cuts"]]
    assert all(l["frames"] == s["frames"] and "levels_of_detail" not in l for l in lods)
    windcap("loop", small_shot / "skeleton" / "skeleton.usda", "--length", 3, "--tolerance", 0, "--blend", 1,
            "--out", tmp_path / "loop.usda")
    looped = json.loads((tmp_path / "loop.json").read_text())
    v.validate(looped)
    assert looped["frames"] == 3 and looped["cycle"]["blend_frames"] == 1
    broken = copy.deepcopy(looped)
    broken["cycle"]["repeats"] = 0
    with pytest.raises(jsonschema.ValidationError):
        v.validate(broken)
    windcap("synth-mesh", "--out", tmp_path / "m", "--triangles", 1000, "--levels", 3)
    windcap("bind", "--skeleton", tmp_path / "loop.usda", "--mesh", tmp_path / "m" / "shrub.glb",
            "--out", tmp_path / "plant.usda")
    windcap("scatter", tmp_path / "plant.usda", "--count", 4, "--area", "2x2", "--out", tmp_path / "patch.usda")
    patch = json.loads((tmp_path / "patch.json").read_text())
    p = validator(schema, "patch.schema.json")
    p.validate(patch)
    assert [b["variant"] for b in patch["lod_bands"]][-1] in {l["variant"] for l in [s, *lods]}
    assert patch["lod_bands"][-1]["up_to_distance"] is None
    broken = copy.deepcopy(patch)
    broken["instances"][0]["time_offset"] = -1
    with pytest.raises(jsonschema.ValidationError):
        p.validate(broken)
