#!/usr/bin/env bash
# windcap's whole test suite on a fresh machine: installs what the tests need when it is
# missing (Debian packages: ffmpeg, POV-Ray, node, Slurm and munge, Chromium; a Python virtual environment in .venv with the
# oracles and Mitsuba 3; real footage from Debian's opencv-doc), builds
# once in release mode, then runs the Rust tests and the Python oracle tests. With
# WINDCAP_BLENDER_TESTS=1 it also checks that Blender (PyPI bpy, a large download, in its own
# Python 3.11 environment .venv-blender) imports the demo's skeleton.usda and deforms bound plants
# (USD and glTF) as UsdSkel does (tools/tests/test_blender.py), and rebuilds the kept photoreal
# shot's truth (tools/tests/test_photoreal.py). Last it runs every fuzz
# target for WINDCAP_FUZZ_SECONDS (default 15) through tools/fuzz.sh.
set -euo pipefail
cd "$(dirname "$0")/.."

sudo=""
[[ $(id -u) -eq 0 ]] || sudo="sudo"

packages=()
command -v ffmpeg >/dev/null && command -v ffprobe >/dev/null || packages+=(ffmpeg)
python3 -c "import venv, ensurepip" 2>/dev/null || packages+=(python3-venv)
command -v node >/dev/null && command -v npm >/dev/null || packages+=(nodejs npm)
command -v povray >/dev/null || packages+=(povray)
[[ -x /usr/bin/time ]] || packages+=(time)
# A throw-away single-node Slurm cluster for the farm tests (tools/tests/test_slurm.py).
# Headless Chromium loads the batch summary page (tools/tests/test_batch.py).
for tool in slurmctld:slurmctld slurmd:slurmd sbatch:slurm-client munged:munge chromium:chromium; do
  command -v "${tool%%:*}" >/dev/null || packages+=("${tool#*:}")
done
if ((${#packages[@]})); then
  echo "tools/test.sh: installing Debian packages: ${packages[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${packages[@]}" >/dev/null
fi

# Real footage no one here made: OpenCV's sample clip of a tree in wind, from the Debian package
# opencv-doc (only that file is kept, under target/real-footage/).
footage=target/real-footage
if [[ ! -f $footage/tree.avi ]]; then
  echo "tools/test.sh: fetching the real footage (Debian opencv-doc's tree.avi) into $footage"
  mkdir -p "$footage/unpack"
  if ! (cd "$footage/unpack" && apt-get download -qq opencv-doc 2>/dev/null); then
    $sudo apt-get update -qq
    (cd "$footage/unpack" && apt-get download -qq opencv-doc)
  fi
  dpkg-deb -x "$footage"/unpack/opencv-doc_*.deb "$footage/unpack/root"
  cp "$footage/unpack/root/usr/share/doc/opencv-doc/examples/data/tree.avi" "$footage/tree.avi"
  rm -rf "$footage/unpack"
fi
export WINDCAP_REAL_FOOTAGE="$PWD/$footage"

stamp=.venv/.requirements-test.txt
if [[ ! -x .venv/bin/python ]] || ! cmp -s tools/requirements-test.txt "$stamp"; then
  echo "tools/test.sh: preparing .venv with tools/requirements-test.txt"
  python3 -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -r tools/requirements-test.txt
  cp tools/requirements-test.txt "$stamp"
fi

# The Khronos glTF validator (npm gltf-validator), pinned by tools/gltf/package-lock.json.
if [[ ! -d tools/gltf/node_modules/gltf-validator ]]; then
  echo "tools/test.sh: installing the glTF validator into tools/gltf/node_modules"
  npm ci --silent --prefix tools/gltf
fi

# ez-tree (npm @dgreenheck/ez-tree, with three.js), a plant generator windcap did not write, for
# the bind tests' third-party plants (tools/tests/test_wholeness.py), pinned by tools/plants/package-lock.json.
if [[ ! -d tools/plants/node_modules/@dgreenheck/ez-tree ]]; then
  echo "tools/test.sh: installing ez-tree into tools/plants/node_modules"
  npm ci --silent --prefix tools/plants
fi

cargo build --release --locked --all-targets
cargo test --release --locked
# Blender (opt-in): its environment first, so the oracle tests below include tools/tests/test_blender.py.
if [[ "${WINDCAP_BLENDER_TESTS:-}" == 1 ]]; then
  if [[ ! -x .venv-blender/bin/python ]] || ! .venv-blender/bin/python -c "import bpy" 2>/dev/null; then
    echo "tools/test.sh: preparing .venv-blender with bpy 5.0 (Python 3.11)"
    python3.11 -m venv .venv-blender
    .venv-blender/bin/python -m pip install -q "bpy==5.0.*"
  fi
fi
WINDCAP="$PWD/target/release/windcap" .venv/bin/python -m pytest -q tools/tests

# Every fuzz target briefly (tools/fuzz.sh installs cargo-fuzz when it is missing);
# WINDCAP_FUZZ_SECONDS=0 leaves it out, a larger number fuzzes longer.
fuzz_seconds="${WINDCAP_FUZZ_SECONDS:-15}"
if [[ "$fuzz_seconds" != 0 ]]; then
  tools/fuzz.sh "$fuzz_seconds"
fi

if [[ "${WINDCAP_BLENDER_TESTS:-}" == 1 ]]; then
  blender_out="$(mktemp -d)"
  trap 'rm -rf "$blender_out"' EXIT
  target/release/windcap demo --out "$blender_out" >/dev/null
  .venv-blender/bin/python tools/blender_check.py "$blender_out/skeleton.usda" "$blender_out/skeleton.json"
fi
