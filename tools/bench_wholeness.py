"""Benchmark: plants windcap did not model, bound by their own structure, at many presets and
seeds of their generator, judged against its record as tools/tests/test_wholeness.py judges.

    .venv/bin/python tools/bench_wholeness.py [--windcap PATH] [--out DIR] [--seeds 1 2]
        [--presets 'Oak Medium' ...] [--skeletons default tree.avi] [--welded | --blender]

Every ez-tree preset (tools/plants/ez_tree.mjs) at each of `--seeds` (1 and 2, chosen before any
result was seen), and the four plants the issue that asked for this measured (Oak Medium 314, Ash
Small 99, Pine Medium 2024, Bush 1 5) and the two tools/tests/test_wholeness.py binds (Oak
Medium 7, Bush 1 7), each bound with `windcap bind` (default options) to the
default shot's skeleton and to real footage's (OpenCV's `tree.avi`, where it is on this machine),
skinned by UsdSkel at 12 frames (tools/wholeness_truth.py). Per plant: its points and branches,
how far pieces touching at rest part (p99, a share of the height; the generator's record says
which piece hangs from which), edges' stretch (p99), the foot's motion, the points' motion (p95),
the share of windcap's branches that move, and windcap's own parting figure (its summary's, by
the pieces it hangs from which). Then how many plants part by 0.5% or less. Plants, skeletons and
binds are kept in `--out`, binds until windcap is rebuilt.

With `--welded`, each plant's wood is first welded into one manifold piece (tools/plants/weld.py)
and judged against the welder's record (tools/wholeness_truth.py's `measure_one_piece`): each
leaf's stalk off its own stem (p99), wood edges' stretch (p99), the foot, the crown's motion (p95)
beside `--retarget capture`'s, the share of long stems with a joint at their pivot, and bones off
their axes (p90). With `--blender`, the same over plants made in Blender (tools/plants/blender_plant.py,
each of its presets at each of `--seeds`; .venv-blender, as tools/test.sh prepares it with
WINDCAP_BLENDER_TESTS=1).
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
from shared import default_extract_args, ez_tree  # noqa: E402
from wholeness_truth import measure, measure_one_piece  # noqa: E402

PRESETS = ["Ash Small", "Ash Medium", "Ash Large", "Aspen Small", "Aspen Medium", "Aspen Large", "Bush 1",
           "Bush 2", "Bush 3", "Oak Small", "Oak Medium", "Oak Large", "Pine Small", "Pine Medium", "Pine Large",
           "Trellis"]
ISSUE = [("Oak Medium", 314), ("Ash Small", 99), ("Pine Medium", 2024), ("Bush 1", 5)]
TESTS = [("Oak Medium", 7), ("Bush 1", 7)]
PARTING = 0.005
# tools/plants/blender_plant.py's presets.
BLENDER_PRESETS = ["sapling", "shrub"]


def run(*args):
    return subprocess.run([str(a) for a in args], check=True, capture_output=True, text=True)


def skeletons(windcap, out, names):
    """The skeletons to bind to, made in `out` when missing: the default shot's (extracted as the
    oracle tests do) and tree.avi's."""
    found = {}
    if "default" in names:
        sk = out / "skeletons" / "default"
        if not (sk / "skeleton.usda").is_file():
            run(windcap, "synth", "--out", out / "skeletons" / "synth")
            run(windcap, *default_extract_args(out / "skeletons" / "synth", sk))
        found["default"] = sk / "skeleton.usda"
    clip = pathlib.Path(os.environ.get("WINDCAP_REAL_FOOTAGE", ROOT / "target" / "real-footage")) / "tree.avi"
    if "tree.avi" in names and clip.is_file():
        sk = out / "skeletons" / "tree.avi"
        if not (sk / "skeleton.usda").is_file():
            run(windcap, "extract", clip, "--out", sk)
        found["tree.avi"] = sk / "skeleton.usda"
    return found


def plant(out, preset, seed):
    folder = out / "plants" / f"{preset.replace(' ', '-')}-{seed}"
    # A record from before ez_tree.mjs kept each branch's rings is made again.
    if not (folder / "truth.json").is_file() or '"rings"' not in (folder / "truth.json").read_text()[:2000]:
        ez_tree(preset, seed, folder)
    return folder


def bind(windcap, folder, skeleton_name, skeleton):
    """The plant bound to `skeleton`: UsdSkel's figures and windcap's own summary."""
    path = folder / f"bind-{skeleton_name}" / "plant.usda"
    done = path.with_name("counts.json")
    # A bind is kept when it was made with this build.
    if not done.is_file() or done.stat().st_mtime < pathlib.Path(windcap).stat().st_mtime:
        counts = json.loads(run(windcap, "bind", "--skeleton", skeleton, "--mesh", folder / "tree.obj", "--out",
                                path, "--json").stdout)["counts"]
        done.write_text(json.dumps(counts))
    counts = json.loads(done.read_text())
    truth = json.loads((folder / "truth.json").read_text())
    return measure(path, truth), counts


def welded(folder):
    """The plant with its wood welded into one piece, and the welder's record."""
    out = folder / "welded"
    if not (out / "weld.json").is_file():
        run(sys.executable, ROOT / "tools" / "plants" / "weld.py", folder, out)
    return out


def blender_plant(out, preset, seed):
    """A plant made in Blender (tools/plants/blender_plant.py), wood in one piece, and its record."""
    folder = out / "blender" / f"{preset}-{seed}"
    if not (folder / "weld.json").is_file():
        run(ROOT / ".venv-blender" / "bin" / "python", ROOT / "tools" / "plants" / "blender_plant.py", folder,
            "--preset", preset, "--seed", seed)
    return folder


def one_piece(windcap, out, skeletons):
    """A one-piece plant bound by its structure and by the capture to each skeleton, judged
    against its maker's record."""
    rows = {}
    for name, sk in skeletons.items():
        for retarget in ["structure", "capture"]:
            path = out / f"bind-{name}-{retarget}" / "plant.usda"
            if not path.is_file() or path.stat().st_mtime < pathlib.Path(windcap).stat().st_mtime:
                run(windcap, "bind", "--skeleton", sk, "--mesh", out / "tree.obj", "--out", path, "--retarget", retarget)
            rows[name, retarget] = measure_one_piece(path, out)
    return rows


def main_one_piece(args, sks, plants):
    """`plants`: each one-piece plant's name and folder."""
    print("| plant | skeleton | stalk p99 | wood stretch p99 | foot | crown p95 (capture's) | pivots found "
          "| bones off axis p90 |")
    print("|---|---|---|---|---|---|---|---|")
    for label, folder in plants:
        rows = one_piece(args.windcap, folder, sks)
        for name in sks:
            o, c = rows[name, "structure"], rows[name, "capture"]
            print(f"| {label} | {name} | {100 * o['stalk_p99']:.2f}% | {100 * o['wood_stretch_p99']:.1f}% | "
                  f"{100 * o['foot']:.2f}% | {100 * o['crown_p95']:.1f}% ({100 * c['crown_p95']:.1f}%) | "
                  f"{100 * o['pivots_found']:.0f}% | {100 * o['bone_off_p90']:.2f}% |", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default=ROOT / "target" / "release" / "windcap", type=pathlib.Path)
    ap.add_argument("--out", default=ROOT / "target" / "wholeness", type=pathlib.Path)
    ap.add_argument("--seeds", nargs="*", type=int, default=[1, 2])
    ap.add_argument("--presets", nargs="*", default=PRESETS)
    ap.add_argument("--skeletons", nargs="*", default=["default", "tree.avi"])
    ap.add_argument("--welded", action="store_true", help="weld each plant's wood into one piece first")
    ap.add_argument("--blender", action="store_true",
                    help="plants made in Blender instead, wood in one piece, each preset at each seed")
    args = ap.parse_args()
    sks = skeletons(args.windcap, args.out, args.skeletons)
    plants = [(p, s) for p in args.presets for s in args.seeds] + [c for c in ISSUE + TESTS if c[0] in args.presets]
    if args.blender:
        made = [(f"{p} {seed}", blender_plant(args.out, p, seed)) for p in BLENDER_PRESETS for seed in args.seeds]
        return main_one_piece(args, sks, made)
    if args.welded:
        return main_one_piece(args, sks, [(f"{p} {seed}", welded(plant(args.out, p, seed))) for p, seed in plants])
    print("| plant | skeleton | points | branches | parting p99 (record) | windcap's parting | stretch p99 | foot "
          "| motion p95 | branches moving |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    whole = {name: 0 for name in sks}
    for preset, seed in plants:
        folder = plant(args.out, preset, seed)
        for name, sk in sks.items():
            ours, counts = bind(args.windcap, folder, name, sk)
            w = counts["wholeness"]
            whole[name] += ours["separation_p99"] <= PARTING
            print(f"| {preset} {seed} | {name} | {counts['points']} | {counts['branches']} | "
                  f"{100 * ours['separation_p99']:.2f}% | {100 * w['separation_p99']:.2f}% | "
                  f"{100 * ours['stretch_p99']:.2f}% | {100 * ours['foot']:.2f}% | {100 * ours['motion_p95']:.1f}% | "
                  f"{100 * w['branches_moving']:.0f}% |", flush=True)
    for name, n in whole.items():
        print(f"{name}: {n} of {len(plants)} plants part by {100 * PARTING:.1f}% of the height or less (p99)")


if __name__ == "__main__":
    main()
