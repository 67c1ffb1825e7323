//! The analytic hard-shadow bake against the sampled bake at equal accuracy, in the same
//! run: real scenes on a ground plane under a sun. Per scene: the paper's Table 1 columns
//! (polys, time, shadow-mesh size, ESL, dESL), errors against the ground truth at random
//! points, output triangles per input triangle, peak memory, and the sampled bake on a
//! uniformly subdivided mesh (`--subdivide` 0…) with its error and time.
//!
//! `cargo bench --bench analytic [-- --json]`. `EPSBAKE_BENCH_RUNS` (default 3; medians);
//! `EPSBAKE_BENCH_QUICK=1`: one run of one small fixture (CI smoke run). Each scene runs in
//! a child process so its peak memory (VmHWM) is its own.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use epsbake::accel::Bvh;
use epsbake::geom::DVec3;
use epsbake::reference::truth::{compare, ErrorReport};
use epsbake::scene::Scene;
use epsbake::{BakeOptions, Method, NoProgress};

const TRUTH_POINTS: usize = 20_000;

use common::median;

fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

fn cases(root: &Path, quick: bool) -> Vec<(&'static str, PathBuf, bool)> {
    let scenes = root.join("../shared/scenes");
    let mut v = vec![(
        "box_on_plane",
        root.join("fixtures/box_on_plane.glb"),
        false,
    )];
    if !quick {
        v.push((
            "bunny + ground",
            scenes.join("stanford-bunny/bun_zipper.glb"),
            true,
        ));
        v.push((
            "dandelion + ground",
            scenes.join("polyhaven-dandelion_01/dandelion_01.gltf"),
            true,
        ));
        v.push((
            "2CylinderEngine + ground",
            scenes.join("2CylinderEngine/2CylinderEngine.glb"),
            true,
        ));
        v.push((
            "cube_of_cubes (10³)",
            root.join("fixtures/cube_of_cubes.glb"),
            false,
        ));
    }
    v
}

fn error_of(
    scene: &Scene,
    bake: &epsbake::Bake,
    primitives: &[epsbake::baked::BakedPrimitive],
) -> ErrorReport {
    let bvh = Bvh::build(&bake.plan.occluder_triangles(scene));
    compare(
        scene,
        primitives,
        &bake.lights,
        0,
        &bvh,
        &bake.tolerance,
        64,
        TRUTH_POINTS,
        3.0 * bake.tolerance.eps,
        7,
    )
}

fn output_triangles(scene: &Scene, bake: &epsbake::Bake) -> usize {
    bake.primitives
        .iter()
        .map(|b| match &b.geometry {
            epsbake::baked::BakedGeometry::Original { .. } => {
                scene.instances[b.instance].triangles.len()
            }
            epsbake::baked::BakedGeometry::Refaceted { triangles, .. } => triangles.len(),
        })
        .sum()
}

fn run_case(name: &str, path: &Path, ground: bool, runs: usize, quick: bool) -> serde_json::Value {
    let mut scene = epsbake::scene::load(path).expect("load");
    if ground {
        scene = epsbake::scene::with_ground_plane(scene, 3.0).expect("ground");
    }
    let input_tris: usize = scene.instances.iter().map(|i| i.triangles.len()).sum();
    let sun = DVec3::new(0.3, -1.0, 0.2);
    let mut opts = BakeOptions {
        method: Method::Analytic,
        suns: vec![sun],
        scene_lights: false,
        ..Default::default()
    };
    let (mut times, mut prepare, mut visibility, mut shade) = (vec![], vec![], vec![], vec![]);
    let mut bake: Option<epsbake::Bake> = None;
    // The peak of one bake, as the CLI's process sees it: after the first run. Later runs in
    // the same process add what the allocator kept of the earlier ones (its per-thread
    // arenas): 0.83–0.88 KB per triangle on the bunny against 0.67 for one bake (2026-12-14).
    let mut first_peak = 0;
    for run in 0..runs {
        // Drop the previous run's result first, so the peak is that of one bake.
        drop(bake.take());
        let t = Instant::now();
        let b = epsbake::bake(&scene, &opts, &NoProgress).expect("analytic bake");
        times.push(t.elapsed().as_secs_f64());
        let a = b.analytic.expect("analytic stats");
        prepare.push(b.prepare_s);
        visibility.push(a.visibility_s);
        shade.push(a.refacet_shade_s);
        bake = Some(b);
        if run == 0 {
            first_peak = peak_rss_kib();
        }
    }
    let bake = bake.expect("one run");
    let analytic_s = median(times);
    let stats = bake.analytic.expect("analytic stats");
    // Before the truth comparison, which builds structures of its own.
    let peak = peak_rss_kib();
    let err = error_of(&scene, &bake, &bake.primitives);
    // The same, per receiving node (the asset and the ground separately).
    let mut per_receiver = serde_json::Map::new();
    let mut names: Vec<&str> = bake
        .primitives
        .iter()
        .map(|b| scene.instances[b.instance].node_name.as_str())
        .collect();
    names.sort_unstable();
    names.dedup();
    for name in names {
        let prims: Vec<_> = bake
            .primitives
            .iter()
            .filter(|b| scene.instances[b.instance].node_name == name)
            .cloned()
            .collect();
        let e = error_of(&scene, &bake, &prims);
        per_receiver.insert(name.to_string(), serde_json::json!(e.mean_abs_error));
    }
    let out_tris = output_triangles(&scene, &bake);

    // The sampled bake at increasing subdivision, until it is as accurate as the analytic.
    opts.method = Method::Sampled;
    let mut sampled = Vec::new();
    let max_level = if quick { 1 } else { 4 };
    for level in 0..=max_level {
        opts.sampled.subdivide = level;
        let t = Instant::now();
        let b = epsbake::bake(&scene, &opts, &NoProgress).expect("sampled bake");
        let s = t.elapsed().as_secs_f64();
        let e = error_of(&scene, &b, &b.primitives);
        let tris = output_triangles(&scene, &b);
        sampled.push(
            serde_json::json!({"subdivide": level, "time_s": s, "mean_abs_error": e.mean_abs_error,
            "misclassified_area": e.misclassified_area, "output_triangles": tris}),
        );
        if e.mean_abs_error <= err.mean_abs_error || tris > 20 * input_tris.max(out_tris) {
            break;
        }
    }
    serde_json::json!({
        "case": name, "input_triangles": input_tris, "runs": runs,
        "analytic_time_s": analytic_s, "prepare_s": median(prepare), "visibility_s": median(visibility),
        "refacet_shade_s": median(shade),
        "output_triangles": out_tris, "output_per_input": out_tris as f64 / input_tris as f64,
        "silhouette_edges": stats.visibility.silhouette_edges, "esl": stats.visibility.esls,
        "desl": stats.visibility.degenerate_esls, "swaths": stats.visibility.swaths,
        "mface": stats.visibility.multi_face_blocks,
        "segments": stats.visibility.discontinuity_segments, "faces_split": stats.faces_split,
        "refacet_failed": stats.faces_refacet_failed,
        "mean_abs_error": err.mean_abs_error, "p95_abs_error": err.p95_abs_error,
        "misclassified_area": err.misclassified_area, "misclassified_far": err.misclassified_far,
        "far_points": err.far_points, "peak_rss_kib": first_peak, "peak_rss_kib_all_runs": peak,
        "mean_abs_error_per_receiver": per_receiver,
        "peak_bytes_per_input_triangle": first_peak as f64 * 1024.0 / input_tris as f64,
        "peak_bytes_per_input_triangle_all_runs": peak as f64 * 1024.0 / input_tris as f64,
        "sampled": sampled,
    })
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let common::Settings { quick, runs, json } = common::Settings::from_env(3);
    let args: Vec<String> = std::env::args().collect();
    let all = cases(root, quick);
    if let Some(i) = args
        .iter()
        .position(|a| a == "--case")
        .and_then(|p| args.get(p + 1))
        .and_then(|v| v.parse::<usize>().ok())
    {
        let (name, path, ground) = &all[i];
        println!("{}", run_case(name, path, *ground, runs, quick));
        return;
    }
    let exe = std::env::current_exe().expect("own path");
    if !json {
        println!(
            "{:<26} {:>7} {:>8} {:>6} {:>6} {:>6} {:>7} {:>6} {:>6} {:>8} {:>7} {:>7} {:>7} {:>7} {:>9} {:>6} | sampled at equal error: K, s, tris, err",
            "scene (median)", "polys", "analytic", "ESL", "dESL", "swaths", "mface", "segs", "split", "smesh", "prep", "vis", "shade",
            "peak/tri", "mean err", "ratio"
        );
    }
    for i in 0..all.len() {
        let out = Command::new(&exe)
            .args(["--case", &i.to_string()])
            .output()
            .expect("child");
        let line = String::from_utf8_lossy(&out.stdout);
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line.trim()) else {
            eprintln!("case {i} failed: {}", String::from_utf8_lossy(&out.stderr));
            std::process::exit(1);
        };
        if json {
            println!("{v}");
            continue;
        }
        let sampled = v["sampled"].as_array().cloned().unwrap_or_default();
        let last = sampled.last().cloned().unwrap_or_default();
        let ratio =
            last["time_s"].as_f64().unwrap_or(0.0) / v["analytic_time_s"].as_f64().unwrap_or(1.0);
        println!(
            "{:<26} {:>7} {:>7.3}s {:>6} {:>6} {:>6} {:>7} {:>6} {:>6} {:>8} {:>6.3}s {:>6.3}s {:>6.3}s {:>6.2}KB {:>9.5} {:>6.2} | K={} {:.3}s {} {:.5}",
            v["case"].as_str().unwrap_or(""),
            v["input_triangles"].as_u64().unwrap_or(0),
            v["analytic_time_s"].as_f64().unwrap_or(0.0),
            v["esl"].as_u64().unwrap_or(0),
            v["desl"].as_u64().unwrap_or(0),
            v["swaths"].as_u64().unwrap_or(0),
            v["mface"].as_u64().unwrap_or(0),
            v["segments"].as_u64().unwrap_or(0),
            v["faces_split"].as_u64().unwrap_or(0),
            v["output_triangles"].as_u64().unwrap_or(0),
            v["prepare_s"].as_f64().unwrap_or(0.0),
            v["visibility_s"].as_f64().unwrap_or(0.0),
            v["refacet_shade_s"].as_f64().unwrap_or(0.0),
            v["peak_bytes_per_input_triangle"].as_f64().unwrap_or(0.0) / 1024.0,
            v["mean_abs_error"].as_f64().unwrap_or(0.0),
            ratio,
            last["subdivide"],
            last["time_s"].as_f64().unwrap_or(0.0),
            last["output_triangles"].as_u64().unwrap_or(0),
            last["mean_abs_error"].as_f64().unwrap_or(0.0),
        );
    }
}
