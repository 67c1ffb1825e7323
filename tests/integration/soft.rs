//! Analytic soft shadows (area lights, emissive meshes, soft suns) against the sampled
//! ground truth, and the invariants of the hard core: validator-clean, crack-free,
//! deterministic, values in [0, 1].

use epsbake::accel::Bvh;
use epsbake::scene::emitters::parse_area_light;
use epsbake::{BakeOptions, Method, NoProgress};

use crate::analytic::open_edges;
use crate::util::*;

/// Mean error of light 0 over all receivers: `points` random points, `rays` per point.
fn mean_error(
    path: &std::path::Path,
    opts: &BakeOptions,
    points: usize,
    rays: u32,
) -> (f64, usize) {
    let mut scene = epsbake::scene::load(path).expect("load");
    if opts.ground_plane > 0.0 {
        scene = epsbake::scene::with_ground_plane(scene, opts.ground_plane).expect("ground");
    }
    let bake = epsbake::bake(&scene, opts, &NoProgress).expect("bake");
    let err = truth_error(&scene, &bake, points, rays);
    let tris = bake
        .primitives
        .iter()
        .map(|b| {
            b.refaceted_triangles()
                .unwrap_or(scene.instances[b.instance].triangles.len())
        })
        .sum();
    for b in &bake.primitives {
        assert!(b.visibility.iter().all(|v| (0.0..=1.0).contains(v)));
        assert!(b.factor.iter().all(|v| (0.0..=1.0).contains(v)));
    }
    (err, tris)
}

/// Mean error of `bake`'s light 0 against the sampled truth: `points` random points on the
/// receivers, `rays` per point.
pub(crate) fn truth_error(
    scene: &epsbake::scene::Scene,
    bake: &epsbake::Bake,
    points: usize,
    rays: u32,
) -> f64 {
    let bvh = Bvh::build(&bake.plan.occluder_triangles(scene));
    epsbake::reference::truth::compare(
        scene,
        &bake.primitives,
        &bake.lights,
        0,
        &bvh,
        &bake.tolerance,
        rays,
        points,
        0.0,
        11,
    )
    .mean_abs_error
}

/// The bakes of `input` with two threads (`two`) and one (`one`) are byte-identical (`what`
/// names them), validator-clean, and keep the input's open boundary (its length and edge
/// count): crack-free.
pub(crate) fn assert_deterministic_valid_crack_free(
    input: &std::path::Path,
    two: &std::path::Path,
    one: &std::path::Path,
    what: &str,
) {
    assert_valid(&[two]);
    assert_eq!(
        std::fs::read(two).unwrap(),
        std::fs::read(one).unwrap(),
        "{what} depends on the thread count"
    );
    let (bi, ni, _) = open_edges(input);
    let (bo, no, _) = open_edges(two);
    assert!(
        (bo - bi).abs() <= 1e-6 * bi.max(1.0),
        "{what}: boundary {bi} → {bo}"
    );
    assert_eq!(no, ni, "{what}");
}

fn analytic(tolerance: f64) -> BakeOptions {
    BakeOptions {
        method: Method::Analytic,
        tolerance,
        ..Default::default()
    }
}

#[test]
fn rect_light_error_is_within_the_tolerance_and_falls_with_it() {
    let path = fixture("rect_light_over_plane.glb");
    let (coarse, coarse_tris) = mean_error(&path, &analytic(0.1), 3000, 1024);
    let (fine, fine_tris) = mean_error(&path, &analytic(0.01), 3000, 1024);
    eprintln!("rect: T=0.1 {coarse} ({coarse_tris} tris), T=0.01 {fine} ({fine_tris} tris)");
    assert!(fine <= 0.01, "mean error {fine} above the tolerance");
    assert!(fine < coarse, "error did not fall: {coarse} → {fine}");
    assert!(fine_tris > coarse_tris);
}

#[test]
fn cornell_box_emissive_ceiling_within_the_tolerance() {
    let path = shared_scene("CornellBox-Original/CornellBox-Original.glb");
    let scene = epsbake::scene::load(&path).unwrap();
    let opts = BakeOptions {
        emissive_lights: true,
        scene_lights: false,
        ..analytic(0.02)
    };
    let lights = epsbake::resolve_lights(&scene, &opts).unwrap();
    // The ceiling light is one quad of two coplanar triangles: one polygon light.
    assert_eq!(lights.len(), 1, "{lights:?}");
    assert_eq!(lights[0].polygon.len(), 4);
    assert!(lights[0].direction.y < -0.99, "emits downward");
    let (err, _) = mean_error(&path, &opts, 2000, 256);
    assert!(err <= 0.02, "Cornell box mean error {err}");
}

#[test]
fn cornell_box_blocks_are_not_refined_along_their_creases() {
    // Each face of a block has its own vertices, and the blocks are two-sided (not
    // consistently wound): a side turned from the light takes its inner side, dark under
    // the block's top right up to its top edge, where a point in the top's plane would see
    // past it. Shaded there, and with the values of the neighbour face along the crease,
    // the blocks took 3,312 and 5,148 of the 13,112 triangles at this tolerance.
    let path = shared_scene("CornellBox-Original/CornellBox-Original.glb");
    let scene = epsbake::scene::load(&path).unwrap();
    let opts = BakeOptions {
        emissive_lights: true,
        scene_lights: false,
        ..analytic(0.04)
    };
    let bake = epsbake::bake(&scene, &opts, &NoProgress).expect("bake");
    crate::robust::assert_crack_free(&scene, &bake, "Cornell box", true);
    let mut blocks = 0;
    for b in &bake.primitives {
        let input = scene.instances[b.instance].triangles.len();
        if input != 12 {
            continue;
        }
        blocks += 1;
        let tris = b.refaceted_triangles().unwrap_or(input);
        assert!(tris <= 10 * input, "block {}: {tris} triangles", b.instance);
    }
    assert_eq!(blocks, 2);
}

#[test]
fn soft_sun_and_cli_area_light_match_the_truth() {
    let path = fixture("box_on_plane.glb");
    let sun = BakeOptions {
        suns: vec![epsbake::geom::DVec3::new(0.3, -1.0, 0.2)],
        sun_angle_deg: 5.0,
        scene_lights: false,
        ..analytic(0.02)
    };
    let (err, _) = mean_error(&path, &sun, 2000, 256);
    assert!(err <= 0.02, "soft sun mean error {err}");
    let rect = BakeOptions {
        area_lights: vec![parse_area_light(
            "pos=0.5,4,0,normal=0,-1,0,width=1.5,height=1,intensity=5",
        )
        .unwrap()],
        scene_lights: false,
        ..analytic(0.02)
    };
    let (err, _) = mean_error(&path, &rect, 2000, 256);
    assert!(err <= 0.02, "--area-light mean error {err}");
}

#[test]
fn refined_output_is_valid_crack_free_and_deterministic() {
    let dir = tempdir();
    let input = fixture("rect_light_over_plane.glb");
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}.glb"));
        epsbake_ok(&[
            "bake",
            s(&input),
            "-o",
            s(&out),
            "--method",
            "analytic",
            "--tolerance",
            "0.02",
            "--threads",
            threads,
            "-q",
        ]);
        outs.push(out);
    }
    let (a, b) = (
        std::fs::read(&outs[0]).unwrap(),
        std::fs::read(&outs[1]).unwrap(),
    );
    assert!(a == b, "--threads 1 and 2 differ");
    assert_valid(&[&outs[0]]);
    // No crack or T-junction: the welded boundary and the non-manifold edges are those of
    // the input, while the ground was refined.
    let (bi, ni, ti) = open_edges(&input);
    let (bo, no, to) = open_edges(&outs[0]);
    assert!(to > 4 * ti, "penumbra refined: {ti} → {to}");
    assert!(
        (bo - bi).abs() <= 1e-6 * bi.max(1.0),
        "boundary {bi} → {bo}"
    );
    assert_eq!(no, ni);
    let mask = attribute(&outs[0], "Ground", "_SHADOWMASK");
    let values: Vec<f64> = mask.values.chunks(4).map(|m| m[0]).collect();
    assert!(values.iter().all(|v| (0.0..=1.0).contains(v)));
    // Umbra, penumbra and full light are all there.
    assert!(values.contains(&0.0));
    assert!(values.contains(&1.0));
    assert!(values.iter().any(|&v| v > 0.1 && v < 0.9));
}

#[test]
fn soft_light_options_report_bad_values() {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    let input = fixture("box_on_plane.glb");
    for (args, want) in [
        (
            vec!["--sun", "0,-1,0", "--sun-angle", "120"],
            "--sun-angle 120",
        ),
        (
            vec!["--area-light", "pos=0,1,0,normal=0,-1,0"],
            "width= is missing",
        ),
        (
            vec!["--area-light", "pos=0,1,0,normal=0,0,0,width=1,height=1"],
            "non-zero",
        ),
        (vec!["--tolerance", "0"], "--tolerance 0"),
    ] {
        let mut a = vec!["bake", s(&input), "-o", s(&out), "--method", "analytic"];
        a.extend(args.iter().copied());
        let r = epsbake(&a);
        assert_eq!(r.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.starts_with("epsbake: error: "), "{err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!out.exists());
    }
}

#[test]
fn area_events_split_the_ground_along_each_corners_shadow() {
    // The rect fixture with `--area-events`: the EV events of the light's 4 corners and
    // the VE wedges of its 4 edges are traced and land as segments; the output stays
    // valid, crack-free and in range, and its error stays within the tolerance.
    let path = fixture("rect_light_over_plane.glb");
    let scene = epsbake::scene::load(&path).expect("load");
    let with = BakeOptions {
        area_events: epsbake::visibility::area::AreaEvents::All,
        ..analytic(0.04)
    };
    let bake = epsbake::bake(&scene, &with, &NoProgress).expect("bake");
    let v = bake.analytic.expect("analytic stats").visibility;
    assert_eq!(v.emitter_corners, 4);
    assert_eq!(v.emitter_edges, 4);
    assert!(v.discontinuity_segments > 0 && v.swaths > 0, "{v:?}");
    assert!(v.ve_wedges > 0 && v.ve_segments > 0, "{v:?}");
    assert!(v.ve_segments < v.discontinuity_segments, "{v:?}");
    let plain = epsbake::bake(&scene, &analytic(0.04), &NoProgress).expect("bake");
    let plain_v = plain.analytic.expect("analytic stats").visibility;
    assert_eq!(plain_v.emitter_corners, 0);
    assert_eq!(plain_v.ve_wedges, 0);
    assert_eq!(plain_v.discontinuity_segments, 0);
    let (err, _) = mean_error(&path, &with, 3000, 1024);
    assert!(err <= 0.04, "mean error {err}");

    let dir = tempdir();
    let out = dir.path().join("events.glb");
    let one_thread = dir.path().join("events_t1.glb");
    for (o, threads) in [(&out, "2"), (&one_thread, "1")] {
        epsbake_ok(&[
            "bake",
            s(&path),
            "-o",
            s(o),
            "--area-events",
            "--tolerance",
            "0.04",
            "--threads",
            threads,
            "-q",
        ]);
    }
    assert_valid(&[&out]);
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(&one_thread).unwrap(),
        "the output depends on the thread count"
    );
    // `--area-events=corners`: the EV events alone, the same as the library's EV count.
    let visibility = |kind: &str| -> serde_json::Value {
        let o = epsbake(&[
            "bake",
            s(&path),
            "-o",
            s(&dir.path().join(format!("{kind}.glb"))),
            &format!("--area-events={kind}"),
            "--tolerance",
            "0.04",
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        r["analytic"]["visibility"].clone()
    };
    let (corners, all) = (visibility("corners"), visibility("all"));
    assert_eq!(corners["ve_wedges"], 0);
    assert_eq!(corners["emitter_edges"], 0);
    assert_eq!(all["ve_segments"], v.ve_segments);
    assert_eq!(
        corners["discontinuity_segments"].as_u64().unwrap() + v.ve_segments,
        v.discontinuity_segments
    );
    // The fixture's one occluder is a convex box: seen from any point its silhouette loop
    // projects one-to-one onto its outline, so no line from the emitter meets two of its
    // silhouette edges: no EEE candidate (the VEE lines named 88, which landed nothing).
    assert_eq!(
        (
            all["eee_candidates"].as_u64(),
            all["eee_swaths"].as_u64(),
            all["eee_segments"].as_u64()
        ),
        (Some(0), Some(0), Some(0)),
        "{all}"
    );
    assert_eq!(corners["eee_candidates"], 0);
    let (bi, ni, _) = open_edges(&path);
    let (bo, no, _) = open_edges(&out);
    assert!(
        (bo - bi).abs() <= 1e-6 * bi.max(1.0),
        "boundary {bi} → {bo}"
    );
    assert_eq!(no, ni);

    // A disk (the fixture's light made an EXT_lights_area disk, a 100-odd-gon) and a 2° soft
    // sun over the fixture's box: their penumbra and umbra outlines (each box edge traced
    // from its two extremal corners) and the cones through the box's corners (VE wedges
    // over the outline's grazed arcs only, no EEE swaths), valid, crack-free, deterministic
    // and accurate.
    let (mut j, bin) = crate::bad_input::split_glb(&std::fs::read(&path).unwrap());
    j["extensions"]["EXT_lights_area"]["lights"][0] =
        serde_json::json!({"name": "Disk", "type": "disk", "intensity": 10.0, "size": 0.5});
    let disk = dir.path().join("disk_light.glb");
    std::fs::write(&disk, crate::bad_input::pack_glb(&j, &bin)).unwrap();
    let sun = [
        "--no-scene-lights",
        "--sun",
        "0.3,-1,0.2",
        "--sun-angle",
        "2",
    ];
    for (name, input, flags) in [("disk", &disk, &[][..]), ("sun", &path, &sun[..])] {
        let (o2, o1) = (
            dir.path().join(format!("{name}.glb")),
            dir.path().join(format!("{name}_t1.glb")),
        );
        for (o, threads) in [(&o2, "2"), (&o1, "1")] {
            let mut a = vec!["bake", s(input), "-o", s(o), "--area-events"];
            a.extend(flags);
            a.extend(["--tolerance", "0.04", "--threads", threads, "-q"]);
            epsbake_ok(&a);
        }
        assert_valid(&[&o2]);
        assert_eq!(
            std::fs::read(&o2).unwrap(),
            std::fs::read(&o1).unwrap(),
            "the {name} output depends on the thread count"
        );
        let (bo, no, _) = open_edges(&o2);
        assert!(
            (bo - bi).abs() <= 1e-6 * bi.max(1.0),
            "{name}: boundary {bi} → {bo}"
        );
        assert_eq!(no, ni, "{name}");
        let opts = BakeOptions {
            area_events: epsbake::visibility::area::AreaEvents::All,
            scene_lights: name == "disk",
            suns: if name == "sun" {
                vec![epsbake::geom::DVec3::new(0.3, -1.0, 0.2)]
            } else {
                Vec::new()
            },
            sun_angle_deg: if name == "sun" { 2.0 } else { 0.0 },
            ..analytic(0.04)
        };
        let scene = epsbake::scene::load(input).expect("load");
        let bake = epsbake::bake(&scene, &opts, &NoProgress).expect("bake");
        let v = bake.analytic.expect("analytic stats").visibility;
        // Twelve box edges, two extremal corners each (more on ties), of the many corners.
        assert!(
            v.emitter_corners > 0 && v.emitter_corners <= 48,
            "{name}: {v:?}"
        );
        assert!(
            v.discontinuity_segments > 0 && v.swaths > 0,
            "{name}: {v:?}"
        );
        assert_eq!((v.emitter_edges, v.eee_candidates), (0, 0), "{name}: {v:?}");
        // The cones of the vertices some line from the outline grazes (the box's corners,
        // the ground's border), not the ground's flat inside, each traced over its grazed
        // arcs' edges at most.
        assert!(
            v.ve_cones > 0 && v.ve_cones < v.vertices_tested && v.ve_segments > 0,
            "{name}: {v:?}"
        );
        assert!(
            v.ve_wedges > 0 && v.ve_wedges <= v.ve_cone_edges,
            "{name}: {v:?}"
        );
        let (err, _) = mean_error(input, &opts, 2000, 256);
        assert!(err <= 0.04, "{name}: mean error {err}");
    }

    // The Cornell box under its emissive ceiling has EEE swaths (edges of the two blocks and
    // the walls): the output with them is valid, crack-free, deterministic and accurate.
    let cornell = shared_scene("CornellBox-Original/CornellBox-Original.glb");
    let light = ["--emissive-lights", "--no-scene-lights"];
    let (c2, c1) = (
        dir.path().join("cornell.glb"),
        dir.path().join("cornell_t1.glb"),
    );
    for (o, threads) in [(&c2, "2"), (&c1, "1")] {
        let mut a = vec!["bake", s(&cornell), "-o", s(o), "--area-events=all"];
        a.extend(light);
        a.extend(["--tolerance", "0.02", "--threads", threads, "-q"]);
        epsbake_ok(&a);
    }
    assert_deterministic_valid_crack_free(&cornell, &c2, &c1, "the Cornell box output");
    let opts = BakeOptions {
        emissive_lights: true,
        scene_lights: false,
        area_events: epsbake::visibility::area::AreaEvents::All,
        ..analytic(0.02)
    };
    let scene = epsbake::scene::load(&cornell).expect("load");
    let bake = epsbake::bake(&scene, &opts, &NoProgress).expect("bake");
    let v = bake.analytic.expect("analytic stats").visibility;
    assert!(v.eee_swaths > 0 && v.eee_segments > 0, "{v:?}");
    let (err, _) = mean_error(&cornell, &opts, 2000, 256);
    assert!(err <= 0.02, "Cornell box mean error with EEE swaths {err}");
}

/// Issue 4's invariants under scale and offset: the rect-light fixture scaled by 1e-3 and
/// 1e3 (ε relative, the light's size scaled with its node) and moved 1e6 away bakes to the
/// same refined topology (triangles and vertices per primitive, so the refinement decided
/// every split alike) with the same values to f32 rounding; with the area-light events
/// (EV, VE and EEE: `--area-events=all`) too; and so does a soft sun over the intersecting
/// boxes, whose contacts within rounding of a plane are contacts whatever their sign.
#[test]
fn soft_bake_is_scale_and_offset_invariant() {
    use epsbake::visibility::area::AreaEvents;
    for events in [
        AreaEvents::Off,
        AreaEvents::Corners,
        AreaEvents::CornersAndEdges,
        AreaEvents::All,
    ] {
        let opts = BakeOptions {
            area_events: events,
            ..analytic(0.02)
        };
        soft_bake_is_scale_and_offset_invariant_with("rect_light_over_plane.glb", &opts);
    }
    // A 5° soft sun over the intersecting boxes (coplanar tops and bottoms, sides ending in
    // each other's planes): with all its events its EEE swaths run along edges of
    // directions, from lines started beyond the scene.
    for events in [AreaEvents::Off, AreaEvents::All] {
        let sun = BakeOptions {
            area_events: events,
            scene_lights: false,
            suns: vec![epsbake::geom::DVec3::new(-0.4, -1.0, 0.3)],
            sun_angle_deg: 5.0,
            ..analytic(0.02)
        };
        soft_bake_is_scale_and_offset_invariant_with("intersecting_boxes.glb", &sun);
    }
}

fn soft_bake_is_scale_and_offset_invariant_with(name: &str, opts: &BakeOptions) {
    use crate::robust::{output_size, under_root};
    let events = opts.area_events;
    let bake =
        |scene: &epsbake::scene::Scene| epsbake::bake(scene, opts, &NoProgress).expect("bake");
    let base_scene = epsbake::scene::load(&fixture(name)).unwrap();
    let base = bake(&base_scene);
    let reference = output_size(&base_scene, &base);
    for (root, k) in [
        (serde_json::json!({"scale": [1e-3, 1e-3, 1e-3]}), 1e-3),
        (serde_json::json!({"scale": [1e3, 1e3, 1e3]}), 1e3),
        (serde_json::json!({"translation": [1e6, -1e6, 1e6]}), 1.0),
    ] {
        let scene = under_root(name, root.clone());
        let moved = bake(&scene);
        let ratio = moved.tolerance.eps / (k * base.tolerance.eps);
        assert!((ratio - 1.0).abs() < 1e-6, "{root}: ε ratio {ratio}");
        assert_eq!(
            output_size(&scene, &moved),
            reference,
            "{name} {root}, {events:?}"
        );
        for (a, b) in base.primitives.iter().zip(&moved.primitives) {
            let worst = a
                .factor
                .iter()
                .zip(&b.factor)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            assert!(
                worst <= 1e-5,
                "{name} {root}, {events:?}: values differ by {worst}"
            );
        }
    }
}

/// The rect-light fixture as triangle soup (no shared vertices) refines to the same number
/// of triangles with the same lit energy: the ε weld restores the connectivity the
/// refinement's shared-edge splits rely on.
#[test]
fn soft_bake_of_soup_matches_the_indexed_mesh() {
    use crate::robust::{lit_area, output_size, soup};
    let scene = epsbake::scene::load(&fixture("rect_light_over_plane.glb")).unwrap();
    let twin = soup(&scene);
    let opts = analytic(0.02);
    let a = epsbake::bake(&scene, &opts, &NoProgress).expect("bake");
    let b = epsbake::bake(&twin, &opts, &NoProgress).expect("bake");
    assert_eq!(output_size(&scene, &a).0, output_size(&twin, &b).0);
    let (p, q) = (lit_area(&scene, &a, 0), lit_area(&twin, &b, 0));
    assert!(
        (p - q).abs() <= 1e-6 * p.max(1.0),
        "lit {p} indexed, {q} as soup"
    );
}

/// The Cornell box's blocks rest on its floor: under a block the floor sees nothing, beside
/// it much of the ceiling light, a jump of no width along each footprint. The floor is split
/// along every footprint side (contact lines), each side shaded on its own, so refinement no
/// longer chases the jump down to its shortest edges: at `--tolerance 0.16` the floor took
/// 774 triangles before (461 of them within 6 cm of a footprint), and the output stays
/// crack-free, in range, validator-clean and independent of the thread count.
#[test]
fn cornell_floor_is_split_along_each_block_footprint() {
    use epsbake::geom::DVec3;
    let path = shared_scene("CornellBox-Original/CornellBox-Original.glb");
    let scene = epsbake::scene::load(&path).unwrap();
    let opts = BakeOptions {
        emissive_lights: true,
        scene_lights: false,
        ..analytic(0.16)
    };
    let bake = epsbake::bake(&scene, &opts, &NoProgress).expect("bake");
    crate::robust::assert_crack_free(&scene, &bake, "Cornell box", true);
    crate::robust::assert_values_in_range(&bake);
    let floor_y = scene
        .instances
        .iter()
        .flat_map(|i| i.positions.iter().map(|p| p.y))
        .fold(f64::INFINITY, f64::min);
    let on_floor = |p: &DVec3| (p.y - floor_y).abs() < 1e-6;
    let floor = scene
        .instances
        .iter()
        .position(|i| i.triangles.len() == 2 && i.positions.iter().all(on_floor))
        .expect("the floor");
    let outputs = crate::robust::output_triangles(&scene, &bake, 0);
    let floor_valued = &outputs
        .iter()
        .find(|(i, _)| *i == floor)
        .expect("the floor is baked")
        .1;
    let floor_tris: Vec<[DVec3; 3]> = floor_valued.iter().map(|(p, _)| *p).collect();
    // The floor's output edges, once each by their ends' positions.
    let key = |p: DVec3| p.to_array().map(f64::to_bits);
    let mut edges: Vec<([u64; 3], [u64; 3], DVec3, DVec3)> = floor_tris
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
        .map(|(a, b)| {
            let (a, b) = if key(a) <= key(b) { (a, b) } else { (b, a) };
            (key(a), key(b), a, b)
        })
        .collect();
    edges.sort_by_key(|e| (e.0, e.1));
    edges.dedup_by(|x, y| (x.0, x.1) == (y.0, y.1));
    let mut blocks = 0;
    for block in scene.instances.iter().filter(|i| i.triangles.len() == 12) {
        blocks += 1;
        let mut corners: Vec<DVec3> = block.positions.iter().copied().filter(on_floor).collect();
        corners.sort_by_key(|p| key(*p));
        corners.dedup_by(|a, b| a.distance(*b) < 1e-9);
        assert_eq!(corners.len(), 4, "{corners:?}");
        let centre = corners.iter().sum::<DVec3>() / 4.0;
        let angle = |p: &DVec3| (p.z - centre.z).atan2(p.x - centre.x);
        corners.sort_by(|a, b| angle(a).total_cmp(&angle(b)));
        for k in 0..4 {
            let (p, q) = (corners[k], corners[(k + 1) % 4]);
            let off = |x: DVec3| {
                let t = ((x - p).dot(q - p) / (q - p).length_squared()).clamp(0.0, 1.0);
                x.distance(p + (q - p) * t)
            };
            let covered: f64 = edges
                .iter()
                .filter(|e| off(e.2) < 1e-6 && off(e.3) < 1e-6)
                .map(|e| e.2.distance(e.3))
                .sum();
            let side = p.distance(q);
            assert!(
                (covered - side).abs() < 1e-6,
                "footprint side {p} – {q}: {covered} of {side} on floor edges"
            );
        }
        // Each side shaded on its own: dark under the block right up to the footprint,
        // lit beside it on the side facing the light (with shared vertices along the
        // footprint, one side took the other's values there).
        let inside = |x: DVec3| {
            (0..4).all(|k| {
                let (p, q) = (corners[k], corners[(k + 1) % 4]);
                (q.x - p.x) * (x.z - p.z) - (q.z - p.z) * (x.x - p.x) > 0.0
            })
        };
        let (mut under, mut lit_beside) = (0, 0);
        for (t, values) in floor_valued {
            let c = (t[0] + t[1] + t[2]) / 3.0;
            if inside(c) {
                under += 1;
                assert!(
                    values.iter().all(|&v| v < 1e-3),
                    "under a block: {values:?}"
                );
            } else if (0..3).any(|k| inside_or_on(&corners, t[k]) && values[k] > 0.3) {
                lit_beside += 1;
            }
        }
        assert!(
            under > 0 && lit_beside > 0,
            "{under} under, {lit_beside} lit beside"
        );
    }
    assert_eq!(blocks, 2);
    assert!(
        floor_tris.len() < 774,
        "{} floor triangles",
        floor_tris.len()
    );

    let dir = tempdir();
    let (o2, o1) = (dir.path().join("t2.glb"), dir.path().join("t1.glb"));
    for (o, threads) in [(&o2, "2"), (&o1, "1")] {
        epsbake_ok(&[
            "bake",
            s(&path),
            "-o",
            s(o),
            "--emissive-lights",
            "--no-scene-lights",
            "--tolerance",
            "0.16",
            "--threads",
            threads,
            "-q",
        ]);
    }
    assert_deterministic_valid_crack_free(&path, &o2, &o1, "the output");
}

/// Whether `x` lies within 1e-6 of the convex polygon `corners` (counter-clockwise in x, z)
/// or inside it.
fn inside_or_on(corners: &[epsbake::geom::DVec3], x: epsbake::geom::DVec3) -> bool {
    let n = corners.len();
    (0..n).all(|k| {
        let (p, q) = (corners[k], corners[(k + 1) % n]);
        let cross = (q.x - p.x) * (x.z - p.z) - (q.z - p.z) * (x.x - p.x);
        cross > -1e-6 * p.distance(q)
    })
}
