//! The command-line contract: names, reports, selection.

use crate::util::*;

#[test]
fn bake_reports_and_json() {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    let o = epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--json",
        "--epsilon",
        "0.01",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON report");
    assert_eq!(report["method"], "analytic", "the default method");
    assert_eq!(report["epsilon"], 0.01);
    assert_eq!(report["lights"][0]["kind"], "directional");
    assert_eq!(report["lights"][0]["channel"], "_SHADOWMASK.x");
    assert!(report["output_triangles"].as_u64().unwrap() > 0);
    assert!(o.stderr.is_empty(), "quiet on stderr with --json");

    // Without --json the report goes to stderr, and a non-terminal gets no progress bar.
    let o = epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--epsilon-rel",
        "1e-3",
    ]);
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(
        text.contains("epsilon") && text.contains("1.000e-3"),
        "{text}"
    );
    assert!(o.stdout.is_empty());
    let o = epsbake_ok(&["bake", s(&fixture("box_on_plane.glb")), "-o", s(&out), "-q"]);
    assert!(o.stderr.is_empty() && o.stdout.is_empty());
}

#[test]
fn analytic_bake_reports_the_table_1_columns() {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    let o = epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--method",
        "analytic",
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["method"], "analytic");
    let v = &report["analytic"]["visibility"];
    for key in [
        "silhouette_edges",
        "esls",
        "esl_candidates",
        "fat_rays_cast",
        "swaths",
        "discontinuity_segments",
    ] {
        assert!(v[key].as_u64().unwrap() > 0, "{key}: {v}");
    }
    // The box's ESLs are generic; the counters of degenerate lines and blocker predicates
    // are there (and non-zero on the fixtures made for them, see the analytic tests).
    for key in [
        "degenerate_esls",
        "multi_faces",
        "multi_face_blocks",
        "blocker_fans",
    ] {
        assert!(v[key].as_u64().is_some(), "{key}: {v}");
    }
    assert!(report["analytic"]["faces_split"].as_u64().unwrap() > 0);
    assert_eq!(report["analytic"]["faces_refacet_failed"], 0);
    assert_valid(&[&out]);
}

#[test]
fn receivers_glob_limits_the_bake() {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--receivers",
        "Gro*",
        "-q",
    ]);
    let scene = epsbake::scene::load(&out).unwrap();
    for inst in &scene.instances {
        let attrs =
            &scene.file.json["meshes"][inst.mesh]["primitives"][inst.primitive]["attributes"];
        assert_eq!(
            attrs.get("COLOR_0").is_some(),
            inst.node_name == "Ground",
            "{}",
            inst.node_name
        );
    }
    // Nothing casts: the ground is fully lit.
    epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--receivers",
        "Ground",
        "--occluders",
        "nothing",
        "-q",
    ]);
    let mask = attribute(&out, "Ground", "_SHADOWMASK");
    assert!(mask.values.chunks(4).all(|c| c[0] == 1.0));
}

#[test]
fn scene_lights_and_extra_suns() {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    let o = epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--json",
        "--sun",
        "0,-1,0",
        "--sun",
        "1,-1,0",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["lights"].as_array().unwrap().len(), 3);
    let o = epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--json",
        "--no-scene-lights",
        "--sun",
        "0,-1,0",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["lights"].as_array().unwrap().len(), 1);
    assert_eq!(report["lights"][0]["source"], "command line");
}

#[test]
fn info_describes_a_file() {
    let o = epsbake_ok(&[
        "info",
        s(&shared_scene("spider/Spider_binary_soup.glb")),
        "--json",
    ]);
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["triangles"], 1368);
    let t = &info["topology"];
    assert!(t["zero_area_faces"].as_u64().unwrap() > 0, "{t}");
    // Soup welds into connected pieces: far fewer vertices than 3 per triangle.
    assert!(t["welded_vertices"].as_u64().unwrap() < 1368);
    let o = epsbake_ok(&[
        "info",
        s(&shared_scene("blenderio-04_lights/04_lights.glb")),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        text.lines().filter(|l| l.starts_with("  light ")).count(),
        7,
        "{text}"
    );
    assert!(text.contains("spot") && text.contains("directional") && text.contains("point"));
}
