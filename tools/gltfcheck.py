"""The Khronos glTF validator (npm gltf-validator, in tools/gltf/node_modules) over GLB files:
`issues(path, ...)` lists every error and warning it reports, empty for a clean file."""

import json
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[1]


def issues(*paths):
    """The validator's errors and warnings on `paths`, one line each, its counts first."""
    result = subprocess.run(["node", str(ROOT / "tools" / "gltf" / "validate.mjs"), *map(str, paths)],
                            capture_output=True, text=True)
    found = []
    for line in result.stdout.splitlines():
        if line.startswith("{"):
            counts = json.loads(line)
            if counts["errors"] or counts["warnings"]:
                found.append(line)
        else:
            found.append(line.strip())
    if result.returncode not in (0, 1) or (result.returncode == 1 and not found):
        found.append(f"the validator failed: {result.stderr.strip()}")
    return found
