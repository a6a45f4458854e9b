"""Blender as a USD and glTF client, and as another plant generator. Runs under Blender as a
Python module (PyPI bpy, in .venv-blender, which tools/test.sh prepares when
WINDCAP_BLENDER_TESTS=1):

    .venv-blender/bin/python tools/blender_skin.py bush OUT.glb
    .venv-blender/bin/python tools/blender_skin.py evaluate ASSET OUT.npz FRAME,FRAME,... [--fps F]
    .venv-blender/bin/python tools/blender_skin.py render ASSET OUT.exr FRAME CAMERA.json

`bush` builds a small shrub with Blender's own modelling (tapered cylinders for the wood, each
branch an object with its own transform under its parent, quad leaf cards) and exports it
through Blender's glTF exporter: a plant asset windcap did not make. Its materials are a
production plant's, made Blender's way: the bark textured, the leaves double-sided cards whose
RGBA image's alpha, rounded (Blender's alpha clip, which its exporter writes as glTF's MASK),
cuts an ovate leaf out of each card.

`render` imports an asset as `evaluate` does, sets FRAME, and renders it with Cycles from the
camera in CAMERA.json (windcap's: `origin`, `target`, `up` in Y-up metres, horizontal `fov` in
degrees, `width`, `height`) on a transparent film: an RGBA EXR.

`evaluate` imports a bound plant (`.usda` through Blender's USD importer, `.glb` through its glTF
importer), sets each frame (USD: a time code; glTF: a clip frame, keyed at `--fps`), and saves
every mesh object's evaluated vertices in world space, turned back to USD's Y-up axes, as
arrays named `MESH@FRAME`.
"""

import math
import random
import sys

import bpy
import mathutils
import numpy as np


def image(name, pixels):
    """A packed Blender image of `pixels` (rows bottom first, RGBA floats)."""
    h, w, _ = pixels.shape
    img = bpy.data.images.new(name, w, h, alpha=True)
    img.pixels = pixels.astype(np.float32).ravel()
    img.file_format = "PNG"
    img.pack()
    return img


def textured(name, img, clip):
    """A Principled material coloured by `img`; its alpha rounded into the surface's alpha when
    `clip` (a cut-out at one half), drawn from both sides."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nodes, links = m.node_tree.nodes, m.node_tree.links
    surface = nodes["Principled BSDF"]
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = img
    links.new(texture.outputs["Color"], surface.inputs["Base Color"])
    if clip:
        rounded = nodes.new("ShaderNodeMath")
        rounded.operation = "ROUND"
        links.new(texture.outputs["Alpha"], rounded.inputs[0])
        links.new(rounded.outputs[0], surface.inputs["Alpha"])
    m.use_backface_culling = False
    return m


def bush(out):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    rng = random.Random(11)
    # An ovate leaf, its stalk at the image's bottom, on a transparent card, 64 x 64.
    v, u = np.mgrid[0:64, 0:64] / 63.0
    half = 0.45 * np.sin(np.pi * np.clip(v, 0, 1) ** 0.85)
    leaf = np.zeros((64, 64, 4))
    leaf[..., :3] = (0.12, 0.4, 0.08)
    leaf[..., 1] += 0.15 * (np.abs(u - 0.5) < 0.02)
    leaf[..., 3] = (np.abs(u - 0.5) < half) & (v > 0.05)
    leaf_material = textured("LeafCard", image("leaf", leaf), clip=True)
    grain = np.random.default_rng(5).random((64, 32))
    bark = np.ones((64, 32, 4))
    bark[..., :3] = np.stack([0.3 + 0.1 * grain, 0.2 + 0.06 * grain, 0.1 + 0.04 * grain], axis=-1)
    bark_material = textured("Bark", image("bark", bark), clip=False)

    def branch(parent, length, radius, depth, name):
        bpy.ops.mesh.primitive_cone_add(vertices=10, radius1=radius, radius2=radius * 0.6, depth=length,
                                        location=(0, 0, length / 2))
        obj = bpy.context.active_object
        obj.name = name
        obj.data.materials.append(bark_material)
        # The object's origin at the branch's base.
        obj.data.transform(mathutils.Matrix.Translation((0, 0, length / 2)))
        obj.location = (0, 0, 0)
        if parent is not None:
            obj.parent = parent
            obj.location = (0, 0, parent["length"] * rng.uniform(0.55, 0.95))
            obj.rotation_euler = (rng.uniform(0.5, 0.9), 0.0, rng.uniform(0, 2 * math.pi))
        obj["length"] = length
        if depth == 0:
            for k in range(6):
                bpy.ops.mesh.primitive_plane_add(size=length * 0.35)
                leaf = bpy.context.active_object
                leaf.name = f"{name}_leaf{k}"
                leaf.data.materials.append(leaf_material)
                leaf.parent = obj
                leaf.location = (rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), length * (0.4 + 0.1 * k))
                leaf.rotation_euler = (rng.uniform(0, math.pi), rng.uniform(0, math.pi), rng.uniform(0, math.pi))
            return
        for k in range(3):
            branch(obj, length * 0.6, radius * 0.55, depth - 1, f"{name}_{k}")

    branch(None, 0.5, 0.03, 2, "trunk")
    bpy.ops.export_scene.gltf(filepath=out, export_format="GLB", export_apply=True)


def load(asset, fps=None):
    """A fresh scene holding `asset`: `.usda` through the USD importer, else the glTF one (at
    `fps`, when given, so that Blender's frames are the clip's)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if asset.endswith(".usda"):
        bpy.ops.wm.usd_import(filepath=asset)
    else:
        if fps is not None:
            scene.render.fps = round(fps)
            scene.render.fps_base = round(fps) / fps
        bpy.ops.import_scene.gltf(filepath=asset)
    return scene


def evaluate(asset, out, frames, fps):
    scene = load(asset, fps)
    arrays = {}
    for frame in frames:
        scene.frame_set(frame)
        graph = bpy.context.evaluated_depsgraph_get()
        for obj in scene.objects:
            # Skinned meshes only: the glTF importer adds a bone-shape sphere of its own.
            if obj.type != "MESH" or obj.find_armature() is None:
                continue
            evaluated = obj.evaluated_get(graph)
            mesh = evaluated.to_mesh()
            world = np.array(evaluated.matrix_world)
            co = np.array([v.co[:] for v in mesh.vertices], dtype=np.float64)
            co = co @ world[:3, :3].T + world[:3, 3]
            # Blender is Z-up: its (x, y, z) is USD's (x, -z, y).
            arrays[f"{obj.name}@{frame}"] = np.c_[co[:, 0], co[:, 2], -co[:, 1]]
            evaluated.to_mesh_clear()
    np.savez(out, **arrays)


def render(asset, out, frame, camera_json):
    import json
    scene = load(asset)
    scene.frame_set(frame)
    c = json.load(open(camera_json))
    # Y-up (x, y, z) is Blender's (x, -z, y).
    z_up = lambda p: mathutils.Vector((p[0], -p[2], p[1]))  # noqa: E731
    data = bpy.data.cameras.new("windcap")
    data.sensor_fit = "HORIZONTAL"
    data.angle = math.radians(c["fov"])
    camera = bpy.data.objects.new("windcap", data)
    scene.collection.objects.link(camera)
    origin, target, up = z_up(c["origin"]), z_up(c["target"]), z_up(c["up"])
    forward = (target - origin).normalized()
    right = forward.cross(up).normalized()
    true_up = right.cross(forward)
    camera.matrix_world = mathutils.Matrix((
        (right.x, true_up.x, -forward.x, origin.x),
        (right.y, true_up.y, -forward.y, origin.y),
        (right.z, true_up.z, -forward.z, origin.z),
        (0, 0, 0, 1),
    ))
    scene.camera = camera
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    scene.collection.objects.link(sun)
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 16
    scene.render.film_transparent = True
    scene.render.resolution_x, scene.render.resolution_y = c["width"], c["height"]
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_mode = "RGBA"
    scene.render.filepath = out
    bpy.ops.render.render(write_still=True)


if __name__ == "__main__":
    if sys.argv[1] == "bush":
        bush(sys.argv[2])
    elif sys.argv[1] == "render":
        render(sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5])
    else:
        fps = float(sys.argv[sys.argv.index("--fps") + 1]) if "--fps" in sys.argv else 24.0
        evaluate(sys.argv[2], sys.argv[3], [int(f) for f in sys.argv[4].split(",")], fps)
