"""Oracle tests: Pixar's own library (PyPI usd-core) reads windcap's skeleton.usda, finds no
validation errors, and evaluates it as windcap does (skeleton.json's levels of detail)."""

import json

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

from usdcheck import validate

PLANT_HEIGHT = 0.5  # metres, windcap's default --plant-height
TOLERANCE = 1e-5 * PLANT_HEIGHT


@pytest.fixture(scope="module")
def asset(default_extract):
    stage = Usd.Stage.Open(str(default_extract / "skeleton.usda"))
    skeleton = json.loads((default_extract / "skeleton.json").read_text())
    hierarchy = json.loads((default_extract / "hierarchy.json").read_text())
    return stage, skeleton, hierarchy


def quat_matrix(wxyz):
    """The 3x3 matrix of rotating column vectors by quaternion [w, x, y, z]."""
    w, x, y, z = wxyz
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def affine(trs):
    """4x4 column-vector matrix of a skeleton.json transform."""
    m = np.eye(4)
    m[:3, :3] = quat_matrix(trs["rotation"])
    m[:3, 3] = trs["translation"]
    return m


def usd_matrices(gf_matrices):
    """Gf matrices (row-vector convention) as column-vector numpy 4x4s."""
    return [np.array(m).T for m in gf_matrices]


def world_transforms(query, t):
    """UsdSkel's world transforms of every joint at clip frame `t`."""
    return usd_matrices(query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(1001 + t))))


def skel_query(stage):
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache.Populate(root, Usd.TraverseInstanceProxies())
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root.GetPath()}/Skeleton"))
    return cache, cache.GetSkelQuery(skeleton)


def test_usd_validators_report_no_errors(default_extract):
    assert validate(default_extract / "skeleton.usda") == []


def test_stage_is_a_component_asset_with_the_clips_timing(asset):
    stage, skeleton, hierarchy = asset
    root = stage.GetDefaultPrim()
    assert root.GetName() == "Plant" and root.GetTypeName() == "SkelRoot"
    assert Usd.ModelAPI(root).GetKind() == "component"
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetStartTimeCode() == 1001 == skeleton["start_time_code"]
    assert stage.GetEndTimeCode() == 1001 + skeleton["frames"] - 1
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == skeleton["fps"] == 25
    lod = root.GetVariantSets().GetVariantSet("lod")
    assert sorted(lod.GetVariantNames()) == sorted(f"groups{c['groups']}" for c in hierarchy["cuts"])
    assert lod.GetVariantSelection() == f"groups{hierarchy['cuts'][0]['groups']}"


def test_every_level_of_detail_has_its_groups(asset):
    stage, _, hierarchy = asset
    lod = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("lod")
    for cut in hierarchy["cuts"]:
        lod.SetVariantSelection(f"groups{cut['groups']}")
        _, query = skel_query(stage)
        joints = list(query.GetJointOrder())
        assert sum(j.endswith("_tip") for j in joints) == cut["groups"]
        assert len(joints) == 3 * cut["groups"] - 1
        replica = stage.GetPrimAtPath("/Plant/Replica")
        assert len(replica.GetChildren()) == cut["groups"]
    lod.SetVariantSelection(f"groups{hierarchy['cuts'][0]['groups']}")


def test_skeleton_json_holds_what_usd_does_not_and_no_second_copy_of_the_animation(asset):
    """Every level's joints as the .usda's lod variant names them, and no animation: the .usda
    holds it (tools/tests/test_skeleton_from_usd.py reads each level back through windcap)."""
    stage, skeleton, hierarchy = asset
    assert skeleton["version"] == 2
    lod = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("lod")
    levels = [skeleton, *skeleton["levels_of_detail"]]
    assert len(levels) == len(hierarchy["cuts"])
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        for level in levels:
            assert "animation" not in level
            lod.SetVariantSelection(level["variant"])
            _, query = skel_query(stage)
            assert list(query.GetJointOrder()) == [j["name"] for j in level["joints"]]
        lod.ClearVariantSelection()


def test_branches_keep_their_length_in_usd(asset):
    stage, skeleton, _ = asset
    _, query = skel_query(stage)
    joints = skeleton["joints"]
    worst = 0.0
    for t in range(skeleton["frames"]):
        world = world_transforms(query, t)
        for child, j in enumerate(joints):
            if j["parent"] < 0:
                continue
            parent = joints[j["parent"]]
            d = np.linalg.norm(world[child][:3, 3] - world[j["parent"]][:3, 3])
            worst = max(worst, abs(d - parent["length"]) / parent["length"])
    print(f"largest relative change of a branch length over the clip: {worst:.2e}")
    assert worst <= 1e-6


def test_replica_skinned_by_usdskel_equals_windcaps(asset):
    stage, skeleton, _ = asset
    cache, query = skel_query(stage)
    bind = [affine(b) for b in skeleton["bind_transforms"]]
    names = [j["name"] for j in skeleton["joints"]]
    replica = stage.GetPrimAtPath("/Plant/Replica").GetChildren()
    assert replica
    worst = 0.0
    for prim in replica:
        skinning = cache.GetSkinningQuery(prim)
        assert skinning.IsRigidlyDeformed()
        indices, _ = skinning.ComputeJointInfluences()
        joint = int(indices[0])
        assert names[joint].endswith("_tip")
        rest_points = np.array(UsdGeom.Points(prim).GetPointsAttr().Get(), dtype=np.float64)
        for t in range(0, skeleton["frames"], 7):
            time = Usd.TimeCode(1001 + t)
            xforms = query.ComputeSkinningTransforms(time)
            points = UsdGeom.Points(prim).GetPointsAttr().Get()
            ok = skinning.ComputeSkinnedPoints(xforms, points, time)
            assert ok
            theirs = np.array(points, dtype=np.float64)
            m = world_transforms(query, t)[joint] @ np.linalg.inv(bind[joint])
            ours = rest_points @ m[:3, :3].T + m[:3, 3]
            worst = max(worst, np.abs(ours - theirs).max())
    print(f"largest difference between UsdSkel's and windcap's skinned replica points: {worst:.2e}")
    assert worst <= TOLERANCE


def test_joint_names_are_identifiers(asset):
    stage, skeleton, _ = asset
    for j in skeleton["joints"]:
        for part in j["name"].split("/"):
            assert part.isidentifier() and part.isascii()
    _, query = skel_query(stage)
    assert query.GetTopology().Validate()[0]
