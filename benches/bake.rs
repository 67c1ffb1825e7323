//! End-to-end sampled bakes of real scenes: load, bake (prepare + plan + shade) and write,
//! as medians over runs, with the bake's ratio to the load time of the same run (the machine
//! is shared and noisy, so a same-run ratio is steadier than seconds).
//!
//! `cargo bench --bench bake [-- --json]`. `EPSBAKE_BENCH_RUNS` (default 7);
//! `EPSBAKE_BENCH_QUICK=1`: one run on a small fixture only (CI smoke run).

mod common;

use std::path::{Path, PathBuf};
use std::time::Instant;

use epsbake::geom::DVec3;
use epsbake::{BakeOptions, Method, NoProgress};

use common::median;

struct Case {
    name: &'static str,
    path: PathBuf,
    opts: BakeOptions,
}

fn sun_options(dir: DVec3, subdivide: u32) -> BakeOptions {
    let mut opts = BakeOptions {
        method: Method::Sampled,
        suns: vec![dir],
        ..Default::default()
    };
    opts.sampled.subdivide = subdivide;
    opts
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let common::Settings { quick, runs, json } = common::Settings::from_env(7);
    let sun = DVec3::new(0.3, -1.0, 0.2);
    let mut cases = vec![Case {
        name: "box_on_plane --subdivide 3",
        path: root.join("fixtures/box_on_plane.glb"),
        opts: sun_options(sun, 3),
    }];
    if !quick {
        let scenes = root.join("../shared/scenes");
        cases.push(Case {
            name: "bunny --sun",
            path: scenes.join("stanford-bunny/bun_zipper.glb"),
            opts: sun_options(sun, 0),
        });
        cases.push(Case {
            name: "2CylinderEngine --sun",
            path: scenes.join("2CylinderEngine/2CylinderEngine.glb"),
            opts: sun_options(sun, 0),
        });
        cases.push(Case {
            name: "dandelion --sun",
            path: scenes.join("polyhaven-dandelion_01/dandelion_01.gltf"),
            opts: sun_options(sun, 0),
        });
        let mut rect = BakeOptions {
            method: Method::Sampled,
            ..Default::default()
        };
        rect.sampled.samples = 64;
        cases.push(Case {
            name: "rect_light_over_plane --samples 64 --subdivide 3",
            path: root.join("fixtures/rect_light_over_plane.glb"),
            opts: {
                rect.sampled.subdivide = 3;
                rect
            },
        });
    }
    let out_dir = tempfile::tempdir().expect("temp dir");
    if !json {
        println!(
            "{:<48} {:>9} {:>9} {:>9} {:>9} {:>10} {:>11}",
            "case (medians)", "tris", "load s", "bake s", "write s", "bake/load", "rays/s"
        );
    }
    for case in &cases {
        let (mut load, mut bake, mut write) = (Vec::new(), Vec::new(), Vec::new());
        let mut ratio = Vec::new();
        let mut rays_per_s = Vec::new();
        let mut tris = 0;
        for _ in 0..runs {
            let t = Instant::now();
            let scene = epsbake::scene::load(&case.path).expect("load");
            let l = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let baked = epsbake::bake(&scene, &case.opts, &NoProgress).expect("bake");
            let b = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let out = out_dir.path().join("out.glb");
            epsbake::output::write(&scene, &baked.primitives, &out).expect("write");
            let w = t.elapsed().as_secs_f64();
            tris = scene
                .instances
                .iter()
                .map(|i| i.triangles.len())
                .sum::<usize>();
            let rays: u64 = baked.primitives.iter().map(|p| p.shadow_rays).sum();
            rays_per_s.push(rays as f64 / baked.bake_s.max(1e-9));
            load.push(l);
            bake.push(b);
            write.push(w);
            ratio.push(b / l.max(1e-9));
        }
        let (l, b, w, r, rps) = (
            median(load),
            median(bake),
            median(write),
            median(ratio),
            median(rays_per_s),
        );
        if json {
            println!(
                "{}",
                serde_json::json!({"case": case.name, "triangles": tris, "runs": runs,
                    "load_s": l, "bake_s": b, "write_s": w, "bake_over_load": r, "rays_per_s": rps})
            );
        } else {
            println!(
                "{:<48} {:>9} {:>9.4} {:>9.4} {:>9.4} {:>10.2} {:>11.3e}",
                case.name, tris, l, b, w, r, rps
            );
        }
    }
}
