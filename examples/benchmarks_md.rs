//! Writes BENCHMARKS.md from the `sweep.json` files of `scripts/benchmarks.sh`, and copies
//! each scene's plots and two error maps into the docs directory.
//!
//! `cargo run --example benchmarks_md -- SWEEPS_DIR BENCHMARKS.md DOCS_DIR "NAME|TITLE|COMMAND"...`

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::Value;

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn u(v: &Value) -> String {
    v.as_u64().map(thousands).unwrap_or_else(|| "—".into())
}

fn thousands(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn secs(x: f64) -> String {
    if x < 0.01 {
        format!("{:.1} ms", x * 1e3)
    } else {
        format!("{x:.2} s")
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        eprintln!("usage: benchmarks_md SWEEPS_DIR BENCHMARKS.md DOCS_DIR NAME|TITLE|COMMAND...");
        std::process::exit(2);
    }
    let sweeps = PathBuf::from(&args[0]);
    let md_path = PathBuf::from(&args[1]);
    let docs = PathBuf::from(&args[2]);
    std::fs::create_dir_all(&docs).expect("docs dir");
    let docs_rel = docs
        .strip_prefix(md_path.parent().unwrap_or(Path::new("")))
        .unwrap_or(&docs)
        .to_path_buf();
    let mut cases = Vec::new();
    for spec in &args[3..] {
        let mut parts = spec.splitn(3, '|');
        let (name, title, command) = (
            parts.next().unwrap_or_default().to_string(),
            parts.next().unwrap_or_default().to_string(),
            parts.next().unwrap_or_default().to_string(),
        );
        let path = sweeps.join(&name).join("sweep.json");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let report: Value = serde_json::from_str(&text).expect("sweep.json");
        cases.push((name, title, command, report));
    }

    let mut md = String::new();
    md.push_str("# Benchmarks: what ε and subdivision cost and gain\n\n");
    md.push_str(
        "Written by `scripts/benchmarks.sh` (one `epsbake sweep` per scene, then \
         `examples/benchmarks_md.rs`); rerun it to reproduce. Release build, this project's \
         shared 2-core machine, times are medians of the runs given per scene (the machine is \
         shared with other work, so read ratios within one scene). Error = |baked − truth| \
         of the `COLOR_0` shadow factor at random points on the receivers, drawn once per \
         scene (same points for every setting); truth = one shadow ray per point for hard \
         lights. Peak = the process's resident high-water mark during the setting's bake, \
         reset before each setting (it includes the loaded scene and the truth points). \
         `mface` (the paper's multi-face blockers used) = fat rays stopped by a multi-face \
         (faces smaller than ε grouped into one blocker); `tol` = the shading tolerance of \
         soft lights (`--tolerance`), one row per ε and tolerance (hard-light scenes: one, \
         it changes nothing there). Area lights: the analytic bake is exact per vertex and \
         refined to the tolerance, the sampled one samples per vertex; Table 2 and the error \
         maps use the first tolerance listed.\n\n",
    );

    // Table 1: per scene and ε.
    md.push_str("## Table 1: the analytic bake per scene and ε\n\n");
    md.push_str("| scene | polys | ε (rel) | tol | time | visibility | refacet + shade | shadow mesh (tris) | × input | ESL | dESL | swaths | mface | peak | mean error | misclassified |\n");
    md.push_str(
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for (_, title, _, r) in &cases {
        let polys = r["receiver_triangles"]
            .as_u64()
            .unwrap_or(0)
            .max(r["occluder_triangles"].as_u64().unwrap_or(0));
        for s in r["settings"]
            .as_array()
            .into_iter()
            .flatten()
            .filter(|s| s["method"] == "analytic")
        {
            let t = &s["table1"];
            let _ = writeln!(
                md,
                "| {title} | {} | {:.0e} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {} | {:.0} MB | {:.5} | {} |",
                thousands(polys),
                f(&s["epsilon_rel"]),
                s["tolerance"].as_f64().map(|t| format!("{t}")).unwrap_or("—".into()),
                secs(f(&s["total_s"])),
                secs(f(&s["visibility_s"])),
                secs(f(&s["refacet_shade_s"])),
                u(&s["output_triangles"]),
                f(&s["output_triangles"]) / r["receiver_triangles"].as_f64().unwrap_or(1.0),
                u(&t["esl"]),
                u(&t["desl"]),
                u(&t["swaths"]),
                u(&t["mface"]),
                f(&s["peak_rss_kib"]) / 1024.0,
                f(&s["error"]["mean_abs"]),
                s["error"]["misclassified_area"].as_f64().map(|m| format!("{m:.5}")).unwrap_or("—".into()),
            );
        }
    }

    // Table 2: analytic (default ε) against the sampled baseline at equal error.
    md.push_str("\n## Table 2: analytic against sampled at equal error\n\n");
    md.push_str(
        "The analytic bake at ε = 1e-4 (the default) against the cheapest sampled bake \
         (`--subdivide K`) whose mean error is as low; where no level in the sweep gets there, \
         the most subdivided one, marked \"not reached\".\n\n",
    );
    md.push_str("| scene | analytic: time, tris, mean error | sampled: K, time, tris, mean error | time ratio sampled ÷ analytic |\n|---|---|---|---:|\n");
    for (_, title, _, r) in &cases {
        let settings = r["settings"].as_array().cloned().unwrap_or_default();
        let Some(a) = settings
            .iter()
            .filter(|s| s["method"] == "analytic")
            .min_by(|x, y| {
                (f(&x["epsilon_rel"]).log10() + 4.0)
                    .abs()
                    .total_cmp(&(f(&y["epsilon_rel"]).log10() + 4.0).abs())
            })
        else {
            continue;
        };
        let sampled: Vec<&Value> = settings
            .iter()
            .filter(|s| s["method"] == "sampled")
            .collect();
        let target = f(&a["error"]["mean_abs"]);
        let (b, reached) = match sampled
            .iter()
            .find(|s| f(&s["error"]["mean_abs"]) <= target)
        {
            Some(b) => (*b, true),
            None => match sampled.last() {
                Some(b) => (*b, false),
                None => continue,
            },
        };
        let _ = writeln!(
            md,
            "| {title} | {}, {}, {:.5} | K={}{}, {}, {}, {:.5} | {:.2} |",
            secs(f(&a["total_s"])),
            u(&a["output_triangles"]),
            target,
            b["subdivide"],
            if reached { "" } else { " (not reached)" },
            secs(f(&b["total_s"])),
            u(&b["output_triangles"]),
            f(&b["error"]["mean_abs"]),
            f(&b["total_s"]) / f(&a["total_s"]),
        );
    }

    if docs.join("bunny_preview.png").exists() {
        let _ = write!(
            md,
            "\n`epsbake preview --edges` of the bunny + ground baked analytic (sun along \
             (0.3, −1, 0.2)): the re-facetization follows the shadow boundaries.\n\n\
             ![bunny preview]({}/bunny_preview.png)\n",
            docs_rel.display()
        );
    }

    // Per scene: every setting, plots, error maps.
    md.push_str("\n## Per scene\n");
    for (name, title, command, r) in &cases {
        let _ = write!(
            md,
            "\n### {title}\n\n`{command}`\n\n{} receiving / {} occluding triangles; lights: {}; truth: {} points ({} unlit), {} runs per setting.\n\n",
            u(&r["receiver_triangles"]),
            u(&r["occluder_triangles"]),
            r["lights"].as_array().map(|l| l.iter().filter_map(Value::as_str).collect::<Vec<_>>().join(", ")).unwrap_or_default(),
            u(&r["truth_points"]),
            u(&r["truth_unlit_points"]),
            r["runs"],
        );
        md.push_str("| setting | time | peak | tris | verts | mean | p95 | max | signed mean ± SE | misclassified |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
        let settings = r["settings"].as_array().cloned().unwrap_or_default();
        for s in &settings {
            let e = &s["error"];
            let _ =
                writeln!(
                md,
                "| {} | {} | {:.0} MB | {} | {} | {:.5} | {:.5} | {:.3} | {:+.5} ± {:.5} | {} |",
                s["label"].as_str().unwrap_or(""),
                secs(f(&s["total_s"])),
                f(&s["peak_rss_kib"]) / 1024.0,
                u(&s["output_triangles"]),
                u(&s["output_vertices"]),
                f(&e["mean_abs"]),
                f(&e["p95_abs"]),
                f(&e["max_abs"]),
                f(&e["mean_signed"]),
                f(&e["signed_standard_error"]),
                e["misclassified_area"].as_f64().map(|m| format!("{m:.5}")).unwrap_or("—".into()),
            );
        }
        let src = sweeps.join(name);
        let mut images = Vec::new();
        for plot in ["error_vs_time.png", "error_vs_triangles.png"] {
            images.push((plot.to_string(), format!("{name}_{plot}")));
        }
        // Two error maps: the default-ε analytic bake and the most subdivided sampled one.
        let analytic_map = settings
            .iter()
            .filter(|s| s["method"] == "analytic")
            .min_by(|x, y| {
                (f(&x["epsilon_rel"]).log10() + 4.0)
                    .abs()
                    .total_cmp(&(f(&y["epsilon_rel"]).log10() + 4.0).abs())
            })
            .and_then(|s| s["error_map"].as_str());
        let sampled_map = settings
            .iter()
            .rev()
            .find(|s| s["method"] == "sampled")
            .and_then(|s| s["error_map"].as_str());
        for map in [analytic_map, sampled_map].into_iter().flatten() {
            images.push((map.to_string(), format!("{name}_{map}")));
        }
        md.push('\n');
        for (from, to) in &images {
            std::fs::copy(src.join(from), docs.join(to)).unwrap_or_else(|e| panic!("{from}: {e}"));
            let _ = write!(md, "![{from}]({}/{to}) ", docs_rel.display());
        }
        md.push_str("\n\nError maps: |baked − truth| per cell of the receivers, dark blue 0 → purple → orange → yellow 1, lighter where a face looks at the camera; grey: not a receiver.\n");
    }
    std::fs::write(&md_path, md).expect("write BENCHMARKS.md");
}
