#!/usr/bin/env bash
# The project's test command (the README's, and what CI runs): installs the Khronos glTF
# validator the tests call, checks formatting and lints, runs every test, and runs the quick
# version of each benchmark so none of them can rot.
set -euo pipefail
cd "$(dirname "$0")/.."

command -v node >/dev/null || { echo "test.sh: node (Node.js) is needed for the glTF validator" >&2; exit 1; }
npm ci --prefix tools/validator --no-audit --no-fund --loglevel=error

cargo fmt --check
cargo clippy --all-targets -- -D warnings
cargo test
EPSBAKE_BENCH_QUICK=1 cargo bench --bench foundation
EPSBAKE_BENCH_QUICK=1 cargo bench --bench bake
EPSBAKE_BENCH_QUICK=1 cargo bench --bench analytic
EPSBAKE_BENCH_QUICK=1 scripts/benchmarks.sh
EPSBAKE_BENCH_QUICK=1 cargo bench --bench soft
