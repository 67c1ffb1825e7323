#!/usr/bin/env bash
# Fuzzes load + analytic bake + write + reload (fuzz/fuzz_targets/load_bake.rs) with
# cargo-fuzz (libFuzzer, nightly). Not part of CI (scripts/test.sh): a budget run.
#
#   scripts/fuzz.sh [SECONDS]   (default 1500: 25 minutes, one job)
#
# Needs `cargo install cargo-fuzz` and a nightly toolchain (`rustup toolchain install
# nightly`). The corpus starts from the small fixtures (under 10 KB) and a few small
# third-party scenes in ../shared/scenes, and is kept in fuzz/corpus/ between runs;
# crashes land in fuzz/artifacts/load_bake/. Reproduce one with
#   cargo +nightly fuzz run load_bake fuzz/artifacts/load_bake/crash-…
# and turn it into a test in tests/integration/hostile.rs.
set -euo pipefail
cd "$(dirname "$0")/.."
budget="${1:-1500}"
corpus=fuzz/corpus/load_bake
mkdir -p "$corpus"
find fixtures -name '*.glb' -size -10k -exec cp -n {} "$corpus"/ \;
for f in Box-legacy/Box.gltf BoxTextured/BoxTextured.glb blenderio-04_lights/04_lights.glb \
         kenney-nature/cactus_short.glb CornellBox-Original/CornellBox-Original.glb; do
  [ -f "../shared/scenes/$f" ] && cp -n "../shared/scenes/$f" "$corpus"/ || true
done
cd fuzz
exec cargo +nightly fuzz run -O load_bake "corpus/load_bake" -- \
  -max_total_time="$budget" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
  -max_len=65536 -print_final_stats=1
