#!/usr/bin/env bash
# The speed-for-accuracy benchmark: `epsbake sweep` over the committed fixtures and the real
# scenes of ../shared/scenes, then BENCHMARKS.md (tables) and docs/bench/ (plots, error maps)
# from the sweeps' JSON. Full run: release build, a few minutes.
#
# EPSBAKE_BENCH_QUICK=1: one small fixture with few truth points, debug build, written to a
# temporary directory (the CI smoke run in scripts/test.sh, a few seconds).
set -euo pipefail
cd "$(dirname "$0")/.."

scenes=../shared/scenes
sun=(--no-scene-lights --ground-plane --sun 0.3,-1,0.2)
eps=(--epsilon-rel 1e-5,1e-4,1e-3)
# Area-light scenes: the analytic bake at each shading tolerance too (hard-light scenes keep
# the default; a list would collapse to one value there anyway).
tol=(--tolerance 0.04,0.01,0.005)
# Area-light truth: 4,096 rays per point (at 256 its noise, ~0.005 mean, was larger than the
# analytic bake's error, so the tables judged the truth, not the bakes).

if [[ "${EPSBAKE_BENCH_QUICK:-}" == 1 ]]; then
  cargo build --quiet --bin epsbake --example benchmarks_md
  bin=target/debug/epsbake
  md_tool=target/debug/examples/benchmarks_md
  out=$(mktemp -d)
  trap 'rm -rf "$out"' EXIT
  md="$out/BENCHMARKS.md"
  docs="$out/docs"
  truth=(--truth-points 2000 --map-cells 2000 --runs 1)
  cases=("box_on_plane|box on plane|fixtures/box_on_plane.glb|--subdivide-levels 0,1")
else
  cargo build --release --quiet --bin epsbake --example benchmarks_md
  bin=target/release/epsbake
  md_tool=target/release/examples/benchmarks_md
  out=target/bench-sweep
  md=BENCHMARKS.md
  docs=docs/bench
  truth=(--truth-points 20000 --map-cells 40000 --runs 3)
  cases=(
    "box_on_plane|box on plane (fixture)|fixtures/box_on_plane.glb|--subdivide-levels 0,1,2,3,4"
    "cube_of_cubes|cube of cubes 10³ (fixture)|fixtures/cube_of_cubes.glb|--subdivide-levels 0,1,2"
    "rect_light|rect light over plane (fixture, area light)|fixtures/rect_light_over_plane.glb|--subdivide-levels 0,1,2,3 --truth-rays 4096 ${tol[*]}"
    "bunny|bunny + ground|$scenes/stanford-bunny/bun_zipper.glb|${sun[*]} --subdivide-levels 0,1,2,3"
    "dandelion|dandelion + ground|$scenes/polyhaven-dandelion_01/dandelion_01.gltf|${sun[*]} --subdivide-levels 0,1,2,3"
    "cactus|cactus_tall + ground|$scenes/kenney-nature/cactus_tall.glb|${sun[*]} --subdivide-levels 0,1,2,3,4"
    "engine|2CylinderEngine + ground|$scenes/2CylinderEngine/2CylinderEngine.glb|${sun[*]} --subdivide-levels 0,1,2"
    "cornell|Cornell box, sun through the open front|$scenes/CornellBox-Original/CornellBox-Original.glb|--sun 0.2,-0.6,-1 --subdivide-levels 0,1,2,3,4"
    "cornell_emissive|Cornell box, its ceiling light (emissive, area light)|$scenes/CornellBox-Original/CornellBox-Original.glb|--emissive-lights --no-scene-lights --subdivide-levels 0,1,2,3 --truth-rays 4096 ${tol[*]}"
  )
fi

specs=()
for c in "${cases[@]}"; do
  IFS='|' read -r name title input flags <<<"$c"
  # shellcheck disable=SC2086 # flags are words
  args=(sweep "$input" $flags "${eps[@]}" "${truth[@]}" --out "$out/$name")
  echo "== $title" >&2
  "$bin" "${args[@]}"
  specs+=("$name|$title|epsbake ${args[*]/#$out\//DIR/}")
done
if [[ "${EPSBAKE_BENCH_QUICK:-}" != 1 ]]; then
  # A picture of the analytic result: the bunny's shadow, re-facetization drawn.
  "$bin" bake "$scenes/stanford-bunny/bun_zipper.glb" -o "$out/bunny_analytic.glb" --method analytic \
    "${sun[@]}" -q
  mkdir -p "$docs"
  "$bin" preview "$out/bunny_analytic.glb" -o "$docs/bunny_preview.png" --edges --width 640 --height 480 \
    --camera eye=0.2,0.25,0.3,target=-0.01,0.07,0,fov=40 -q
fi
"$md_tool" "$out" "$md" "$docs" "${specs[@]}"
echo "wrote $md" >&2
