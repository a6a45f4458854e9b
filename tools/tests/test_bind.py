"""Oracle tests of `windcap bind`: Pixar's library (usd-core) validates the bound plant and skins
it as windcap does, for a mesh from each importer; the Khronos validator accepts the glTF, whose
animation, evaluated here by glTF's own rules, equals the USD result."""

import json
import pathlib
import struct

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdSkel, UsdUtils

import gltfcheck
from usdcheck import validate
from wholeness_truth import usd_skinned_world


def test_the_target_mesh_validates(bound):
    assert validate(bound / "mesh" / "shrub.usda") == []

ROOT = pathlib.Path(__file__).resolve().parents[2]
FRAMES = [0, 60, 120]


@pytest.fixture(scope="module")
def bound(windcap, default_extract, tmp_path_factory):
    out = tmp_path_factory.mktemp("bind")
    windcap("synth-mesh", "--out", out / "mesh")
    # The binary and packaged forms, as Pixar's library writes them.
    assert Sdf.Layer.FindOrOpen(str(out / "mesh" / "shrub.usda")).Export(str(out / "mesh" / "shrub.usdc"))
    assert UsdUtils.CreateNewUsdzPackage(str(out / "mesh" / "shrub.usdc"), str(out / "mesh" / "shrub.usdz"))
    skeleton = default_extract / "skeleton.usda"
    frames = ",".join(map(str, FRAMES))
    runs = {
        "glb": ["--mesh", out / "mesh" / "shrub.glb", "--retarget", "capture", "--rigid-parts",
                "--gltf", out / "glb" / "plant_anim.glb"],
        "structure": ["--mesh", out / "mesh" / "shrub.glb", "--gltf", out / "structure" / "plant_anim.glb"],
        "obj": ["--mesh", out / "mesh" / "shrub.obj", "--smooth", "1"],
        "ply": ["--mesh", out / "mesh" / "shrub.ply", "--flatten", "--fit", "bbox"],
        "usda": ["--mesh", out / "mesh" / "shrub.usda", "--max-influences", "6"],
        "usdc": ["--mesh", out / "mesh" / "shrub.usdc"],
        "usdz": ["--mesh", out / "mesh" / "shrub.usdz"],
        "matrix": ["--mesh", out / "mesh" / "shrub.glb", "--retarget", "capture",
                   "--skeleton-transform", "2,0,0,0,0,2,0,0,0,0,2,0,0.1,-0.2,0.3,1"],
    }
    for name, args in runs.items():
        windcap("bind", "--skeleton", skeleton, "--out", out / name / "plant_anim.usda", "--bake-frames", frames, *args)
    return out


def test_fits_are_baked_into_the_joints(bound, default_extract):
    """The fit moves the joints themselves: the Skeleton prim and every mesh's geomBindTransform
    stay the identity, so any UsdSkel client reads one placement."""
    source = Usd.Stage.Open(str(default_extract / "skeleton.usda"))
    source_bind = np.array(UsdSkel.Skeleton(source.GetPrimAtPath(f"{source.GetDefaultPrim().GetPath()}/Skeleton"))
                           .GetBindTransformsAttr().Get())

    def placed(name):
        stage = Usd.Stage.Open(str(bound / name / "plant_anim.usda"))
        skel = stage.GetPrimAtPath("/PlantAnim/Skeleton")
        np.testing.assert_array_equal(UsdGeom.Xformable(skel).ComputeLocalToWorldTransform(Usd.TimeCode(1001)),
                                      np.eye(4))
        for prim in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren():
            np.testing.assert_array_equal(UsdSkel.BindingAPI(prim).GetGeomBindTransformAttr().Get(), np.eye(4))
        recorded = np.array(stage.GetDefaultPrim().GetCustomDataByKey("windcapPlacement"))
        return stage, np.array(UsdSkel.Skeleton(skel).GetBindTransformsAttr().Get()), recorded

    _, bind, recorded = placed("matrix")
    fit = np.array([[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0.1, -0.2, 0.3, 1]])
    np.testing.assert_allclose(recorded, fit, atol=1e-12)
    # Rotations as before, translations moved by the fit, no scale in any joint.
    np.testing.assert_allclose(bind[:, :3, :3], source_bind[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(bind[:, 3, :3], 2 * source_bind[:, 3, :3] + fit[3, :3], atol=1e-9)
    # --fit height: a uniform scale, the skeleton's base (the root joint) on the mesh's lowest centre.
    stage, bind, h = placed("glb")
    assert abs(h[0, 0] - h[1, 1]) < 1e-12 and abs(h[1, 1] - h[2, 2]) < 1e-12 and h[0, 0] > 0
    points = np.vstack([np.array(UsdGeom.Mesh(p).GetPointsAttr().Get())
                        for p in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren()])
    lo, hi = points.min(axis=0), points.max(axis=0)
    np.testing.assert_allclose(bind[0, 3, :3], [(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2], atol=1e-6)


def test_extents_hint_holds_the_plant_over_the_whole_clip(bound):
    stage = Usd.Stage.Open(str(bound / "glb" / "plant_anim.usda"))
    lo, hi = np.array(UsdGeom.ModelAPI(stage.GetDefaultPrim()).GetExtentsHintAttr().Get())
    reach_lo, reach_hi = np.full(3, np.inf), np.full(3, -np.inf)
    # Over every level of detail: the hint is the SkelRoot's, outside the variants.
    lod = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("lod")
    for variant in lod.GetVariantNames():
        lod.SetVariantSelection(variant)
        for t in range(0, int(stage.GetEndTimeCode() - stage.GetStartTimeCode()) + 1, 2):
            points = np.vstack(usd_skinned_world(stage, t)[0])
            reach_lo, reach_hi = np.minimum(reach_lo, points.min(0)), np.maximum(reach_hi, points.max(0))
    size = (reach_hi - reach_lo).max()
    print(f"extentsHint {lo} {hi}; UsdSkel's skinned points reach {reach_lo} {reach_hi}")
    assert (lo <= reach_lo + 1e-6).all() and (hi >= reach_hi - 1e-6).all()
    # A plant this size is skinned at every frame for its hint: tight (every other frame is
    # sampled here).
    assert (reach_lo - lo).max() < 0.02 * size and (hi - reach_hi).max() < 0.02 * size
    # As the source GLB's materials say: leaf cards from both sides, the closed bark not.
    sides = {p.GetName(): UsdGeom.Mesh(p).GetDoubleSidedAttr().Get()
             for p in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren()}
    assert sides == {"bark": False, "leaves": True}


def test_an_alpha_cut_card_keeps_its_cut_out_in_usd(windcap, default_extract, tmp_path):
    """An OBJ leaf card whose MTL cuts it out with an opacity map (map_d): usd-core reads the
    opacity connection, the threshold and doubleSided back from the bound plant."""
    import cv2

    alpha = np.zeros((16, 16), np.uint8)
    cv2.circle(alpha, (8, 8), 6, 255, -1)
    cv2.imwrite(str(tmp_path / "leaf_alpha.png"), alpha)
    (tmp_path / "card.mtl").write_text("newmtl leaf\nKd 0.2 0.5 0.1\nmap_d leaf_alpha.png\n")
    (tmp_path / "card.obj").write_text(
        "mtllib card.mtl\no card\nv -0.1 0 0\nv 0.1 0 0\nv 0.1 0.3 0\nv -0.1 0.3 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl leaf\nf 1/1 2/2 3/3 4/4\n")
    out = tmp_path / "bound" / "card.usda"
    windcap("bind", "--skeleton", default_extract / "skeleton.usda", "--mesh", tmp_path / "card.obj", "--out", out)
    assert validate(out) == []
    stage = Usd.Stage.Open(str(out))
    mesh = next(p for p in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren())
    assert UsdGeom.Mesh(mesh).GetDoubleSidedAttr().Get() is True
    material, _ = UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial()
    surface = material.ComputeSurfaceSource()[0]
    threshold = surface.GetInput("opacityThreshold").Get()
    source, output, _ = surface.GetInput("opacity").GetConnectedSource()
    texture = UsdShade.Shader(source.GetPrim())
    print(f"opacity <- {source.GetPath()}.{output}, threshold {threshold}, file {texture.GetInput('file').Get()}")
    assert abs(threshold - 0.5) < 1e-6 and output == "r"
    assert texture.GetIdAttr().Get() == "UsdUVTexture"
    # The map, from outside the plant's folder, is copied beside it and referred to there.
    resolved = pathlib.Path(texture.GetInput("file").Get().resolvedPath)
    assert resolved.parent == (out.parent / "card_textures").resolve()
    assert resolved.read_bytes() == (tmp_path / "leaf_alpha.png").read_bytes()


@pytest.mark.parametrize("name", ["glb", "obj", "usdz"])
def test_the_shrubs_textures_reach_the_bound_plant(bound, name):
    """The target shrub's textured bark (with its normal map) and alpha-cut leaf cards, read from
    a GLB (images embedded), an OBJ (files beside it) or a USDZ (files in the package): usd-core
    finds every texture inside the bound plant's folder, the leaves' opacity from the colour
    texture's alpha with a threshold of one half, the bark's normal map as a tangent-space
    normal (scale 2, bias -1), and doubleSided leaves."""
    import cv2

    out = bound / name / "plant_anim.usda"
    stage = Usd.Stage.Open(str(out))
    found = {}
    for mesh in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren():
        material, _ = UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial()
        surface = material.ComputeSurfaceSource()[0]
        colour, _, _ = surface.GetInput("diffuseColor").GetConnectedSource()
        file = pathlib.Path(UsdShade.Shader(colour.GetPrim()).GetInput("file").Get().resolvedPath)
        assert file.is_file() and out.parent.resolve() in file.parents, file
        found[mesh.GetName()] = (surface, file, UsdGeom.Mesh(mesh).GetDoubleSidedAttr().Get())
    leaf, leaf_file, leaf_sides = found["leaves"]
    source, output, _ = leaf.GetInput("opacity").GetConnectedSource()
    assert output == "a" and source.GetPrim().GetName() == "Texture" and leaf_sides is True
    assert abs(leaf.GetInput("opacityThreshold").Get() - 0.5) < 1e-6
    rgba = cv2.imread(str(leaf_file), cv2.IMREAD_UNCHANGED)
    assert rgba.shape[2] == 4 and (rgba[..., 3] == 0).any() and (rgba[..., 3] == 255).any()
    bark, _, _ = found["bark"]
    source, output, _ = bark.GetInput("normal").GetConnectedSource()
    normal = UsdShade.Shader(source.GetPrim())
    assert output == "rgb" and tuple(normal.GetInput("scale").Get()) == (2, 2, 2, 1)
    assert tuple(normal.GetInput("bias").Get()) == (-1, -1, -1, 0)
    assert normal.GetInput("sourceColorSpace").Get() == "raw"
    assert pathlib.Path(normal.GetInput("file").Get().resolvedPath).is_file()


def read_ply_points(path):
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    n = int(next(line for line in header if line.startswith("element vertex")).split()[2])
    width = sum(1 for line in header if line.startswith("property float"))
    return np.frombuffer(data[end:end + 4 * n * width], dtype="<f4").reshape(n, width)[:, :3].astype(np.float64)


@pytest.mark.parametrize("name", ["glb", "structure", "obj", "ply", "usda", "usdc", "usdz"])
def test_bound_plant_validates(bound, name):
    assert validate(bound / name / "plant_anim.usda") == []


@pytest.mark.parametrize("name", ["glb", "structure", "obj", "ply", "usda", "usdc", "usdz"])
def test_usdskel_skins_like_windcap(bound, name):
    stage = Usd.Stage.Open(str(bound / name / "plant_anim.usda"))
    worst, size = 0.0, 0.0
    for t in FRAMES:
        ours = read_ply_points(bound / name / f"skinned.{t:04d}.ply")
        theirs, _ = usd_skinned_world(stage, t)
        theirs = np.vstack(theirs)
        size = max(size, np.ptp(theirs, axis=0).max())
        worst = max(worst, np.abs(ours - theirs).max())
    print(f"{name}: largest difference between UsdSkel's and windcap's skinned points {worst:.2e} (mesh size {size:.2f})")
    assert worst <= 1e-5 * size


@pytest.mark.parametrize("name", ["glb", "obj", "ply", "usda", "usdc", "usdz"])
def test_weights_are_a_partition_of_one(bound, name):
    stage = Usd.Stage.Open(str(bound / name / "plant_anim.usda"))
    for prim in stage.GetPrimAtPath("/PlantAnim/Geom").GetChildren():
        binding = UsdSkel.BindingAPI(prim)
        w = np.array(binding.GetJointWeightsPrimvar().Get(), dtype=np.float64)
        k = binding.GetJointWeightsPrimvar().GetElementSize()
        assert binding.GetJointWeightsPrimvar().GetInterpolation() == "vertex"
        w = w.reshape(-1, k)
        assert np.isfinite(w).all() and (w >= 0).all()
        assert np.abs(w.sum(axis=1) - 1).max() <= 1e-6
        material = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
        if name == "ply":
            assert not material, "PLY carries no material"
        else:
            assert material.ComputeSurfaceSource()[0].GetIdAttr().Get() == "UsdPreviewSurface"


def test_rigid_parts_keep_every_leaf_card_rigid(bound):
    stage = Usd.Stage.Open(str(bound / "glb" / "plant_anim.usda"))
    rest, meshes = usd_skinned_world(stage, 0)
    names = [m.GetName() for m in meshes]
    leaves = names.index("leaves")
    indices = np.array(UsdGeom.Mesh(meshes[leaves]).GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    edges = np.unique(np.sort(np.r_[indices[:, [0, 1]], indices[:, [1, 2]], indices[:, [2, 0]]], axis=1), axis=0)
    length = lambda p: np.linalg.norm(p[edges[:, 0]] - p[edges[:, 1]], axis=1)  # noqa: E731
    base = length(rest[leaves])
    worst = 0.0
    for t in FRAMES[1:]:
        moved, _ = usd_skinned_world(stage, t)
        worst = max(worst, (np.abs(length(moved[leaves]) - base) / base).max())
    print(f"{len(indices) // 2} leaf cards: largest relative change of an edge {worst:.2e}")
    assert worst <= 1e-5


def read_glb(path):
    data = path.read_bytes()
    assert data[:4] == b"glTF"
    (json_len,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20:20 + json_len])
    (bin_len,) = struct.unpack_from("<I", data, 20 + json_len)
    blob = data[28 + json_len:28 + json_len + bin_len]
    sizes = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
    types = {5126: "<f4", 5123: "<u2", 5125: "<u4"}

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        n, width = a["count"], sizes[a["type"]]
        arr = np.frombuffer(blob, dtype=types[a["componentType"]], count=n * width,
                            offset=v.get("byteOffset", 0) + a.get("byteOffset", 0))
        return arr.reshape(n, width).astype(np.float64)

    return doc, accessor


def quat(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def test_gltf_is_valid_and_animates_like_usd(bound):
    glb = bound / "glb" / "plant_anim.glb"
    assert gltfcheck.issues(glb, bound / "structure" / "plant_anim.glb") == []
    doc, accessor = read_glb(glb)
    nodes = doc["nodes"]
    anim = doc["animations"][0]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    skin = doc["skins"][0]
    ibm = accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major
    stage = Usd.Stage.Open(str(bound / "glb" / "plant_anim.usda"))
    worst = 0.0
    for t in FRAMES:
        trs = {i: [np.array(n.get("translation", [0, 0, 0])), np.array(n.get("rotation", [0, 0, 0, 1])),
                   np.array(n.get("scale", [1, 1, 1]))] for i, n in enumerate(nodes)}
        for ch in anim["channels"]:
            sampler = anim["samplers"][ch["sampler"]]
            value = accessor(sampler["output"])[t]
            trs[ch["target"]["node"]][{"translation": 0, "rotation": 1, "scale": 2}[ch["target"]["path"]]] = value

        def local(i):
            m = np.eye(4)
            m[:3, :3] = quat(trs[i][1]) * trs[i][2]
            m[:3, 3] = trs[i][0]
            return m

        def world(i):
            return world(parent[i]) @ local(i) if i in parent else local(i)

        joints = [world(j) @ ibm[k] for k, j in enumerate(skin["joints"])]
        theirs, _ = usd_skinned_world(stage, t)
        for mesh, usd_points in zip(doc["meshes"], theirs):
            attrs = mesh["primitives"][0]["attributes"]
            p = np.c_[accessor(attrs["POSITION"]), np.ones(len(usd_points))]
            j = accessor(attrs["JOINTS_0"]).astype(int)
            w = accessor(attrs["WEIGHTS_0"])
            skinned = sum(w[:, k:k + 1] * np.einsum("nij,nj->ni", np.array(joints)[j[:, k]], p) for k in range(4))
            worst = max(worst, np.abs(skinned[:, :3] - usd_points).max())
    print(f"largest difference between the glTF's animation and UsdSkel's: {worst:.2e}")
    assert worst <= 1e-5


def test_a_point_instanced_plant_binds_rigidly_animates_and_renders(windcap, default_extract, tmp_path):
    """`synth-mesh --instanced-leaves` writes the leaves as a UsdGeomPointInstancer of three card
    prototypes. usd-core's own instance transforms, applied to the prototypes, put the cards
    where windcap's bound plant has them; each instance is bound wholly to one joint, so UsdSkel
    moves it rigidly; and the plant renders."""
    windcap("synth-mesh", "--out", tmp_path / "mesh", "--triangles", 6000, "--instanced-leaves")
    source = Usd.Stage.Open(str(tmp_path / "mesh" / "shrub.usda"))
    assert validate(tmp_path / "mesh" / "shrub.usda") == []
    instancer = UsdGeom.PointInstancer(source.GetPrimAtPath("/Shrub/leaves"))
    transforms = instancer.ComputeInstanceTransformsAtTime(Usd.TimeCode.Default(), Usd.TimeCode.Default())
    protos = instancer.GetPrototypesRel().GetTargets()
    indices = np.array(instancer.GetProtoIndicesAttr().Get())
    out = tmp_path / "bound" / "plant.usda"
    windcap("bind", "--skeleton", default_extract / "skeleton.usda", "--mesh", tmp_path / "mesh" / "shrub.usda",
            "--fit", "none", "--out", out)
    assert validate(out) == []
    stage = Usd.Stage.Open(str(out))
    worst = 0.0
    for k, proto in enumerate(protos):
        local = np.array(UsdGeom.Mesh(source.GetPrimAtPath(proto)).GetPointsAttr().Get(), dtype=np.float64)
        expected = [np.c_[local, np.ones(len(local))] @ np.array(transforms[int(i)])
                    for i in np.nonzero(indices == k)[0]]
        expected = np.vstack(expected)[:, :3]
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(f"/PlantAnim/Geom/leaves_{proto.name}"))
        ours = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
        assert ours.shape == expected.shape
        worst = max(worst, np.abs(ours - expected).max())
        # One joint, weight one, for all four corners of every card.
        binding = UsdSkel.BindingAPI(mesh.GetPrim())
        joints = np.array(binding.GetJointIndicesAttr().Get()).reshape(len(ours), -1)
        weights = np.array(binding.GetJointWeightsAttr().Get()).reshape(len(ours), -1)
        assert np.allclose(weights[:, 0], 1.0) and np.allclose(weights[:, 1:], 0.0)
        assert (joints[:, 0].reshape(-1, 4) == joints[::4, :1]).all()
    print(f"instanced leaves, usd-core's instance transforms against windcap's bound cards: {worst:.2e} m")
    # USD holds orientations as half floats (11 bits): a 5 cm card's corner is placed to about
    # 2.5e-5 m, and usd-core uses the rounded quaternion as it is where windcap normalises it.
    assert worst < 5e-5
    # UsdSkel keeps every card rigid at a sway frame: its edge lengths do not change.
    points, meshes = usd_skinned_world(stage, 60)
    rest, _ = usd_skinned_world(stage, 0)
    for p, q, m in zip(points, rest, meshes):
        if m.GetName().startswith("leaves_"):
            cards, still = p.reshape(-1, 4, 3), q.reshape(-1, 4, 3)
            edges = lambda c: np.linalg.norm(c[:, [1, 2, 3, 0]] - c, axis=2)  # noqa: E731
            assert np.abs(edges(cards) - edges(still)).max() < 1e-5
            assert np.abs(cards - still).max() > 1e-3, "the leaves sway"
    windcap("render", out, "--renderer", "mitsuba", "--mitsuba", ROOT / ".venv" / "bin" / "mitsuba",
            "--frames", "1001-1001", "--resolution", "64x48", "--spp", 4, "--out", tmp_path / "r")
    assert (tmp_path / "r" / "frame.1001.exr").is_file()


def test_the_uv_set_a_material_reads_is_the_one_bound(windcap, default_extract, tmp_path):
    """A card authored with usd-core the way Blender exports one: its texture's UsdPrimvarReader
    reads `primvars:UVMap`, and a second, wrong set `primvars:st` is there too. windcap takes
    the UVs the material uses into the bound plant's `st`."""
    from pxr import Gf, Sdf, Vt

    path = tmp_path / "card.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    mesh = UsdGeom.Mesh.Define(stage, "/Card/Leaf")
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Card"))
    mesh.CreatePointsAttr([(-0.1, 0, 0), (0.1, 0, 0), (0.1, 0.3, 0), (-0.1, 0.3, 0)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    primvars = UsdGeom.PrimvarsAPI(mesh)
    right = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    primvars.CreatePrimvar("UVMap", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(right)
    primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set([(0.5, 0.5)] * 4)
    cv2 = __import__("cv2")
    cv2.imwrite(str(tmp_path / "leaf.png"), np.full((8, 8, 3), 90, np.uint8))
    material = UsdShade.Material.Define(stage, "/Card/Looks/Leaf")
    surface = UsdShade.Shader.Define(stage, "/Card/Looks/Leaf/Surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    texture = UsdShade.Shader.Define(stage, "/Card/Looks/Leaf/Texture")
    texture.CreateIdAttr("UsdUVTexture")
    texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("leaf.png")
    reader = UsdShade.Shader.Define(stage, "/Card/Looks/Leaf/UVs")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("UVMap")
    texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(texture.ConnectableAPI(), "rgb")
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    stage.Save()
    out = tmp_path / "bound" / "card.usda"
    windcap("bind", "--skeleton", default_extract / "skeleton.usda", "--mesh", path, "--out", out)
    bound = Usd.Stage.Open(str(out))
    leaf = next(iter(bound.GetPrimAtPath("/PlantAnim/Geom").GetChildren()))
    st = UsdGeom.PrimvarsAPI(leaf).GetPrimvar("st")
    points = np.array(UsdGeom.Mesh(leaf).GetPointsAttr().Get())
    uv = np.array(st.Get())
    # Each corner keeps its own UV: the lower left corner (-0.1, 0) has (0, 0), and so on.
    for p, expected in zip([(-0.1, 0, 0), (0.1, 0, 0), (0.1, 0.3, 0), (-0.1, 0.3, 0)], right):
        k = np.argmin(np.linalg.norm(points - np.array(p), axis=1))
        assert np.allclose(uv[k], expected), (p, uv[k])
