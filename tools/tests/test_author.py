"""Oracle tests of motion authoring: Pixar's own library (PyPI usd-core) evaluates windcap's
loops, retimed skeletons and planted patches, and numpy checks them against the footage's
own animation: the loop's seam moves no more than the clip does, strength scales the sway,
and every instance of a patch plays the plant's pose shifted by its own time offset."""

import json

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel

import gltfcheck
from usdcheck import validate, validate_stage

START = 1001


_ALIVE = []


def skel_query(stage, root_path):
    """UsdSkel's query of the skeleton under `root_path`; the stage and the cache are kept
    alive with it (a query outliving its stage evaluates nothing)."""
    cache = UsdSkel.Cache()
    _ALIVE.append((stage, cache))
    root = UsdSkel.Root(stage.GetPrimAtPath(root_path))
    cache.Populate(root, Usd.TraverseInstanceProxies())
    return cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root_path}/Skeleton")))


def joint_positions(query, time):
    """Every joint's position in skeleton space at `time`, as UsdSkel computes it."""
    return np.array([np.array(m)[3, :3] for m in query.ComputeJointSkelTransforms(Usd.TimeCode(time))])


def local_rotations(query, time):
    """Every joint's local rotation at `time` as unit quaternions [w, x, y, z]."""
    out = []
    for m in query.ComputeJointLocalTransforms(Usd.TimeCode(time)):
        q = Gf.Matrix4d(m).ExtractRotationQuat()
        out.append([q.GetReal(), *q.GetImaginary()])
    return np.array(out)


def angle_between(a, b):
    """The rotation angle between unit quaternions, row by row (through atan2, exact for
    small angles where arccos of a dot product is not)."""
    d = qmul(conj(a), b)
    return 2 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))


def mean_rotation(quats):
    """[frame, joint, 4] -> per joint the normalised sign-aligned mean."""
    aligned = np.where(np.sum(quats * quats[:1], axis=-1, keepdims=True) < 0, -quats, quats)
    m = aligned.sum(axis=0)
    return m / np.linalg.norm(m, axis=-1, keepdims=True)


def qmul(a, b):
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def qpow(q, s):
    """q to the power s: its angle about its own axis scaled by s (q taken with w >= 0)."""
    q = np.where(q[..., :1] < 0, -q, q)
    half = np.arccos(np.clip(q[..., 0], -1, 1))
    sin = np.sin(half)
    axis = np.where(sin[..., None] > 1e-12, q[..., 1:] / np.maximum(sin, 1e-300)[..., None], 0)
    return np.concatenate([np.cos(s * half)[..., None], axis * np.sin(s * half)[..., None]], axis=-1)


def conj(q):
    return q * np.array([1, -1, -1, -1])


@pytest.fixture(scope="module")
def looped(windcap, default_extract, tmp_path_factory):
    out = tmp_path_factory.mktemp("loop")
    windcap("loop", default_extract / "skeleton.usda", "--length", 120, "--blend", 12, "--repeats", 3,
            "--out", out / "loop.usda")
    return out


def test_the_loop_is_valid_usd_and_its_seam_moves_no_more_than_the_clip(default_extract, looped):
    assert validate(looped / "loop.usda") == []
    cycle = json.loads((looped / "loop.json").read_text())
    length = cycle["frames"]
    assert 108 <= length <= 132
    source = skel_query(Usd.Stage.Open(str(default_extract / "skeleton.usda")), "/Plant")
    clip = np.array([joint_positions(source, START + t) for t in range(150)])
    largest_step = np.max(np.linalg.norm(np.diff(clip, axis=0), axis=-1))
    height = clip[..., 1].max()
    stage = Usd.Stage.Open(str(looped / "loop.usda"))
    assert stage.GetEndTimeCode() - stage.GetStartTimeCode() + 1 == 3 * length
    q = skel_query(stage, "/Plant")
    for seam in (length, 2 * length):
        p = [joint_positions(q, START + seam + k) for k in (-2, -1, 0, 1)]
        steps = [np.max(np.linalg.norm(b - a, axis=-1)) for a, b in zip(p, p[1:])]
        print(f"seam at {seam}: steps {steps}, the clip's largest {largest_step:.5f} m")
        assert max(steps) <= largest_step
        # The reported residual is what USD shows: the seam's departure from steady motion.
        residual = np.max(np.linalg.norm(p[2] - (2 * p[1] - p[0]), axis=-1))
        assert residual == pytest.approx(cycle["cycle"]["residual_jump"], abs=2e-6)
    assert cycle["cycle"]["residual_jump"] < 0.01 * height
    # The repeats are the cycle itself, sample for sample.
    for k in (0, 17, length - 1):
        assert np.array_equal(local_rotations(q, START + k), local_rotations(q, START + 2 * length + k))


@pytest.mark.parametrize("strength", [0.0, 0.5, 1.0, 2.0])
def test_strength_scales_each_joints_sway_about_the_rest_pose(windcap, default_extract, tmp_path, strength):
    windcap("retime", default_extract / "skeleton.usda", "--strength", strength, "--out", tmp_path / "r.usda")
    source = skel_query(Usd.Stage.Open(str(default_extract / "skeleton.usda")), "/Plant")
    stage = Usd.Stage.Open(str(tmp_path / "r.usda"))
    retimed = skel_query(stage, "/Plant")
    times = range(START, START + 150)
    before = np.array([local_rotations(source, t) for t in times])
    after = np.array([local_rotations(retimed, t) for t in times])
    if strength == 1.0:
        assert np.array_equal(before, after), "strength 1 is the footage, exactly"
        return
    rest = []
    for m in UsdSkel.Skeleton(stage.GetPrimAtPath("/Plant/Skeleton")).GetRestTransformsAttr().Get():
        r = Gf.Matrix4d(m).ExtractRotationQuat()
        rest.append([r.GetReal(), *r.GetImaginary()])
    rest = np.array(rest)
    # The rest pose is the clip's mean pose.
    assert np.max(angle_between(rest, mean_rotation(before))) < 1e-5
    sway_before = angle_between(before, rest[None])
    sway_after = angle_between(after, rest[None])
    if strength == 0.0:
        assert np.max(sway_after) < 1e-5, "strength 0 holds the rest pose at every frame"
        return
    moving = sway_before.max(axis=0) > 1e-2
    ratio = sway_after.max(axis=0)[moving] / sway_before.max(axis=0)[moving]
    print(f"strength {strength}: excursion ratios {np.round(ratio, 4)}")
    assert np.all(np.abs(ratio / strength - 1) < 0.01)
    # The branch lengths never change: each joint stays as far from its parent.
    order = list(retimed.GetJointOrder())
    parents = [order.index(j.rsplit("/", 1)[0]) if "/" in j else -1 for j in order]

    def lengths(q, t):
        p = joint_positions(q, t)
        return np.array([np.linalg.norm(p[k] - p[parent]) for k, parent in enumerate(parents) if parent >= 0])

    assert np.allclose(lengths(retimed, START + 70), lengths(source, START + 10), rtol=1e-5)


@pytest.fixture(scope="module")
def planted(windcap, looped, tmp_path_factory):
    out = tmp_path_factory.mktemp("patch")
    windcap("synth-mesh", "--out", out / "m", "--triangles", 3000, "--levels", 3)
    windcap("bind", "--skeleton", looped / "loop.usda", "--mesh", out / "m" / "shrub.glb",
            "--out", out / "plant.usda", "--retarget", "capture", "--rigid-parts")
    return out


def instance_roots(stage):
    return [p for p in stage.GetDefaultPrim().GetChildren() if p.IsA(UsdSkel.Root)]


def test_a_patch_is_valid_keeps_its_spacing_and_offsets_each_plants_time(windcap, planted):
    windcap("scatter", planted / "plant.usda", "--count", 12, "--area", "4x4", "--seed", 5,
            "--strength-jitter", 0, "--out", planted / "a" / "patch.usda")
    path = planted / "a" / "patch.usda"
    stage = Usd.Stage.Open(str(path))
    assert validate_stage(stage) == []
    plan = json.loads(path.with_suffix(".json").read_text())
    roots = instance_roots(stage)
    assert len(roots) == 12 and len(plan["instances"]) == 12
    cache = UsdGeom.XformCache()
    places = np.array([cache.GetLocalToWorldTransform(r).ExtractTranslation() for r in roots])
    gaps = np.linalg.norm(places[:, None, [0, 2]] - places[None, :, [0, 2]], axis=-1) + np.eye(12) * 1e9
    print(f"closest pair {gaps.min():.3f} m, spacing {plan['spacing']:.3f} m")
    assert gaps.min() >= plan["spacing"] - 1e-9
    assert np.all(np.abs(places[:, [0, 2]]) <= 2.0) and np.all(places[:, 1] == 0)
    # Each instance plays the plant (in its own level of detail) shifted by its own offset.
    plant = Usd.Stage.Open(str(planted / "plant.usda"))
    by_name = {i["name"]: i for i in plan["instances"]}
    checked = set()
    for r in roots:
        i = by_name[r.GetName()]
        plant.GetDefaultPrim().GetVariantSet("lod").SetVariantSelection(i["lod"])
        source = skel_query(plant, "/PlantAnim")
        q = skel_query(stage, str(r.GetPath()))
        assert list(q.GetJointOrder()) == list(source.GetJointOrder())
        for t in (0, 31, plan["frames"] - 1):
            a = local_rotations(q, START + t)
            assert np.array_equal(a, local_rotations(source, START + t + i["time_offset"])), (r.GetName(), t)
        checked.add(i["time_offset"])
    assert len(checked) > 3, "the offsets vary"
    # Nearer plants never get a coarser level of detail than farther ones.
    joints = {v: len(skel_query(stage, str(r.GetPath())).GetJointOrder()) for r in roots
              for v in [by_name[r.GetName()]["lod"]]}
    order = sorted(plan["instances"], key=lambda i: i["camera_distance"])
    counts = [joints[i["lod"]] for i in order]
    assert counts == sorted(counts, reverse=True) and len(set(counts)) > 1


def test_instances_with_their_own_strength_sway_as_numpy_scales_the_plant(windcap, planted):
    path = planted / "b" / "patch.usda"
    windcap("scatter", planted / "plant.usda", "--count", 6, "--area", "3x3", "--seed", 9, "--out", path)
    stage = Usd.Stage.Open(str(path))
    assert validate_stage(stage) == []
    plan = json.loads(path.with_suffix(".json").read_text())
    plant = Usd.Stage.Open(str(planted / "plant.usda"))
    cycle = plan["frames"]
    assert sum(i["strength"] != 1.0 for i in plan["instances"]) >= 2
    for r, i in zip(instance_roots(stage), plan["instances"]):
        plant.GetDefaultPrim().GetVariantSet("lod").SetVariantSelection(i["lod"])
        source = skel_query(plant, "/PlantAnim")
        clip = np.array([local_rotations(source, START + t) for t in range(cycle)])
        rest = mean_rotation(clip)
        q = skel_query(stage, str(r.GetPath()))
        for t in (0, 13, cycle - 1):
            want = qmul(qpow(qmul(clip[(t + i["time_offset"]) % cycle], conj(rest)), i["strength"]), rest)
            assert np.max(angle_between(local_rotations(q, START + t), want)) < 2e-5, (r.GetName(), t)


def test_the_same_seed_gives_the_same_patch(windcap, planted):
    # Each run writes one path (the patch records its command line) and is moved aside.
    for name, seed in (("c1", 3), ("c2", 3), ("c3", 4)):
        windcap("scatter", planted / "plant.usda", "--count", 8, "--area", "3x3", "--seed", seed,
                "--out", planted / "c" / "patch.usda")
        (planted / "c").rename(planted / name)
    read = lambda name: (planted / name / "patch.usda").read_bytes()
    assert read("c1") == read("c2")
    assert read("c1") != read("c3")


def test_a_looped_gltf_is_valid_and_closes_on_its_first_pose(windcap, looped, planted):
    from test_bind import read_glb

    glb = planted / "loop.glb"
    windcap("bind", "--skeleton", looped / "loop.usda", "--mesh", planted / "m" / "shrub.glb",
            "--out", planted / "loop_bound.usda", "--gltf", glb)
    assert gltfcheck.issues(glb) == []
    doc, accessor = read_glb(glb)
    length = json.loads((looped / "loop.json").read_text())["frames"]
    fps = json.loads((looped / "loop.json").read_text())["fps"]
    for sampler in doc["animations"][0]["samplers"]:
        times, values = accessor(sampler["input"])[:, 0], accessor(sampler["output"])
        # One key a frame over the cycle and one more, a frame after the last: the first pose.
        assert len(times) == length + 1 and times[-1] == pytest.approx(length / fps)
        assert np.array_equal(values[-1], values[0])


def test_a_thousand_plant_patch_is_instanced_small_and_composes_every_plant(windcap, planted, tmp_path):
    """Plants are instanceable references to a few shared prototypes: the patch's own layer stays
    small, and Pixar's library composes every instance's meshes (as instance proxies)."""
    path = tmp_path / "big" / "patch.usda"
    windcap("scatter", planted / "plant.usda", "--count", 1000, "--area", "60x60", "--out", path)
    size = path.stat().st_size
    stage = Usd.Stage.Open(str(path))
    assert validate_stage(stage) == []
    roots = [p for p in stage.GetDefaultPrim().GetChildren() if p.IsInstance()]
    prototypes = stage.GetPrototypes()
    meshes = {}
    for prim in Usd.PrimRange(stage.GetDefaultPrim(), Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Mesh):
            name = prim.GetPath().pathString.split("/")[2]
            meshes[name] = meshes.get(name, 0) + 1
    plant = Usd.Stage.Open(str(planted / "plant.usda"))
    plant_meshes = len([p for p in plant.Traverse() if p.IsA(UsdGeom.Mesh)])
    print(f"1,000 plants: {size / 1e6:.2f} MB, {len(prototypes)} USD prototypes, "
          f"{sum(meshes.values())} meshes composed")
    assert size <= 5e6
    assert len(roots) == 1000 and 1 < len(prototypes) <= 100
    assert len(meshes) == 1000 and set(meshes.values()) == {plant_meshes}
