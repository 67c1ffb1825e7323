//! Analytic soft shadows against the sampled bake, in the same run: the rect-light
//! fixture, the Cornell box under its emissive ceiling (`--emissive-lights`), the bunny on a
//! ground plane under a 0.12 m rect light, and the dandelion under a 0.5° soft sun. Per case
//! and `--tolerance`: time (visibility, shade + refine), output triangles, exact evaluations,
//! mean error against the truth (many rays per point at random points on the receivers);
//! then the sampled bake on a uniformly subdivided mesh (`--subdivide` 0…) until it is as
//! accurate, with its time and triangles.
//!
//! `cargo bench --bench soft [-- --json]`. `EPSBAKE_BENCH_RUNS` (default 3; medians);
//! `EPSBAKE_BENCH_QUICK=1`: one run of the rect fixture with fewer truth rays (CI smoke run);
//! `EPSBAKE_BENCH_ONLY=TEXT`: only the cases whose name contains TEXT;
//! `EPSBAKE_BENCH_MAX_SUBDIVIDE=K`: the sampled baseline stops at `--subdivide K` at most
//! (the bunny's K=3 alone takes many minutes);
//! `EPSBAKE_BENCH_AREA_EVENTS=ev|edges|all`: the analytic bakes with `--area-events`, the
//! EV events alone (`ev`), with the VE wedges (`edges`), and with the EEE swaths (`all`).

mod common;

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;

use epsbake::accel::Bvh;
use epsbake::baked::{BakedGeometry, BakedPrimitive};
use epsbake::geom::DVec3;
use epsbake::reference::truth::compare;
use epsbake::scene::emitters::AreaLightSpec;
use epsbake::scene::Scene;
use epsbake::visibility::area::AreaEvents;
use epsbake::{BakeOptions, Method, NoProgress};

use common::median;

struct Case {
    name: &'static str,
    path: &'static str,
    ground: bool,
    setup: fn(&Scene, &mut BakeOptions),
    tolerances: &'static [f64],
    /// Largest `--subdivide` of the sampled baseline.
    max_subdivide: u32,
}

/// Truth: `points` random points, `rays` per point, in parallel chunks (fixed seeds).
fn mean_error(
    scene: &Scene,
    bake: &epsbake::Bake,
    prims: &[BakedPrimitive],
    points: usize,
    rays: u32,
) -> f64 {
    let bvh = Bvh::build(&bake.plan.occluder_triangles(scene));
    let chunks = 16;
    let r: Vec<(f64, usize)> = (0..chunks)
        .into_par_iter()
        .map(|k| {
            let e = compare(
                scene,
                prims,
                &bake.lights,
                0,
                &bvh,
                &bake.tolerance,
                rays,
                points / chunks,
                0.0,
                1000 + k as u64,
            );
            (e.mean_abs_error * e.points as f64, e.points)
        })
        .collect();
    let (sum, n) = r.iter().fold((0.0, 0), |(s, n), (e, p)| (s + e, n + p));
    sum / n.max(1) as f64
}

fn triangles(scene: &Scene, bake: &epsbake::Bake) -> usize {
    bake.primitives
        .iter()
        .map(|b| match &b.geometry {
            BakedGeometry::Original { .. } => scene.instances[b.instance].triangles.len(),
            BakedGeometry::Refaceted { triangles, .. } => triangles.len(),
        })
        .sum()
}

/// A 0.12 m square light facing down, 0.3 m above the asset's top, a little off centre.
fn bunny_light(scene: &Scene, opts: &mut BakeOptions) {
    let b = scene.instances[0]
        .positions
        .iter()
        .fold(epsbake::geom::Aabb::EMPTY, |mut a, p| {
            a.extend(*p);
            a
        });
    let c = b.center() + scene.origin;
    opts.area_lights = vec![AreaLightSpec {
        position: Some(DVec3::new(
            c.x + 0.03,
            b.max.y + scene.origin.y + 0.3,
            c.z + 0.02,
        )),
        normal: Some(DVec3::NEG_Y),
        width: Some(0.12),
        height: Some(0.12),
        up: None,
        intensity: 1.0,
    }];
    opts.scene_lights = false;
}

fn cases(quick: bool) -> Vec<Case> {
    let mut v = vec![Case {
        name: "rect fixture",
        path: "fixtures/rect_light_over_plane.glb",
        ground: false,
        setup: |_, _| {},
        tolerances: if quick {
            &[0.01]
        } else {
            &[0.04, 0.02, 0.01, 0.005]
        },
        max_subdivide: if quick { 1 } else { 5 },
    }];
    if !quick {
        v.push(Case {
            name: "Cornell box (emissive)",
            path: "../shared/scenes/CornellBox-Original/CornellBox-Original.glb",
            ground: false,
            setup: |_, o| {
                o.emissive_lights = true;
                o.scene_lights = false;
            },
            tolerances: &[0.02, 0.01, 0.005],
            max_subdivide: 5,
        });
        v.push(Case {
            name: "bunny + ground, rect",
            path: "../shared/scenes/stanford-bunny/bun_zipper.glb",
            ground: true,
            setup: bunny_light,
            tolerances: &[0.02, 0.01, 0.005],
            max_subdivide: 3,
        });
        v.push(Case {
            name: "dandelion + ground, sun 0.5°",
            path: "../shared/scenes/polyhaven-dandelion_01/dandelion_01.gltf",
            ground: true,
            setup: |_, o| {
                o.suns = vec![DVec3::new(0.3, -1.0, 0.2)];
                o.sun_angle_deg = 0.5;
                o.scene_lights = false;
            },
            tolerances: &[0.01],
            max_subdivide: 2,
        });
    }
    v
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let common::Settings { quick, runs, json } = common::Settings::from_env(3);
    let (points, rays) = if quick { (800, 256) } else { (4000, 4096) };
    if !json {
        println!(
            "{:<30} {:>6} {:>7} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9}",
            "case (median)",
            "tol",
            "in tris",
            "time s",
            "vis s",
            "shade s",
            "out tris",
            "evals",
            "mean err"
        );
    }
    // `EPSBAKE_BENCH_ONLY=TEXT`: only the cases whose name contains TEXT.
    let only = std::env::var("EPSBAKE_BENCH_ONLY").unwrap_or_default();
    let subdivide_cap: u32 = std::env::var("EPSBAKE_BENCH_MAX_SUBDIVIDE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(u32::MAX);
    for case in cases(quick).into_iter().filter(|c| c.name.contains(&only)) {
        let mut scene = epsbake::scene::load(&root.join(case.path)).expect("load");
        if case.ground {
            scene = epsbake::scene::with_ground_plane(scene, 3.0).expect("ground");
        }
        let input: usize = scene.instances.iter().map(|i| i.triangles.len()).sum();
        let mut opts = BakeOptions {
            method: Method::Analytic,
            ..Default::default()
        };
        (case.setup)(&scene, &mut opts);
        match std::env::var("EPSBAKE_BENCH_AREA_EVENTS").as_deref() {
            Ok("ev") => opts.area_events = AreaEvents::Corners,
            Ok("edges") => opts.area_events = AreaEvents::CornersAndEdges,
            Ok("all") => opts.area_events = AreaEvents::All,
            _ => {}
        }
        let mut best_error = f64::INFINITY;
        let mut best_tris = 0;
        let mut best_time = 0.0;
        for &tol in case.tolerances {
            opts.tolerance = tol;
            let mut times = Vec::new();
            let mut bake = None;
            for _ in 0..runs {
                drop(bake.take());
                let t = Instant::now();
                let b = epsbake::bake(&scene, &opts, &NoProgress).expect("analytic bake");
                times.push(t.elapsed().as_secs_f64());
                bake = Some(b);
            }
            let bake = bake.expect("one run");
            let time = median(times);
            let stats = bake.analytic.expect("analytic stats");
            let tris = triangles(&scene, &bake);
            let err = mean_error(&scene, &bake, &bake.primitives, points, rays);
            if tol == 0.01 || best_error.is_infinite() {
                (best_error, best_tris, best_time) = (err, tris, time);
            }
            let row = serde_json::json!({"case": case.name, "method": "analytic", "tolerance": tol,
                "input_triangles": input, "time_s": time, "visibility_s": stats.visibility_s,
                "refacet_shade_s": stats.refacet_shade_s, "output_triangles": tris,
                "evaluations": stats.refine.evaluations, "refine_depth": stats.refine.depth,
                "event_segments": stats.visibility.discontinuity_segments,
                "ve_segments": stats.visibility.ve_segments,
                "eee_swaths": stats.visibility.eee_swaths,
                "eee_segments": stats.visibility.eee_segments,
                "e4_lines": stats.visibility.e4_lines,
                "ve_wedges": stats.visibility.ve_wedges, "ve_cones": stats.visibility.ve_cones,
                "mean_abs_error": err, "lights": bake.lights.len()});
            if json {
                println!("{row}");
            } else {
                println!(
                    "{:<30} {:>6} {:>7} {:>8.3} {:>8.3} {:>8.3} {:>9} {:>9} {:>9.5}",
                    case.name,
                    tol,
                    input,
                    time,
                    stats.visibility_s,
                    stats.refacet_shade_s,
                    tris,
                    stats.refine.evaluations,
                    err
                );
            }
        }
        // The sampled baseline at the analytic bake's default tolerance.
        opts.method = Method::Sampled;
        opts.sampled.samples = 256;
        for level in 0..=case.max_subdivide.min(subdivide_cap) {
            opts.sampled.subdivide = level;
            let t = Instant::now();
            let b = epsbake::bake(&scene, &opts, &NoProgress).expect("sampled bake");
            let time = t.elapsed().as_secs_f64();
            let tris = triangles(&scene, &b);
            let err = mean_error(&scene, &b, &b.primitives, points, rays);
            let row = serde_json::json!({"case": case.name, "method": "sampled", "subdivide": level,
                "samples": opts.sampled.samples, "time_s": time, "output_triangles": tris,
                "mean_abs_error": err, "analytic_error": best_error, "analytic_triangles": best_tris,
                "analytic_time_s": best_time});
            if json {
                println!("{row}");
            } else {
                println!(
                    "{:<30} {:>6} {:>7} {:>8.3} {:>8} {:>8} {:>9} {:>9} {:>9.5}",
                    format!("  sampled K={level}, 256 rays"),
                    "",
                    input,
                    time,
                    "",
                    "",
                    tris,
                    "",
                    err
                );
            }
            if err <= best_error {
                break;
            }
        }
    }
}
