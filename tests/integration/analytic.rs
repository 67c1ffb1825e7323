//! The analytic bake of hard lights against the sampled ground truth: every point farther
//! than 3ε from a true shadow boundary is classified correctly.

use epsbake::accel::Bvh;
use epsbake::{BakeOptions, Method, NoProgress};

use crate::util::*;

fn check(path: &std::path::Path, points: usize) -> epsbake::reference::truth::ErrorReport {
    check_light(path, points, 0)
}

fn check_light(
    path: &std::path::Path,
    points: usize,
    light: usize,
) -> epsbake::reference::truth::ErrorReport {
    check_with(path, points, light, BakeOptions::default())
}

fn check_with(
    path: &std::path::Path,
    points: usize,
    light: usize,
    opts: BakeOptions,
) -> epsbake::reference::truth::ErrorReport {
    let scene = epsbake::scene::load(path).expect("load");
    let opts = BakeOptions {
        method: Method::Analytic,
        ..opts
    };
    let bake = epsbake::bake(&scene, &opts, &NoProgress).expect("bake");
    let bvh = Bvh::build(&bake.plan.occluder_triangles(&scene));
    let guard = 3.0 * bake.tolerance.eps;
    epsbake::reference::truth::compare(
        &scene,
        &bake.primitives,
        &bake.lights,
        light,
        &bvh,
        &bake.tolerance,
        64,
        points,
        guard,
        42,
    )
}

#[test]
fn fixtures_are_classified_correctly_away_from_boundaries() {
    let mut failures = Vec::new();
    for name in [
        "box_on_plane.glb",
        "box_on_plane_soup.glb",
        "box_on_plane_small.glb",
        "box_on_plane_large.glb",
        "box_on_plane_offset.glb",
        "box_resting.glb",
        "intersecting_boxes.glb",
        "collinear_leaves.glb",
        "coplanar_quads.glb",
        "cube_of_cubes_4.glb",
        "fine_sphere.glb",
    ] {
        let r = check(&fixture(name), 4000);
        eprintln!("{name}: {r:?}");
        if r.misclassified_far > 0 {
            failures.push(format!(
                "{name}: {} of {} far points wrong",
                r.misclassified_far, r.far_points
            ));
        }
        // Faces edge-on to the light (the cube sides under a vertical sun) count as near.
        assert!(
            r.far_points > r.points / 4,
            "{name}: enough points far from boundaries"
        );
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// With only the ground receiving, the occluders' events do not border a receiver face, so
/// the ESL casts decide which of them cut a swath: those whose fat ray is blocked before
/// meeting their native generators are dropped. The result must stay correct.
#[test]
fn ground_receivers_with_esl_validation_are_classified_correctly() {
    let mut failures = Vec::new();
    let mut dropped = 0;
    for name in [
        "box_on_plane.glb",
        "box_resting.glb",
        "intersecting_boxes.glb",
        "coplanar_quads.glb",
        "cube_of_cubes_4.glb",
        "fine_sphere.glb",
    ] {
        let mut opts = BakeOptions::default();
        opts.plan.receivers = Some(epsbake::plan::NameGlob::new("Ground"));
        let scene = epsbake::scene::load(&fixture(name)).expect("load");
        let bake = epsbake::bake(
            &scene,
            &BakeOptions {
                method: Method::Analytic,
                ..opts.clone()
            },
            &NoProgress,
        )
        .expect("bake");
        dropped += bake.analytic.unwrap().visibility.esl_cuts_dropped;
        let r = check_with(&fixture(name), 4000, 0, opts);
        eprintln!("{name} (ground only): {r:?}");
        if r.misclassified_far > 0 {
            failures.push(format!(
                "{name}: {} of {} far points wrong",
                r.misclassified_far, r.far_points
            ));
        }
        assert!(r.far_points > r.points / 4, "{name}: enough far points");
    }
    assert!(failures.is_empty(), "{failures:#?}");
    assert!(dropped > 0, "some invalid ESLs left their swaths uncut");
}

/// The report's blocker predicates are in use where the fixtures call for them: faces
/// smaller than ε (the fine sphere) build multi-faces that stop fat rays; the aligned cube
/// of cubes has degenerate ESLs.
#[test]
fn blocker_predicates_show_in_the_report() {
    let stats = |name: &str| {
        let scene = epsbake::scene::load(&fixture(name)).expect("load");
        let opts = BakeOptions {
            method: Method::Analytic,
            ..Default::default()
        };
        let bake = epsbake::bake(&scene, &opts, &NoProgress).expect("bake");
        bake.analytic.expect("analytic stats").visibility
    };
    let sphere = stats("fine_sphere.glb");
    assert!(sphere.multi_faces > 0, "{sphere:?}");
    assert!(sphere.degenerate_esls > 0, "{sphere:?}");
    // The sphere's swaths are its true silhouette, whose lines graze it: nothing to block
    // there. The spider's legs cross the lines of other parts' swaths: the multi-faces of
    // their small faces stop those lines.
    let spider = epsbake::scene::with_ground_plane(
        epsbake::scene::load(&shared_scene("spider/spider.glb")).expect("load"),
        3.0,
    )
    .expect("ground plane");
    let opts = BakeOptions {
        method: Method::Analytic,
        suns: vec![glam::DVec3::new(0.3, -1.0, 0.2)],
        scene_lights: false,
        ..Default::default()
    };
    let bake = epsbake::bake(&spider, &opts, &NoProgress).expect("bake");
    let spider = bake.analytic.expect("analytic stats").visibility;
    assert!(
        spider.multi_faces > 0 && spider.multi_face_blocks > 0,
        "{spider:?}"
    );
    // Every swath piece's midline is a fat ray too, and the legs' multi-faces stop some.
    assert_eq!(spider.midline_fat_rays, spider.midlines_cast, "{spider:?}");
    assert!(spider.midlines_blocked_multi_face > 0, "{spider:?}");
    let cubes = stats("cube_of_cubes_4.glb");
    assert!(cubes.degenerate_esls > 0, "{cubes:?}");
    let quads = stats("coplanar_quads.glb");
    assert!(quads.blocker_fans > 0, "{quads:?}");
    for v in [sphere, cubes, quads] {
        assert_eq!(
            v.esl_candidates,
            v.esls + v.degenerate_esls + v.esls_redundant + v.esls_invalid,
            "{v:?}"
        );
    }
}

/// Output triangle and vertex counts of an analytic bake.
fn topology(path: &std::path::Path) -> (usize, usize) {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    let o = epsbake_ok(&[
        "bake",
        s(path),
        "-o",
        s(&out),
        "--method",
        "analytic",
        "--json",
    ]);
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    (
        r["output_triangles"].as_u64().unwrap() as usize,
        r["output_vertices"].as_u64().unwrap() as usize,
    )
}

#[test]
fn same_topology_scaled_offset_and_as_soup() {
    let reference = topology(&fixture("box_on_plane.glb"));
    for name in [
        "box_on_plane_small.glb",
        "box_on_plane_large.glb",
        "box_on_plane_offset.glb",
    ] {
        assert_eq!(topology(&fixture(name)), reference, "{name}");
    }
    // Soup has the same shadows (checked above against the truth) and triangle count; its
    // vertices are not shared, so there are more of them.
    assert_eq!(topology(&fixture("box_on_plane_soup.glb")).0, reference.0);
}

#[test]
fn real_assets_on_a_ground_plane_validate() {
    let dir = tempdir();
    let mut outs = Vec::new();
    for (i, rel) in [
        "kenney-nature/cactus_tall.glb",
        "suzanne/suzanne.glb",
        "spider/Spider_binary_soup.glb",
    ]
    .iter()
    .enumerate()
    {
        let out = dir.path().join(format!("a{i}.glb"));
        let o = epsbake_ok(&[
            "bake",
            s(&shared_scene(rel)),
            "-o",
            s(&out),
            "--method",
            "analytic",
            "--sun",
            "0.3,-1,0.2",
            "--ground-plane",
            "--json",
        ]);
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(r["analytic"]["faces_refacet_failed"], 0, "{rel}");
        outs.push(out);
    }
    let files: Vec<&std::path::Path> = outs.iter().map(|p| p.as_path()).collect();
    assert_valid(&files);
}

/// Total length of welded boundary edges and the non-manifold edge count, over all
/// instances.
pub(crate) fn open_edges(path: &std::path::Path) -> (f64, usize, usize) {
    let scene = epsbake::scene::load(path).unwrap();
    let eps = epsbake::geom::Tolerance::resolve(Default::default(), scene.bounds.diagonal()).eps;
    let p = epsbake::mesh::prepare(&scene, eps * 0.01);
    let mut length = 0.0;
    for m in &p.instances {
        for (e, edge) in m.topology.edges.iter().enumerate() {
            if m.topology.faces_of_edge(e as u32).len() == 1 {
                let [a, b] = edge.v.map(|v| m.weld.positions[v as usize]);
                length += (b - a).length();
            }
        }
    }
    (length, p.summary.nonmanifold_edges, p.summary.triangles)
}

#[test]
fn refacetized_output_has_no_cracks() {
    // Splitting faces must not open the mesh: a crack or T-junction would turn interior
    // edges into boundary, so the welded boundary's total length and the non-manifold edges
    // of the output are those of the input (splitting a boundary edge keeps its length).
    let dir = tempdir();
    for name in [
        "box_on_plane.glb",
        "box_on_plane_soup.glb",
        "box_resting.glb",
        "intersecting_boxes.glb",
        "cube_of_cubes_4.glb",
        "coplanar_quads.glb",
        "collinear_leaves.glb",
        "fine_sphere.glb",
    ] {
        let out = dir.path().join(name);
        epsbake_ok(&[
            "bake",
            s(&fixture(name)),
            "-o",
            s(&out),
            "--method",
            "analytic",
            "-q",
        ]);
        let (bi, ni, ti) = open_edges(&fixture(name));
        let (bo, no, to) = open_edges(&out);
        assert!(to > ti, "{name}: faces were split");
        assert!(
            (bo - bi).abs() <= 1e-6 * bi.max(1.0),
            "{name}: boundary length {bi} → {bo}"
        );
        assert_eq!(no, ni, "{name}: non-manifold edges");
    }
}

/// Light `l` of the Blender export with a spot light and a point light over a plane and a
/// sphere, against the truth.
fn metallic_sphere_light(l: usize) {
    let path = shared_scene("blenderio-05_metallic_sphere_light/05_metallic_sphere_light.glb");
    // The spot's cone is narrow (20°): most points are outside it, and left out.
    let r = check_light(&path, 20_000, l);
    eprintln!("light {l}: {r:?}");
    assert_eq!(r.misclassified_far, 0, "light {l}: {r:?}");
    assert!(r.far_points > 300, "light {l}: {r:?}");
}

#[test]
fn spot_light_is_classified_correctly() {
    metallic_sphere_light(0);
}

#[test]
fn point_light_is_classified_correctly() {
    metallic_sphere_light(1);
}

#[test]
fn shuffled_triangles_bake_the_same_shadows() {
    // Order independence: the same faces in another order give the same output size and
    // no misclassified point.
    for name in [
        "box_on_plane.glb",
        "intersecting_boxes.glb",
        "cube_of_cubes_4.glb",
    ] {
        let scene = epsbake::scene::load(&fixture(name)).unwrap();
        let mut shuffled = scene.clone();
        let mut rng = epsbake::geom::rng::SplitMix64::new(99);
        for inst in &mut shuffled.instances {
            for i in (1..inst.triangles.len()).rev() {
                let j = (rng.next_u64() % (i as u64 + 1)) as usize;
                inst.triangles.swap(i, j);
            }
            // Rotate each triangle's corners too (same winding).
            for t in &mut inst.triangles {
                t.rotate_left((rng.next_u64() % 3) as usize);
            }
        }
        let opts = BakeOptions {
            method: Method::Analytic,
            ..Default::default()
        };
        let count = |scene: &epsbake::scene::Scene| {
            let bake = epsbake::bake(scene, &opts, &NoProgress).unwrap();
            let tris: usize = bake
                .primitives
                .iter()
                .map(|b| match &b.geometry {
                    epsbake::baked::BakedGeometry::Original { .. } => {
                        scene.instances[b.instance].triangles.len()
                    }
                    epsbake::baked::BakedGeometry::Refaceted { triangles, .. } => triangles.len(),
                })
                .sum();
            let bvh = Bvh::build(&bake.plan.occluder_triangles(scene));
            let r = epsbake::reference::truth::compare(
                scene,
                &bake.primitives,
                &bake.lights,
                0,
                &bvh,
                &bake.tolerance,
                64,
                4000,
                3.0 * bake.tolerance.eps,
                5,
            );
            (tris, r.misclassified_far)
        };
        let (a, wrong_a) = count(&scene);
        let (b, wrong_b) = count(&shuffled);
        assert_eq!((wrong_a, wrong_b), (0, 0), "{name}");
        assert_eq!(a, b, "{name}: output triangles, in order and shuffled");
    }
}
