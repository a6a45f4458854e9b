"""Photoreal test shots with exact truth: a plant windcap did not model, moving in turbulent
wind, rendered by Blender Cycles as a camera would film it. Runs under Blender as a Python
module (PyPI bpy, in .venv-blender):

    .venv-blender/bin/python tools/photoreal.py PLANT_DIR OUT [--wind 1.0] [--frames 72]
        [--width 480] [--height 360] [--samples 12] [--distance 3.0] [--height-m 1.2]
        [--toward-camera 0.0] [--sun-elevation 40] [--sun-azimuth 150] [--fstop 2.8]
        [--seed 1] [--fps 24] [--format png|jpeg] [--leaf-share 1.0] [--truth-only]

PLANT_DIR holds a plant as `tools/plants/ez_tree.mjs` writes it (tree.obj, its textures and
truth.json: each branch's points and parent, each leaf quad's points and branch). The scene:
the plant scaled to `--height-m`, each branch an object turning about its own base under its
parent, each leaf an object fluttering about its stalk under its branch (1-2.5 Hz); a perspective 50 mm
camera `--distance` metres away with depth of field focused on the plant; a sun (sharp moving
shadows on the ground) and a sky; soil, stones, a stucco wall and, out of focus behind it, a
static line of green trees; no denoising, so Cycles' noise stays, as a sensor's would.

The wind is turbulent, not a damped oscillator: a gust field travelling along the wind's
direction (`--toward-camera` turns it from across the frame to straight at the camera) with
five octaves of per-branch turbulence; thin branches bend more than thick ones.

OUT gets:
- `frames/frame.%04d.png` (or `.jpg`, `--format jpeg`): the footage (sRGB, 8 bits);
- `ids/id.%04d.png`: per pixel the object it shows, from a pinhole, one sample per pixel
  (red + 256 green; 0 is the sky);
- `truth.npz`: every triangle in its object's own space (`tri_local`, `tri_uv`,
  `tri_object`, `tri_cutout` where the leaf texture's alpha cuts it), the leaf alpha
  (`alpha`, rows top first), every object's world matrix per frame (`matrices`, frames x
  objects x 4 x 4), the camera's projection to pixels per frame (`projection`, frames x 3 x 4;
  pixel centres at whole coordinates, the first row's at y = 0), each object's `role` (1
  branch, 2 leaf, 3 scenery) and `branch` (the ez-tree branch it is, or carries it), each
  branch's `parent`, and the trunk's foot (`base`, world);
- `truth.json`: the parameters, sizes and the foot's pixel.

The truth of a feature is exact: the pinhole ray through its first pixel hits one triangle
(tools/photoreal_truth.py), whose object's motion then carries that point.
"""

import argparse
import json
import math
import pathlib
import sys

import bpy
import mathutils
import numpy as np

SCENERY, BRANCH, LEAF = 3, 1, 2
# What the renders depend on: raise it with every change that alters a shot's pixels or truth
# (tools/bench_photoreal.py keys its cache by it and the shot's parameters).
VERSION = 1


def parse_args(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("plant", type=pathlib.Path)
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--wind", type=float, default=1.0)
    ap.add_argument("--toward-camera", type=float, default=0.0)
    ap.add_argument("--frames", type=int, default=72)
    ap.add_argument("--fps", type=float, default=24.0)
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--samples", type=int, default=12)
    ap.add_argument("--distance", type=float, default=3.0)
    ap.add_argument("--height-m", type=float, default=1.2)
    ap.add_argument("--sun-elevation", type=float, default=40.0)
    ap.add_argument("--sun-azimuth", type=float, default=150.0)
    ap.add_argument("--fstop", type=float, default=2.8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--format", choices=["png", "jpeg"], default="png", help="the footage's frames")
    ap.add_argument("--leaf-share", type=float, default=1.0, help="keep this share of the leaves (a smaller scene)")
    ap.add_argument("--truth-only", action="store_true", help="write the truth, render nothing")
    return ap.parse_args(argv)


def read_obj(path):
    """The OBJ's points, texture coordinates and triangles (0-based; one index per corner, as
    ez-tree writes v/vt/vn alike)."""
    v, vt, f = [], [], []
    for line in open(path):
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("vt "):
            vt.append([float(x) for x in line.split()[1:3]])
        elif line.startswith("f "):
            f.append([int(c.split("/")[0]) - 1 for c in line.split()[1:4]])
    return np.array(v), np.array(vt), np.array(f, dtype=np.int64)


def node(nodes, kind, **inputs):
    n = nodes.new(kind)
    for k, value in inputs.items():
        n.inputs[k].default_value = value
    return n


class Materials:
    """Every material has a beauty surface and an id surface (emission of the object's pass
    index); `show_ids` relinks every output to the id surface, for the pinhole id pass."""

    def __init__(self):
        self.outputs = []

    def make(self, name, build, cutout=None):
        m = bpy.data.materials.new(name)
        m.use_nodes = True
        nodes, links = m.node_tree.nodes, m.node_tree.links
        nodes.clear()
        out = nodes.new("ShaderNodeOutputMaterial")
        surface = build(nodes, links)
        info = nodes.new("ShaderNodeObjectInfo")
        low = node(nodes, "ShaderNodeMath")
        low.operation = "MODULO"
        links.new(info.outputs["Object Index"], low.inputs[0])
        low.inputs[1].default_value = 256.0
        high = node(nodes, "ShaderNodeMath")
        high.operation = "DIVIDE"
        links.new(info.outputs["Object Index"], high.inputs[0])
        high.inputs[1].default_value = 256.0
        high_floor = node(nodes, "ShaderNodeMath")
        high_floor.operation = "FLOOR"
        links.new(high.outputs[0], high_floor.inputs[0])
        scaled = []
        for source in (low, high_floor):
            s = node(nodes, "ShaderNodeMath")
            s.operation = "DIVIDE"
            links.new(source.outputs[0], s.inputs[0])
            s.inputs[1].default_value = 255.0
            scaled.append(s)
        colour = nodes.new("ShaderNodeCombineColor")
        links.new(scaled[0].outputs[0], colour.inputs["Red"])
        links.new(scaled[1].outputs[0], colour.inputs["Green"])
        colour.inputs["Blue"].default_value = 0.0
        emission = node(nodes, "ShaderNodeEmission", Strength=1.0)
        links.new(colour.outputs["Color"], emission.inputs["Color"])
        ids = emission.outputs["Emission"]
        if cutout is not None:
            # The leaf's cut-out, rounded at one half in both passes: the truth's ray test.
            alpha = cutout(nodes, links)
            mix = nodes.new("ShaderNodeMixShader")
            links.new(alpha, mix.inputs[0])
            links.new(nodes.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
            links.new(ids, mix.inputs[2])
            ids = mix.outputs[0]
        links.new(surface, out.inputs["Surface"])
        self.outputs.append((m, surface, ids, out))
        return m

    def show_ids(self):
        for m, _, ids, out in self.outputs:
            m.node_tree.links.new(ids, out.inputs["Surface"])


def textured(path, nodes, links, scale=1.0):
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = bpy.data.images.load(str(path))
    if scale != 1.0:
        coords = nodes.new("ShaderNodeTexCoord")
        mapping = nodes.new("ShaderNodeMapping")
        mapping.inputs["Scale"].default_value = (scale, scale, scale)
        links.new(coords.outputs["UV"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    return tex


def procedural(nodes, links, colours, scale, detail, roughness, bump, coords="Object"):
    """A noise-textured surface: `colours` ramped by a noise of `scale`, bumped."""
    texcoord = nodes.new("ShaderNodeTexCoord")
    noise = node(nodes, "ShaderNodeTexNoise", Scale=scale, Detail=detail)
    links.new(texcoord.outputs[coords], noise.inputs["Vector"])
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (*colours[0], 1.0)
    ramp.color_ramp.elements[1].color = (*colours[1], 1.0)
    links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    bsdf = node(nodes, "ShaderNodeBsdfPrincipled", Roughness=roughness)
    links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    b = node(nodes, "ShaderNodeBump", Strength=bump)
    links.new(noise.outputs["Fac"], b.inputs["Height"])
    links.new(b.outputs["Normal"], bsdf.inputs["Normal"])
    return bsdf.outputs["BSDF"]


def mesh_object(name, points, faces, uvs=None, material=None):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(p) for p in points], [], [tuple(f) for f in faces])
    if uvs is not None:
        layer = me.uv_layers.new(name="UVMap")
        corner_uv = np.array([uvs[i] for f in faces for i in f], dtype=np.float32)
        layer.data.foreach_set("uv", corner_uv.ravel())
    if material is not None:
        me.materials.append(material)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def turbulence(rng, octaves=5):
    """A smooth random signal of roughly unit amplitude: octaves from 0.3 to 3.5 Hz, each
    weaker by its frequency."""
    f = 0.3 * (3.5 / 0.3) ** (np.arange(octaves) / (octaves - 1)) * rng.uniform(0.85, 1.15, octaves)
    a = 1.0 / f
    a /= np.sqrt((a**2).sum() / 2)
    phase = rng.uniform(0, 2 * np.pi, octaves)
    return lambda t: float(np.sum(a * np.sin(2 * np.pi * f * t + phase)))


def main(argv):
    args = parse_args(argv)
    rng = np.random.default_rng(args.seed)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    out = args.out
    (out / "frames").mkdir(parents=True, exist_ok=True)
    (out / "ids").mkdir(parents=True, exist_ok=True)

    points, uvs, faces = read_obj(args.plant / "tree.obj")
    tree = json.loads((args.plant / "truth.json").read_text())
    # ez-tree's Y-up units to Blender's Z-up metres, the foot at the origin.
    scale = args.height_m / (points[:, 1].max() - min(points[:, 1].min(), 0.0))
    world = np.stack([points[:, 0], -points[:, 2], points[:, 1]], axis=1) * scale
    trunk = tree["branches"][0]
    foot = world[trunk["first"]:trunk["first"] + 8].mean(axis=0)
    world -= [foot[0], foot[1], 0.0]
    foot = world[trunk["first"]:trunk["first"] + 8].mean(axis=0)

    mats = Materials()
    def bark_surface(n, l):
        bsdf = node(n, "ShaderNodeBsdfPrincipled", Roughness=0.9)
        l.new(textured(args.plant / "bark.jpg", n, l).outputs["Color"], bsdf.inputs["Base Color"])
        return bsdf.outputs["BSDF"]

    bark = mats.make("bark", bark_surface)

    def leaf_surface(n, l):
        tex = textured(args.plant / "leaf.png", n, l)
        bsdf = node(n, "ShaderNodeBsdfPrincipled", Roughness=0.55)
        l.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
        rounded = n.new("ShaderNodeMath")
        rounded.operation = "GREATER_THAN"
        rounded.inputs[1].default_value = 0.5
        l.new(tex.outputs["Alpha"], rounded.inputs[0])
        mix = n.new("ShaderNodeMixShader")
        l.new(rounded.outputs[0], mix.inputs[0])
        l.new(n.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
        l.new(bsdf.outputs["BSDF"], mix.inputs[2])
        return mix.outputs[0]

    def leaf_cutout(n, l):
        tex = textured(args.plant / "leaf.png", n, l)
        rounded = n.new("ShaderNodeMath")
        rounded.operation = "GREATER_THAN"
        rounded.inputs[1].default_value = 0.5
        l.new(tex.outputs["Alpha"], rounded.inputs[0])
        return rounded.outputs[0]

    leaf_mat = mats.make("leaf", leaf_surface, cutout=leaf_cutout)
    soil = mats.make("soil", lambda n, l: procedural(n, l, [(0.09, 0.06, 0.04), (0.28, 0.2, 0.13)], 18.0, 8.0, 0.95, 0.6))
    stone = mats.make("stone", lambda n, l: procedural(n, l, [(0.25, 0.24, 0.22), (0.5, 0.48, 0.45)], 9.0, 6.0, 0.8, 0.4))
    stucco = mats.make("stucco", lambda n, l: procedural(n, l, [(0.55, 0.5, 0.42), (0.75, 0.7, 0.6)], 60.0, 10.0, 0.9, 0.3))
    foliage = mats.make("foliage", lambda n, l: procedural(n, l, [(0.03, 0.09, 0.02), (0.12, 0.25, 0.06)], 4.0, 6.0, 0.7, 0.8))

    objects = [None]  # index 0: the sky
    roles, branch_of = [0], [-1]
    tri_local, tri_uv, tri_object, tri_cutout = [], [], [], []

    def add(ob, local_points, local_faces, local_uvs, role, branch, cutout=False):
        ob.pass_index = len(objects)
        tri_local.append(local_points[local_faces].astype(np.float32))
        tri_uv.append((local_uvs[local_faces] if local_uvs is not None else np.zeros((len(local_faces), 3, 2))).astype(np.float32))
        tri_object.append(np.full(len(local_faces), len(objects), np.int32))
        tri_cutout.append(np.full(len(local_faces), cutout))
        objects.append(ob)
        roles.append(role)
        branch_of.append(branch)

    # Each triangle's owner (branch b, or leaf k as -2 - k), by its first corner.
    owner = np.full(len(points), -1)
    for b, br in enumerate(tree["branches"]):
        owner[br["first"]:br["first"] + br["count"]] = b
    for k, lf in enumerate(tree["leaves"]):
        owner[lf["first"]:lf["first"] + lf["count"]] = -2 - k
    face_owner = owner[faces[:, 0]]
    order = np.argsort(face_owner, kind="stable")
    keys, starts = np.unique(face_owner[order], return_index=True)
    faces_of = {int(key): order[a:b] for key, a, b in zip(keys, starts, list(starts[1:]) + [len(order)])}

    # Branches: each its own object, its origin at its base, under its parent.
    pivots, axes, lengths = [], [], []
    branch_objects = []
    for b, br in enumerate(tree["branches"]):
        idx = np.arange(br["first"], br["first"] + br["count"])
        pts = world[idx]
        # The base: the centre of the first ring (the points nearest the branch's start).
        start = pts[: max(3, min(8, len(pts) // 4))].mean(axis=0)
        tip = pts[np.argmax(np.linalg.norm(pts - start, axis=1))]
        pivots.append(start)
        axis = tip - start
        lengths.append(np.linalg.norm(axis))
        axes.append(axis / max(np.linalg.norm(axis), 1e-9))
        local_faces = faces[faces_of.get(b, [])] - br["first"]
        ob = mesh_object(f"branch{b}", pts - start, local_faces, uvs[idx], bark)
        add(ob, pts - start, local_faces, uvs[idx], BRANCH, b)
        branch_objects.append(ob)
    for b, br in enumerate(tree["branches"]):
        ob = branch_objects[b]
        if br["parent"] >= 0:
            ob.parent = branch_objects[br["parent"]]
            ob.location = mathutils.Vector(pivots[b] - pivots[br["parent"]])
        else:
            ob.location = mathutils.Vector(pivots[b])
        ob.rotation_mode = "QUATERNION"
    radius = []
    for b, br in enumerate(tree["branches"]):
        pts = world[br["first"]:br["first"] + br["count"]]
        radius.append(np.linalg.norm(pts[: max(3, min(8, len(pts) // 4))] - pivots[b], axis=1).mean())
    radius = np.maximum(np.array(radius), 1e-4)

    # Leaves: each quad its own object, pivoting at the edge nearest its branch.
    leaf_objects = []
    keep = np.random.default_rng(args.seed + 1).random(len(tree["leaves"])) < args.leaf_share
    for k, lf in enumerate(tree["leaves"]):
        if not keep[k]:
            continue
        idx = np.arange(lf["first"], lf["first"] + lf["count"])
        pts = world[idx]
        carrier = world[tree["branches"][lf["branch"]]["first"]:][: tree["branches"][lf["branch"]]["count"]]
        near = np.argsort([np.min(np.linalg.norm(carrier - p, axis=1)) for p in pts])[:2]
        stalk = pts[near].mean(axis=0)
        local_faces = faces[faces_of.get(-2 - k, [])] - lf["first"]
        ob = mesh_object(f"leaf{k}", pts - stalk, local_faces, uvs[idx], leaf_mat)
        add(ob, pts - stalk, local_faces, uvs[idx], LEAF, lf["branch"], cutout=True)
        parent = branch_objects[lf["branch"]]
        ob.parent = parent
        ob.location = mathutils.Vector(stalk - pivots[lf["branch"]])
        ob.rotation_mode = "QUATERNION"
        normal = np.cross(pts[1] - pts[0], pts[2] - pts[0])
        hinge = pts[near[1]] - pts[near[0]]
        leaf_objects.append((ob, hinge / max(np.linalg.norm(hinge), 1e-9), normal))

    # Scenery: soil, stones, a stucco wall 2 m behind the plant, trees 12 m behind it.
    def box(name, centre, size, material):
        s = np.array(size) / 2
        p = np.array([[x, y, z] for x in (-s[0], s[0]) for y in (-s[1], s[1]) for z in (-s[2], s[2])])
        f = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        tris = np.array([t for q in f for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))])
        ob = mesh_object(name, p, tris, None, material)
        ob.location = mathutils.Vector(centre)
        add(ob, p, tris, None, SCENERY, -1)
        return ob

    def sphere(name, centre, radius_m, squash, material, subdivisions=3):
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=subdivisions, radius=radius_m, location=tuple(centre))
        ob = bpy.context.active_object
        ob.name = name
        ob.scale = squash
        bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
        me = ob.data
        me.materials.append(material)
        p = np.array([v.co[:] for v in me.vertices])
        me.calc_loop_triangles()
        tris = np.array([list(t.vertices) for t in me.loop_triangles])
        add(ob, p, tris, None, SCENERY, -1)
        return ob

    box("ground", (0.0, 4.0, -0.05), (30.0, 30.0, 0.1), soil)
    box("wall", (0.0, 2.0, 0.75), (12.0, 0.25, 1.5), stucco)
    for k in range(7):
        x, y = rng.uniform(-1.2, 1.2), rng.uniform(-0.6, 1.2)
        if math.hypot(x, y) < 0.35:
            continue
        sphere(f"stone{k}", (x, y, 0.0), rng.uniform(0.05, 0.12), (1.0, rng.uniform(0.7, 1.3), 0.5), stone, 2)
    for k in range(9):
        sphere(f"tree{k}", (-9 + 2.3 * k + rng.uniform(-0.5, 0.5), 12.0 + rng.uniform(-1, 1), rng.uniform(2.2, 3.2)),
               rng.uniform(1.6, 2.4), (1.0, 1.0, rng.uniform(1.1, 1.5)), foliage, 3)

    # Light: a sun casting sharp shadows, and a sky.
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 4.0
    sun.data.angle = math.radians(1.0)
    el, az = math.radians(args.sun_elevation), math.radians(args.sun_azimuth)
    sun.rotation_euler = mathutils.Vector((math.cos(el) * math.sin(az), -math.cos(el) * math.cos(az), math.sin(el))).to_track_quat("Z", "Y").to_euler()
    scene.collection.objects.link(sun)
    scene.world = bpy.data.worlds.new("sky")
    scene.world.use_nodes = True
    background = scene.world.node_tree.nodes["Background"]
    background.inputs["Color"].default_value = (0.45, 0.6, 0.85, 1.0)
    background.inputs["Strength"].default_value = 0.8

    # The camera: 50 mm on a 36 mm sensor, at the plant's mid-height, looking at it.
    cam_data = bpy.data.cameras.new("camera")
    cam_data.lens, cam_data.sensor_width, cam_data.sensor_fit = 50.0, 36.0, "HORIZONTAL"
    cam_data.dof.use_dof = True
    cam_data.dof.focus_distance = args.distance
    cam_data.dof.aperture_fstop = args.fstop
    camera = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(camera)
    target = mathutils.Vector((0.0, 0.0, 0.45 * args.height_m))
    eye = mathutils.Vector((0.0, -args.distance, 0.5 * args.height_m + 0.15))
    camera.location = eye
    camera.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
    scene.camera = camera

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_animated_seed = True
    scene.cycles.seed = args.seed
    scene.render.resolution_x, scene.render.resolution_y = args.width, args.height
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "JPEG" if args.format == "jpeg" else "PNG"
    scene.render.image_settings.color_mode = "RGB"
    if args.format == "jpeg":
        scene.render.image_settings.quality = 92
    else:
        scene.render.image_settings.color_depth = "8"
    scene.view_settings.view_transform = "Standard"
    scene.render.fps = round(args.fps)

    # The wind: a gust field travelling along its direction, turbulence per branch.
    toward = args.toward_camera
    wind = np.array([math.cos(toward * math.pi / 2), -math.sin(toward * math.pi / 2), 0.0])
    gust = turbulence(rng, 3)
    branch_turb = [(turbulence(rng), turbulence(rng), turbulence(rng)) for _ in tree["branches"]]
    leaf_turb = [(rng.uniform(1.0, 2.5), rng.uniform(0, 2 * np.pi), rng.uniform(0.5, 1.0)) for _ in leaf_objects]
    thick = radius[0]

    def pose(t):
        g = 1.0 + 0.45 * gust(0.5 * t)
        for b, ob in enumerate(branch_objects):
            d = axes[b]
            bend = np.cross(d, wind)
            if np.linalg.norm(bend) < 1e-6:
                bend = np.cross(d, [0.0, 1.0, 0.0])
            bend /= np.linalg.norm(bend)
            side = np.cross(d, bend)
            delay = float(np.dot(pivots[b], wind)) / 3.0
            along, across, twist = (f(t - delay) for f in branch_turb[b])
            stiffness = min((thick / radius[b]) ** 0.5, 6.0) / 6.0
            amp = math.radians(6.0) * args.wind * stiffness * (1.0 if b else 0.35)
            q = (mathutils.Quaternion(mathutils.Vector(bend), amp * (0.6 * g + 0.8 * g * along))
                 @ mathutils.Quaternion(mathutils.Vector(side), 0.5 * amp * across)
                 @ mathutils.Quaternion(mathutils.Vector(d), 0.3 * amp * twist))
            # Rotations are about the branch's own axes in the world; its parent's turning is
            # composed by Blender's parenting: express it in the parent's rest frame (which
            # is the world's: every object's rest rotation is the identity).
            ob.rotation_quaternion = q
        for k, (ob, hinge, _) in enumerate(leaf_objects):
            f, phase, a = leaf_turb[k]
            ob.rotation_quaternion = mathutils.Quaternion(mathutils.Vector(hinge),
                                                          math.radians(5.0) * args.wind * a * g * math.sin(2 * np.pi * f * t + phase))
        bpy.context.view_layer.update()

    width, height = args.width, args.height
    f_px = cam_data.lens / cam_data.sensor_width * width
    k = np.array([[f_px, 0.0, width / 2 - 0.5], [0.0, f_px, height / 2 - 0.5], [0.0, 0.0, 1.0]])
    # Blender's camera looks down its -Z with +Y up; the image's y runs down.
    flip = np.diag([1.0, -1.0, -1.0])

    def projection():
        m = np.array(camera.matrix_world.inverted())
        return k @ flip @ m[:3, :]

    matrices = np.zeros((args.frames, len(objects), 4, 4), np.float32)
    projections = np.zeros((args.frames, 3, 4))
    for f in range(args.frames):
        scene.frame_set(f)
        pose(f / args.fps)
        for i, ob in enumerate(objects[1:], start=1):
            matrices[f, i] = np.array(ob.matrix_world)
        projections[f] = projection()
        scene.render.filepath = str(out / "frames" / f"frame.{f:04d}.{'jpg' if args.format == 'jpeg' else 'png'}")
        scene.cycles.samples = args.samples
        if not args.truth_only:
            bpy.ops.render.render(write_still=True)
            print(f"photoreal: frame {f + 1}/{args.frames}", file=sys.stderr, flush=True)

    # The id pass: a pinhole, one sample, every surface its object's index, data not colour.
    mats.show_ids()
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    background.inputs["Strength"].default_value = 0.0
    cam_data.dof.use_dof = False
    scene.cycles.samples = 1
    scene.cycles.filter_width = 0.01
    scene.cycles.max_bounces = 0
    scene.cycles.transparent_max_bounces = 16
    scene.view_settings.view_transform = "Raw"
    scene.render.dither_intensity = 0.0
    for f in range(0 if args.truth_only else args.frames):
        scene.frame_set(f)
        pose(f / args.fps)
        scene.render.filepath = str(out / "ids" / f"id.{f:04d}.png")
        bpy.ops.render.render(write_still=True)

    img = bpy.data.images.load(str(args.plant / "leaf.png"))
    alpha = np.array(img.pixels[:], np.float32).reshape(img.size[1], img.size[0], 4)[::-1, :, 3]
    base = foot
    base_px = projections[0] @ np.append(base, 1.0)
    np.savez_compressed(
        out / "truth.npz",
        tri_local=np.concatenate(tri_local), tri_uv=np.concatenate(tri_uv), tri_object=np.concatenate(tri_object),
        tri_cutout=np.concatenate(tri_cutout), alpha=(alpha * 255).round().astype(np.uint8), matrices=matrices,
        projection=projections, role=np.array(roles, np.int8), branch=np.array(branch_of, np.int32),
        parent=np.array([b["parent"] for b in tree["branches"]], np.int32), base=base)
    (out / "truth.json").write_text(json.dumps({
        "format": "windcap-photoreal-truth", "version": 1, "plant": str(args.plant.name),
        "parameters": {k: (str(v) if isinstance(v, pathlib.Path) else v) for k, v in vars(args).items()},
        "width": width, "height": height, "frames": args.frames, "fps": args.fps,
        "objects": len(objects), "branches": len(tree["branches"]), "leaves": len(tree["leaves"]),
        "base_px": (base_px[:2] / base_px[2]).tolist(),
    }, indent=1) + "\n")


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
