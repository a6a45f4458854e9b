"""Checks that Blender reads a windcap skeleton.usda: an armature with one bone per joint and
an action spanning the clip. Runs under Blender as a Python module (PyPI bpy), which
tools/test.sh installs into .venv-blender when WINDCAP_BLENDER_TESTS=1:

    .venv-blender/bin/python tools/blender_check.py SKELETON_USDA SKELETON_JSON

Prints what Blender made and exits 1 if it is not what windcap wrote.
"""

import json
import sys

import bpy


def main(usda, skeleton_json):
    skeleton = json.loads(open(skeleton_json).read())
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=usda)
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    problems = []
    if len(armatures) != 1:
        problems.append(f"{len(armatures)} armatures, expected 1")
    report = {"blender": bpy.app.version_string, "armatures": len(armatures)}
    if armatures:
        arm = armatures[0]
        bones = [b.name for b in arm.data.bones]
        joints = [j["name"].split("/")[-1] for j in skeleton["joints"]]
        report["bones"] = len(bones)
        if sorted(bones) != sorted(joints):
            problems.append(f"bones {sorted(bones)} are not the joints {sorted(joints)}")
        action = arm.animation_data.action if arm.animation_data else None
        if action is None:
            problems.append("the armature has no action")
        else:
            first, last = action.frame_range
            report["action_frames"] = [first, last]
            want = [skeleton["start_time_code"], skeleton["start_time_code"] + skeleton["frames"] - 1]
            if [round(first), round(last)] != want:
                problems.append(f"the action spans frames {first}-{last}, expected {want[0]}-{want[1]}")
    report["problems"] = problems
    print(json.dumps(report))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
