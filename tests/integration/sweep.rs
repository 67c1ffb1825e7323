//! `epsbake sweep`, and the measuring stick itself: its truth checked against closed forms.

use std::path::{Path, PathBuf};

use epsbake::geom::{Aabb, DVec3};
use epsbake::plan::NameGlob;
use epsbake::sweep::truth::TruthSettings;
use epsbake::sweep::{self, SweepOptions};

use crate::util::*;

fn small_options(receivers: Option<&str>, points: usize, rays: u32) -> SweepOptions {
    let mut opts = SweepOptions {
        truth: TruthSettings {
            points,
            rays,
            seed: 11,
        },
        map_cells: 0,
        ..Default::default()
    };
    opts.bake.plan.receivers = receivers.map(NameGlob::new);
    opts
}

/// Mean and standard error of the mean.
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[test]
fn cli_writes_table_json_csv_plots_and_maps() {
    let dir = tempdir();
    let out = dir.path().join("sw");
    let o = epsbake_ok(&[
        "sweep",
        s(&fixture("box_on_plane.glb")),
        "--out",
        s(&out),
        "--epsilon-rel",
        "1e-4,1e-3",
        "--subdivide-levels",
        "0,2",
        "--truth-points",
        "3000",
        "--map-cells",
        "2000",
    ]);
    let table = String::from_utf8_lossy(&o.stderr);
    assert!(
        table.contains("analytic eps=1e-4") && table.contains("sampled K=2"),
        "{table}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("sweep.json")).unwrap()).unwrap();
    let settings = report["settings"].as_array().unwrap();
    assert_eq!(settings.len(), 4);
    assert_eq!(report["truth_points"], 3000);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "header + one row per setting");
    for name in ["error_vs_time.png", "error_vs_triangles.png"] {
        let bytes = std::fs::read(out.join(name)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{name}");
    }
    for r in settings {
        let map = r["error_map"].as_str().expect("an error map per setting");
        assert!(out.join(map).exists(), "{map}");
        assert_eq!(
            r["error"]["unlocated"], 0,
            "every truth point lies on the bake"
        );
    }
    // The analytic bake is exact on this scene; the vertex-sampled one blurs its shadow.
    let err = |i: usize| settings[i]["error"]["mean_abs"].as_f64().unwrap();
    assert!(err(0) < 1e-3, "analytic {}", err(0));
    assert!(err(2) > 0.01, "sampled K=0 {}", err(2));
    assert!(err(3) < err(2), "subdividing helps the baseline");
    assert!(settings[0]["table1"]["esl"].as_u64().unwrap() > 0);
    assert!(settings[2]["table1"].is_null());
    assert!(settings[0]["peak_rss_kib"].as_u64().unwrap() > 0);

    // Everything but timings and memory is reproducible.
    let out2 = dir.path().join("sw2");
    epsbake_ok(&[
        "sweep",
        s(&fixture("box_on_plane.glb")),
        "--out",
        s(&out2),
        "--epsilon-rel",
        "1e-4,1e-3",
        "--subdivide-levels",
        "0,2",
        "--truth-points",
        "3000",
        "--map-cells",
        "2000",
        "-q",
        "--threads",
        "1",
    ]);
    let report2: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out2.join("sweep.json")).unwrap()).unwrap();
    for (a, b) in settings.iter().zip(report2["settings"].as_array().unwrap()) {
        assert_eq!(a["error"], b["error"]);
        assert_eq!(a["output_triangles"], b["output_triangles"]);
        assert_eq!(a["table1"], b["table1"]);
        let map = a["error_map"].as_str().unwrap();
        assert_eq!(
            std::fs::read(out.join(map)).unwrap(),
            std::fs::read(out2.join(map)).unwrap()
        );
    }
}

#[test]
fn bad_options_fail_with_one_line() {
    let dir = tempdir();
    let out = dir.path().join("sw");
    let input = fixture("box_on_plane.glb");
    for args in [
        vec!["--epsilon-rel", "-1"],
        vec!["--subdivide-levels", "9"],
        vec!["--truth-points", "0"],
        vec!["--no-scene-lights"],
    ] {
        let mut a = vec!["sweep", s(&input), "--out", s(&out)];
        a.extend(args.iter());
        let o = epsbake(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.starts_with("epsbake: error: ") && err.lines().count() == 1,
            "{err}"
        );
        assert!(!out.exists(), "no output directory for {args:?}");
    }
    let o = epsbake(&["sweep", s(&dir.path().join("nope.glb")), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.glb"));
}

/// A box over a plane under the sun: a ground point is in shadow exactly when the line
/// toward the sun meets the box (slab test). The truth agrees with that closed form at all
/// but a vanishing fraction of points (those within rounding of the shadow's outline), its
/// signed difference is zero-mean, and the sweep's error of the analytic bake is too.
#[test]
fn measuring_stick_matches_the_closed_form_shadow_of_a_box() {
    let input = fixture("box_on_plane.glb");
    let opts = small_options(Some("Ground"), 20_000, 1);
    let prepared = sweep::prepare(&input, &opts).unwrap();
    let scene = &prepared.scene;
    let block = scene
        .instances
        .iter()
        .find(|i| i.node_name == "Box")
        .unwrap();
    let bounds = Aabb::from_points(&block.positions);
    assert!(
        block
            .positions
            .iter()
            .all(|p| (0..3).all(|k| p[k] == bounds.min[k] || p[k] == bounds.max[k])),
        "the box is axis-aligned, so its AABB is the box"
    );
    let toward_sun = -prepared.lights[0].direction;
    let hits_box = |p: DVec3| {
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for k in 0..3 {
            let (a, b) = (
                (bounds.min[k] - p[k]) / toward_sun[k],
                (bounds.max[k] - p[k]) / toward_sun[k],
            );
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        t0 <= t1
    };
    let diffs: Vec<f64> = prepared
        .points
        .iter()
        .map(|p| p.factor.unwrap() - if hits_box(p.position) { 0.0 } else { 1.0 })
        .collect();
    let shadowed = prepared
        .points
        .iter()
        .filter(|p| hits_box(p.position))
        .count();
    assert!(shadowed > 100, "the shadow is sampled: {shadowed} points");
    let disagree = diffs.iter().filter(|d| **d != 0.0).count();
    assert!(
        disagree <= diffs.len() / 1000,
        "{disagree} of {} points disagree",
        diffs.len()
    );
    let (mean, se) = mean_se(&diffs);
    assert!(
        mean.abs() <= 3.0 * se + 1.0 / diffs.len() as f64,
        "mean {mean} se {se}"
    );

    let settings = sweep::settings(
        &SweepOptions {
            epsilon_rel: vec![1e-4],
            subdivide_levels: vec![],
            ..opts.clone()
        },
        &[0.01],
    );
    let (result, _) = sweep::run_setting(&prepared, &settings[0], &opts, false).unwrap();
    let e = result.error;
    assert_eq!(e.points, 20_000);
    assert!(
        e.mean_signed.abs() <= 3.0 * e.signed_standard_error + 1.0 / e.points as f64,
        "analytic bake: signed mean {} se {}",
        e.mean_signed,
        e.signed_standard_error
    );
}

/// ∫ cosθe cosθr / d² dA over an axis rectangle [0, a] × [0, b] parallel to the receiver at
/// height h, seen from the point below the corner (the form factor × π); odd in a and b.
fn corner_integral(a: f64, b: f64, h: f64) -> f64 {
    let (x, y) = (a / h, b / h);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    0.5 * (x / sx * (y / sx).atan() + y / sy * (x / sy).atan())
}

/// A rect light over a plane: the truth's unoccluded irradiance (a stratified Monte Carlo
/// estimate) against the closed form for a Lambertian rectangle parallel to the receiver.
/// The relative error is noisy (16 rays) but zero-mean within a few standard errors.
#[test]
fn measuring_stick_is_unbiased_for_a_rect_light() {
    let input = fixture("rect_light_over_plane.glb");
    let opts = small_options(Some("Ground"), 4000, 16);
    let prepared = sweep::prepare(&input, &opts).unwrap();
    let light = &prepared.lights[0];
    let epsbake::scene::LightKind::Rect { width, height } = light.kind else {
        panic!("a rect light");
    };
    let mut rel = Vec::new();
    for p in &prepared.points {
        assert!(
            (p.normal.dot(light.direction).abs() - 1.0).abs() < 1e-9,
            "parallel planes"
        );
        let h = (light.position - p.position).dot(-light.direction);
        let d = p.position - light.position;
        let (u, v) = (d.dot(light.x_axis), d.dot(light.y_axis));
        let (x1, x2) = (-width / 2.0 - u, width / 2.0 - u);
        let (y1, y2) = (-height / 2.0 - v, height / 2.0 - v);
        let exact =
            corner_integral(x2, y2, h) - corner_integral(x1, y2, h) - corner_integral(x2, y1, h)
                + corner_integral(x1, y1, h);
        assert!(exact > 0.0);
        rel.push((p.irradiance[0].unoccluded - exact) / exact);
    }
    let (mean, se) = mean_se(&rel);
    assert!(
        se > 1e-5,
        "the estimate is noisy at 16 rays (se {se}): the test measures something"
    );
    assert!(
        mean.abs() <= 4.0 * se,
        "relative bias {mean} vs standard error {se}"
    );
}

/// `sweep` with `--json`: the report.
fn sweep_json(input: &str, extra: &[&str]) -> serde_json::Value {
    let dir = tempdir();
    let out = dir.path().join("sw");
    // A fixture's name, or a path.
    let input = if Path::new(input).exists() {
        PathBuf::from(input)
    } else {
        fixture(input)
    };
    let mut args = vec![
        "sweep",
        s(&input),
        "--out",
        s(&out),
        "--subdivide-levels",
        "0",
        "--map-cells",
        "0",
        "--runs",
        "1",
        "--json",
    ];
    args.extend_from_slice(extra);
    let o = epsbake_ok(&args);
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in ["tolerance", "mface", "multi_faces_built", "blocker_fans"] {
        assert!(header.split(',').any(|c| c == col), "{header}");
    }
    report
}

fn analytic(report: &serde_json::Value) -> Vec<serde_json::Value> {
    report["settings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["method"] == "analytic")
        .cloned()
        .collect()
}

#[test]
fn sweep_tolerance_list_bakes_each_tolerance_on_a_rect_light() {
    let report = sweep_json(
        "rect_light_over_plane.glb",
        &[
            "--epsilon-rel",
            "1e-4",
            "--tolerance",
            "0.1,0.01",
            "--truth-points",
            "2000",
            "--truth-rays",
            "64",
        ],
    );
    assert!(report["tolerance_note"].is_null(), "{report}");
    let a = analytic(&report);
    assert_eq!(a.len(), 2, "two analytic records for one ε");
    let (loose, tight) = (&a[0], &a[1]);
    assert_eq!(loose["tolerance"], 0.1);
    assert_eq!(tight["tolerance"], 0.01);
    assert_ne!(loose["label"], tight["label"]);
    assert!(loose["label"].as_str().unwrap().contains("tol="));
    let tris = |r: &serde_json::Value| r["output_triangles"].as_u64().unwrap();
    assert!(
        tris(tight) >= tris(loose),
        "{} < {}",
        tris(tight),
        tris(loose)
    );
    let mean = |r: &serde_json::Value| r["error"]["mean_abs"].as_f64().unwrap();
    let se = loose["error"]["signed_standard_error"].as_f64().unwrap();
    assert!(
        mean(tight) <= mean(loose) + 3.0 * se,
        "tight {} loose {} se {se}",
        mean(tight),
        mean(loose)
    );
    // The sampled baseline carries no tolerance.
    let sampled = report["settings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["method"] == "sampled")
        .unwrap()
        .clone();
    assert!(sampled["tolerance"].is_null());
}

#[test]
fn sweep_tolerance_list_collapses_without_soft_lights() {
    let report = sweep_json(
        "box_on_plane.glb",
        &[
            "--epsilon-rel",
            "1e-4,1e-3",
            "--tolerance",
            "0.1,0.01",
            "--truth-points",
            "500",
        ],
    );
    let a = analytic(&report);
    assert_eq!(a.len(), 2, "one analytic record per ε");
    assert!(a.iter().all(|r| r["tolerance"] == 0.1));
    assert_eq!(report["tolerances"], serde_json::json!([0.1]));
    assert!(report["tolerance_note"]
        .as_str()
        .is_some_and(|n| n.contains("no soft light")));
}

#[test]
fn sweep_default_tolerance_keeps_labels() {
    let report = sweep_json(
        "box_on_plane.glb",
        &["--epsilon-rel", "1e-4", "--truth-points", "300"],
    );
    let a = analytic(&report);
    assert_eq!(a.len(), 1);
    assert_eq!(a[0]["label"], "analytic eps=1e-4");
    assert_eq!(a[0]["tolerance"], 0.01);
    assert!(report["tolerance_note"].is_null());
}

#[test]
fn sweep_counts_multi_faces() {
    // The spider's legs cross other parts' swaths: fat rays there are stopped by multi-faces
    // (the fine sphere's lines only graze it since silhouettes use exact sides).
    let spider = shared_scene("spider/spider.glb");
    let report = sweep_json(
        s(&spider),
        &[
            "--ground-plane",
            "--no-scene-lights",
            "--sun",
            "0.3,-1,0.2",
            "--epsilon-rel",
            "1e-4",
            "--truth-points",
            "500",
        ],
    );
    let a = analytic(&report);
    assert_eq!(a.len(), 1);
    let t = &a[0]["table1"];
    assert!(t["mface"].as_u64().unwrap() > 0, "{t}");
    assert!(
        t["multi_faces_built"].as_u64().unwrap() >= t["mface"].as_u64().unwrap(),
        "{t}"
    );
    assert!(t["blocker_fans"].as_u64().is_some(), "{t}");
}

#[test]
fn sweep_traces_the_area_events_it_is_given() {
    let args = |events: Option<&'static str>| {
        let mut a = vec![
            "--epsilon-rel",
            "1e-4",
            "--truth-points",
            "500",
            "--truth-rays",
            "16",
        ];
        a.extend(events);
        a
    };
    let segments = |report: &serde_json::Value| {
        let a = analytic(report);
        assert_eq!(a.len(), 1, "{report}");
        a[0]["table1"]["discontinuity_segments"].as_u64().unwrap()
    };
    let off = sweep_json("rect_light_over_plane.glb", &args(None));
    assert_eq!(off["area_events"], "off");
    assert_eq!(
        segments(&off),
        0,
        "no events, no segments under an area light"
    );
    let corners = sweep_json(
        "rect_light_over_plane.glb",
        &args(Some("--area-events=corners")),
    );
    assert_eq!(corners["area_events"], "corners");
    assert!(segments(&corners) > 0, "{corners}");
}
