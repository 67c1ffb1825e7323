//! Far points wrong and the misclassified area fraction of the analytic bake of real scenes
//! on a ground plane under a sun, at several ε (issue 3's measurement; the table in
//! ROBUSTNESS.md). Same truth as the tests (`Bake::truth_check`: 64 samples, guard 3ε, seed
//! 42). `EPSBAKE_DEBUG_TRUTH=1` prints the misclassified far points.
//!
//! `cargo run --release --example far_wrong -- [--points N] [--eps LIST] FILE...`

use std::time::Instant;

use epsbake::geom::{DVec3, EpsilonSpec};
use epsbake::{BakeOptions, Method, NoProgress};

fn main() {
    let mut points = 20_000usize;
    let mut eps = vec![1e-4, 1e-3, 1e-2];
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--points" => {
                points = args
                    .next()
                    .and_then(|n| n.parse().ok())
                    .expect("--points N")
            }
            "--eps" => {
                eps = args
                    .next()
                    .expect("--eps LIST")
                    .split(',')
                    .map(|x| x.parse().expect("a number"))
                    .collect()
            }
            _ => files.push(a),
        }
    }
    println!("| scene | ε_rel | ε | output tris | bake s | far wrong / far points | misclassified area | mean error |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for file in &files {
        let scene =
            epsbake::scene::load(std::path::Path::new(file)).unwrap_or_else(|e| panic!("{e}"));
        let scene = epsbake::scene::with_ground_plane(scene, 3.0).expect("ground plane");
        for &rel in &eps {
            let opts = BakeOptions {
                method: Method::Analytic,
                epsilon: EpsilonSpec::Relative(rel),
                suns: vec![DVec3::new(0.3, -1.0, 0.2)],
                ..Default::default()
            };
            let t = Instant::now();
            let bake = epsbake::bake(&scene, &opts, &NoProgress).unwrap_or_else(|e| panic!("{e}"));
            let seconds = t.elapsed().as_secs_f64();
            let tris = bake.output_triangles(&scene);
            let r = bake.truth_check(&scene, 0, points);
            let name = std::path::Path::new(file)
                .file_name()
                .unwrap()
                .to_string_lossy();
            println!(
                "| {name} | {rel:e} | {:.3e} | {tris} | {seconds:.2} | {} / {} | {:.4}% | {:.5} |",
                bake.tolerance.eps,
                r.misclassified_far,
                r.far_points,
                100.0 * r.misclassified_area,
                r.mean_abs_error
            );
        }
    }
}
