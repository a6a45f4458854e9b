"""Blender as a USD and glTF client, and as another plant generator. Runs under Blender as a
Python module (PyPI bpy, in .venv-blender, which tools/test.sh prepares when
WINDCAP_BLENDER_TESTS=1):

    .venv-blender/bin/python tools/blender_skin.py bush OUT.glb
    .venv-blender/bin/python tools/blender_skin.py evaluate ASSET OUT.npz FRAME,FRAME,... [--fps F]

`bush` builds a small shrub with Blender's own modelling (tapered cylinders for the wood, each
branch an object with its own transform under its parent, quad leaf cards) and exports it
through Blender's glTF exporter: a plant asset windcap did not make.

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


def bush(out):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    rng = random.Random(11)
    leaf_material = bpy.data.materials.new("LeafGreen")
    leaf_material.diffuse_color = (0.15, 0.45, 0.1, 1.0)
    bark_material = bpy.data.materials.new("BarkBrown")
    bark_material.diffuse_color = (0.35, 0.22, 0.12, 1.0)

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


def evaluate(asset, out, frames, fps):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if asset.endswith(".usda"):
        bpy.ops.wm.usd_import(filepath=asset)
    else:
        scene.render.fps = round(fps)
        scene.render.fps_base = round(fps) / fps
        bpy.ops.import_scene.gltf(filepath=asset)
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


if __name__ == "__main__":
    if sys.argv[1] == "bush":
        bush(sys.argv[2])
    else:
        fps = float(sys.argv[sys.argv.index("--fps") + 1]) if "--fps" in sys.argv else 24.0
        evaluate(sys.argv[2], sys.argv[3], [int(f) for f in sys.argv[4].split(",")], fps)
