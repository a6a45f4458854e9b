"""A skeleton asset is its USD: `windcap bind`, `loop` and `scatter` work from a skeleton.usda
alone (no skeleton.json beside it), and a skeleton whose joint rotations were edited with
usd-core binds with the edits, with or without the .json beside it."""

import json
import shutil

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdSkel, Vt


def animation(stage_path, variant=None):
    """The bound plant's (or skeleton's) joints and local rotations at every time code, as
    UsdSkel's query composes them (with its `lod` variant `variant` selected, if given)."""
    stage = Usd.Stage.Open(str(stage_path))
    if variant is not None:
        # In the stage's own session layer: the file's layer, which every stage opening it in
        # this process shares, stays as it is.
        with Usd.EditContext(stage, stage.GetSessionLayer()):
            stage.GetDefaultPrim().GetVariantSets().GetVariantSet("lod").SetVariantSelection(variant)
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.TraverseInstanceProxies())
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root.GetPath()}/Skeleton"))
    query = cache.GetSkelQuery(skel)
    times = range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)
    local = [np.array(query.ComputeJointLocalTransforms(Usd.TimeCode(t))) for t in times]
    return list(query.GetJointOrder()), np.array(local)


@pytest.fixture(scope="module")
def assets(windcap, default_extract, tmp_path_factory):
    out = tmp_path_factory.mktemp("from_usd")
    windcap("synth-mesh", "--out", out / "mesh", "--triangles", 4000, "--levels", 2)
    alone = out / "alone"
    alone.mkdir()
    shutil.copy(default_extract / "skeleton.usda", alone / "skeleton.usda")
    # Edited with Pixar's library: the first branch under the trunk turned 20 degrees more about
    # its local X at every frame, in a copy of the asset beside a copy of its .json.
    edited = out / "edited"
    edited.mkdir()
    shutil.copy(default_extract / "skeleton.json", edited / "skeleton.json")
    # The copy is edited, not the source: the library keeps every layer it opened.
    shutil.copy(default_extract / "skeleton.usda", edited / "skeleton.usda")
    stage = Usd.Stage.Open(str(edited / "skeleton.usda"))
    anim = UsdSkel.Animation(stage.GetPrimAtPath(f"{stage.GetDefaultPrim().GetPath()}/Skeleton/Animation"))
    joints = list(anim.GetJointsAttr().Get())
    branch = next(i for i, j in enumerate(joints) if j.count("/") == 1)
    turn = Gf.Quatf(Gf.Rotation(Gf.Vec3d(1, 0, 0), 20).GetQuat())
    rotations = anim.GetRotationsAttr()
    for t in rotations.GetTimeSamples():
        r = list(rotations.Get(t))
        r[branch] = r[branch] * turn
        rotations.Set(Vt.QuatfArray(r), t)
    stage.GetRootLayer().Save()
    edited_alone = out / "edited_alone"
    edited_alone.mkdir()
    shutil.copy(edited / "skeleton.usda", edited_alone / "skeleton.usda")
    return {"out": out, "mesh": out / "mesh" / "shrub.glb", "source": default_extract / "skeleton.usda",
            "alone": alone / "skeleton.usda", "edited": edited / "skeleton.usda",
            "edited_alone": edited_alone / "skeleton.usda", "branch": joints[branch]}


def bind(windcap, assets, skeleton, name):
    """Bound to the skeleton asset itself (`--retarget capture`), whose joints the plant then has."""
    out = assets["out"] / name / "plant.usda"
    windcap("bind", "--skeleton", skeleton, "--mesh", assets["mesh"], "--out", out, "--retarget", "capture")
    return out


def test_bind_loop_and_scatter_work_from_a_skeleton_usda_alone(windcap, assets):
    joints, source = animation(assets["source"])
    out = assets["out"]
    plant = bind(windcap, assets, assets["alone"], "b_alone")
    bound_joints, bound = animation(plant)
    assert bound_joints == joints
    # The fit scales translations; the rotations are the skeleton's.
    np.testing.assert_allclose(bound[:, 1:, :3, :3], source[:, 1:, :3, :3], atol=1e-6)
    windcap("loop", assets["alone"], "--length", 40, "--out", out / "l" / "loop.usda")
    # windcap loop's default: the cycle twice, back to back.
    assert json.loads((out / "l" / "loop.json").read_text())["cycle"]["repeats"] == 2
    (out / "l" / "loop.json").unlink()
    windcap("bind", "--skeleton", out / "l" / "loop.usda", "--mesh", assets["mesh"], "--out", out / "l" / "plant.usda")
    windcap("scatter", out / "l" / "plant.usda", "--count", 3, "--area", "2x2", "--out", out / "p" / "patch.usda")
    patch = Usd.Stage.Open(str(out / "p" / "patch.usda"))
    assert len(patch.GetDefaultPrim().GetChildren()) == 3


@pytest.mark.parametrize("which", ["edited", "edited_alone"])
def test_a_skeleton_edited_with_usd_core_binds_with_the_edits(windcap, assets, which):
    joints, edited = animation(assets[which])
    _, source = animation(assets["source"])
    branch = joints.index(assets["branch"])
    changed = np.abs(edited[:, branch, :3, :3] - source[:, branch, :3, :3]).max()
    assert changed > 0.1, "the edit turned the branch"
    plant = bind(windcap, assets, assets[which], f"b_{which}")
    bound_joints, bound = animation(plant)
    assert bound_joints == joints
    # To single precision: USD holds the rotations as quatf.
    np.testing.assert_allclose(bound[:, :, :3, :3], edited[:, :, :3, :3], atol=2e-5)


def test_every_level_of_detail_is_read_from_its_usd_variant(windcap, assets):
    """skeleton.json holds no animation: bound to the asset itself (its joints then the plant's),
    each lod variant of the bound plant turns its joints as the same variant of the asset does,
    so windcap read every level from its variant."""
    plant = bind(windcap, assets, assets["source"], "b_levels")
    stage = Usd.Stage.Open(str(assets["source"]))
    names = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("lod").GetVariantNames()
    assert len(names) >= 3
    for name in names:
        joints, source = animation(assets["source"], name)
        bound_joints, bound = animation(plant, name)
        assert bound_joints == joints, name
        # The fit scales translations; the rotations are the skeleton's (single precision).
        np.testing.assert_allclose(bound[:, 1:, :3, :3], source[:, 1:, :3, :3], atol=2e-6, err_msg=name)
