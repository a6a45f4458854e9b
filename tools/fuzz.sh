#!/usr/bin/env bash
# Runs every fuzz target in fuzz/ for SECONDS seconds each (default 30), on the stable
# toolchain and without a sanitizer (`cargo fuzz run -s none`; AddressSanitizer needs nightly,
# or RUSTC_BOOTSTRAP=1 with `-s address`). Installs cargo-fuzz when it is missing. Each
# target's seed corpus (fuzz/corpus/TARGET, not kept in git) starts from windcap's own outputs:
# a synthetic clip's frames, its tracks, hierarchy and skeleton files, a small mesh in every
# format. A crash stops the script with libFuzzer's report and the input under
# fuzz/artifacts/TARGET/; each one found becomes a regression test in tests/hardening.rs.
#
#   tools/fuzz.sh [SECONDS] [TARGET ...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
shift || true

if ! command -v cargo-fuzz >/dev/null 2>&1; then
    echo "tools/fuzz.sh: installing cargo-fuzz"
    cargo install cargo-fuzz --locked --version 0.13.2
fi
cargo build --release --locked --quiet
windcap="$PWD/target/release/windcap"

seeds="$(mktemp -d)"
trap 'rm -rf "$seeds"' EXIT
corpus() { mkdir -p "fuzz/corpus/$1"; cp "${@:2}" "fuzz/corpus/$1/"; }
"$windcap" synth --out "$seeds/s" --width 64 --height 48 --frames 6 --background-frames 3 >/dev/null
"$windcap" track "$seeds/s/frames" --background "$seeds/s/background" --out "$seeds/t" --features 12 >/dev/null
"$windcap" cluster "$seeds/t/tracks.json" --out "$seeds/c" --groups 2 >/dev/null
"$windcap" skeleton "$seeds/t/tracks.json" --hierarchy "$seeds/c/hierarchy.json" --out "$seeds/k" >/dev/null
"$windcap" synth-mesh --out "$seeds/m" --triangles 1000 --levels 2 >/dev/null
"$windcap" synth-mesh --out "$seeds/mi" --triangles 1000 --levels 2 --instanced-leaves >/dev/null
cp "$seeds/mi/shrub.usda" "$seeds/mi/instanced.usda"
printf '{"format": "windcap-plane-edits", "version": 1, "frame": 2, "edits": [{"joint": "trunk", "angle_deg": 30}]}\n' \
    > "$seeds/edits.json"
corpus mesh_obj "$seeds/m/shrub.obj"
corpus mesh_gltf "$seeds/m/shrub.glb"
corpus mesh_ply "$seeds/m/shrub.ply"
corpus usd "$seeds/m/shrub.usda" "$seeds/mi/instanced.usda" "$seeds/k/skeleton.usda"
corpus json "$seeds/t/tracks.json" "$seeds/c/hierarchy.json" "$seeds/k/skeleton.json" "$seeds/edits.json"
corpus image "$seeds/s/frames/frame.0000.png"
if command -v ffmpeg >/dev/null 2>&1; then
    ffmpeg -loglevel error -y -i "$seeds/s/frames/frame.0000.png" "$seeds/frame.jpg"
    corpus image "$seeds/frame.jpg"
fi
if command -v povray >/dev/null 2>&1; then
    "$windcap" bind --skeleton "$seeds/k/skeleton.usda" --mesh "$seeds/m/shrub.glb" --out "$seeds/b/plant.usda" >/dev/null
    corpus usd "$seeds/b/plant.usda"
    "$windcap" render "$seeds/b/plant.usda" --renderer povray --frames 1001-1001 --resolution 16x12 --spp 1 \
        --discard-scenes --out "$seeds/r" >/dev/null
    corpus image "$seeds/r/frame.1001.exr"
fi

targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    mapfile -t targets < <(cd fuzz && cargo fuzz list)
fi
log="$seeds/fuzz.log"
for target in "${targets[@]}"; do
    echo "tools/fuzz.sh: $target for ${seconds} s"
    if ! (cd fuzz && cargo fuzz run -s none "$target" "corpus/$target" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=4096 -print_final_stats=1) >"$log" 2>&1; then
        grep -v '^#' "$log" | tail -n 60
        echo "tools/fuzz.sh: $target failed; its input is in fuzz/artifacts/$target/" >&2
        exit 1
    fi
    grep -E '^(Done|stat::number_of_executed_units|stat::peak_rss_mb)' "$log"
done
echo "tools/fuzz.sh: ${#targets[@]} targets, ${seconds} s each, no crash"
