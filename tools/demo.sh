#!/usr/bin/env bash
# windcap's demo on a fresh machine: installs what the demo's last stage renders with when it is
# missing (POV-Ray, Debian `povray`), builds windcap, and runs `windcap demo` into demo_out/.
# `windcap demo` itself still runs every other stage without POV-Ray, and says how to install it.
set -euo pipefail
cd "$(dirname "$0")/.."
sudo=""
[[ $(id -u) -eq 0 ]] || sudo="sudo"
if ! command -v povray >/dev/null; then
  echo "tools/demo.sh: installing POV-Ray (Debian povray)"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends povray >/dev/null
fi
cargo run --release --locked -- demo --out demo_out "$@"
