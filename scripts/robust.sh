#!/usr/bin/env bash
# The robustness runs that are too slow or too red for CI (see ROBUSTNESS.md):
#   1. the ignored tests: known failures of the analytic core, each with its reproducer,
#      and the full 2CylinderEngine case;
#   2. the property tests with more cases and other seeds than CI's 48 from seed 6.
# Exit status is non-zero while any of them fails: that is the list to fix.
#
#   scripts/robust.sh [CASES] [SEEDS…]   (default 400 cases, seeds 1 2 3 4 5)
set -uo pipefail
cd "$(dirname "$0")/.."
cases="${1:-400}"
shift || true
seeds=("${@:-1 2 3 4 5}")
status=0
echo "== ignored tests (known failures) =="
cargo test --test integration -- --ignored robust:: properties:: || status=1
for seed in ${seeds[*]}; do
  echo "== properties, seed $seed, $cases cases =="
  EPSBAKE_PROPTEST_SEED="$seed" EPSBAKE_PROPTEST_CASES="$cases" \
    cargo test --test integration -- properties:: || status=1
done
exit $status
