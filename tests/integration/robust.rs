//! The analytic bake at the extremes (issue 6): the cube of cubes with the light exactly
//! along the grid, collinear and coplanar features, contact, interpenetration, faces
//! smaller than ε, soup against indexed twins, CAD soup with zero-area and non-manifold
//! faces, and numeric range (scale, offset, ε sweep). Each case checks its expected
//! outcome: completes, crack-free, values in [0, 1], and every point farther than 3ε from a
//! true boundary classified as the sampled truth says; figures go to ROBUSTNESS.md.

use std::path::Path;
use std::time::Instant;

use epsbake::baked::BakedGeometry;
use epsbake::geom::{DVec3, EpsilonSpec};
use epsbake::reference::subdivide::eval;
use epsbake::reference::truth::ErrorReport;
use epsbake::scene::{GltfFile, Scene};
use epsbake::{Bake, BakeOptions, Method, NoProgress};
use serde_json::{json, Value};

use crate::bad_input::{pack_glb, split_glb};
use crate::util::*;

pub(crate) fn load(path: &Path) -> Scene {
    epsbake::scene::load(path).unwrap_or_else(|e| panic!("{e}"))
}

pub(crate) fn with_ground(scene: Scene) -> Scene {
    epsbake::scene::with_ground_plane(scene, 3.0).expect("ground plane")
}

pub(crate) fn options(eps: EpsilonSpec, suns: &[DVec3]) -> BakeOptions {
    BakeOptions {
        method: Method::Analytic,
        epsilon: eps,
        suns: suns.to_vec(),
        ..Default::default()
    }
}

pub(crate) fn analytic(scene: &Scene, opts: &BakeOptions) -> Bake {
    epsbake::bake(scene, opts, &NoProgress).unwrap_or_else(|e| panic!("bake: {e}"))
}

/// The bake of light `light` against the sampled truth at `points` random points, guard 3ε.
pub(crate) fn truth(scene: &Scene, bake: &Bake, light: usize, points: usize) -> ErrorReport {
    bake.truth_check(scene, light, points)
}

/// An output triangle: its corners (world minus origin) and its corners' values.
pub(crate) type ValuedTriangle = ([DVec3; 3], [f64; 3]);

/// Each baked primitive's output triangles with their world corners and values of `light`.
pub(crate) fn output_triangles(
    scene: &Scene,
    bake: &Bake,
    light: usize,
) -> Vec<(usize, Vec<ValuedTriangle>)> {
    bake.primitives
        .iter()
        .map(|b| {
            let inst = &scene.instances[b.instance];
            let (verts, tris) = b.geometry.mesh(&inst.triangles);
            let out = tris
                .iter()
                .map(|t| {
                    (
                        t.map(|v| eval(&inst.positions, &verts[v as usize])),
                        t.map(|v| b.visibility[v as usize * b.light_count + light] as f64),
                    )
                })
                .collect();
            (b.instance, out)
        })
        .collect()
}

/// Output (triangles, vertices) over all baked primitives, and per primitive.
pub(crate) fn output_size(scene: &Scene, bake: &Bake) -> (usize, usize, Vec<(usize, usize)>) {
    let mut per = Vec::new();
    for b in &bake.primitives {
        let t = match &b.geometry {
            BakedGeometry::Original { .. } => scene.instances[b.instance].triangles.len(),
            BakedGeometry::Refaceted { triangles, .. } => triangles.len(),
        };
        per.push((t, b.geometry.vertex_count()));
    }
    (
        per.iter().map(|p| p.0).sum(),
        per.iter().map(|p| p.1).sum(),
        per,
    )
}

/// Every baked value finite and in [0, 1].
pub(crate) fn assert_values_in_range(bake: &Bake) {
    for b in &bake.primitives {
        for &v in b.visibility.iter().chain(&b.factor) {
            assert!((0.0..=1.0).contains(&v), "value {v}");
        }
    }
}

/// Welded boundary length and non-manifold edges of a triangle set.
fn open_edges(positions: &[DVec3], triangles: &[[u32; 3]], weld: f64) -> (f64, usize) {
    let m = epsbake::mesh::prepare_instance(positions, triangles, weld);
    let mut length = 0.0;
    let mut nonmanifold = 0;
    for (e, edge) in m.topology.edges.iter().enumerate() {
        let faces = m.topology.faces_of_edge(e as u32).len();
        if faces == 1 {
            let [a, b] = edge.v.map(|v| m.weld.positions[v as usize]);
            length += (b - a).length();
        } else if faces > 2 {
            nonmanifold += 1;
        }
    }
    (length, nonmanifold)
}

/// Crack-free: each refaceted primitive's welded boundary length is its input's (a crack or
/// T-junction turns interior edges into boundary), and so are its non-manifold edges when
/// `manifold` — not for interpenetrating parts, where split points of two parts on their
/// intersection line coincide and welding joins the parts there.
pub(crate) fn assert_crack_free(scene: &Scene, bake: &Bake, what: &str, manifold: bool) {
    assert_cracks(
        scene,
        bake,
        what,
        if manifold {
            Cracks::None
        } else {
            Cracks::NoBoundary
        },
    );
}

/// What [`check_scene_with`] asserts about cracks.
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Cracks {
    /// Boundary length and non-manifold edges kept.
    None,
    /// Boundary length kept (interpenetrating parts: see [`assert_crack_free`]).
    NoBoundary,
    /// Not checked (a known failure, asserted by an ignored test).
    Unchecked,
}

fn assert_cracks(scene: &Scene, bake: &Bake, what: &str, cracks: Cracks) {
    if cracks == Cracks::Unchecked {
        return;
    }
    let manifold = cracks == Cracks::None;
    let weld = bake.tolerance.eps * 0.01;
    for b in &bake.primitives {
        let BakedGeometry::Refaceted {
            vertices,
            triangles,
        } = &b.geometry
        else {
            continue;
        };
        let inst = &scene.instances[b.instance];
        let out: Vec<DVec3> = vertices.iter().map(|r| eval(&inst.positions, r)).collect();
        let (li, ni) = open_edges(&inst.positions, &inst.triangles, weld);
        let (lo, no) = open_edges(&out, triangles, weld);
        // No new boundary. The output may have less: where the bake welded (at ε) two
        // input edges that the check's weld (ε/100) keeps apart, both are split at the same
        // canonical parameters, and near their common end the split points fall within ε/100
        // of each other, so the check joins pieces the input leaves open (2CylinderEngine).
        assert!(
            lo - li <= 1e-6 * li.max(bake.tolerance.scene_diagonal),
            "{what}: instance {} ({}): boundary length {li} → {lo}",
            b.instance,
            inst.node_name
        );
        if manifold {
            assert_eq!(
                no, ni,
                "{what}: instance {}: non-manifold edges",
                b.instance
            );
        }
    }
}

/// The baked value of `light` at world point `p` (relative to the scene origin) on
/// instance `instance`, interpolated in the output triangle that contains it.
pub(crate) fn value_at(
    scene: &Scene,
    bake: &Bake,
    instance: usize,
    light: usize,
    p: DVec3,
) -> Option<f64> {
    let tol = bake.tolerance.eps * 1e-3;
    for (i, tris) in output_triangles(scene, bake, light) {
        if i != instance {
            continue;
        }
        for (c, v) in tris {
            let n = (c[1] - c[0]).cross(c[2] - c[0]);
            let area2 = n.length_squared();
            if area2 <= 0.0 {
                continue;
            }
            if (p - c[0]).dot(n).abs() > tol * area2.sqrt() {
                continue;
            }
            let w0 = (c[2] - c[1]).cross(p - c[1]).dot(n) / area2;
            let w1 = (c[0] - c[2]).cross(p - c[2]).dot(n) / area2;
            let w2 = 1.0 - w0 - w1;
            let slack = 1e-9;
            if w0 >= -slack && w1 >= -slack && w2 >= -slack {
                return Some(w0 * v[0] + w1 * v[1] + w2 * v[2]);
            }
        }
    }
    None
}

/// The baked value of light 0 on the fixture's node "Ground" at world (x, z), its top
/// taken as the ground's lowest vertex (origin-relative).
pub(crate) fn ground_value_at<'a>(
    scene: &'a Scene,
    bake: &'a Bake,
) -> impl Fn(f64, f64) -> f64 + 'a {
    let ground = scene
        .instances
        .iter()
        .position(|i| i.node_name == "Ground")
        .expect("ground");
    let y = scene.instances[ground]
        .positions
        .iter()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min);
    move |x: f64, z: f64| {
        let p = DVec3::new(x - scene.origin.x, y, z - scene.origin.z);
        value_at(scene, bake, ground, 0, p).expect("on the ground")
    }
}

/// ∫ value dA over the output triangles of `light`: the lit area.
pub(crate) fn lit_area(scene: &Scene, bake: &Bake, light: usize) -> f64 {
    output_triangles(scene, bake, light)
        .iter()
        .flat_map(|(_, t)| t)
        .map(|(c, v)| (c[1] - c[0]).cross(c[2] - c[0]).length() * 0.5 * (v[0] + v[1] + v[2]) / 3.0)
        .sum()
}

/// The full check of one scene: bake, values, cracks, truth. Returns (bake, truth, seconds).
fn check_scene(
    scene: &Scene,
    opts: &BakeOptions,
    what: &str,
    points: usize,
) -> (Bake, ErrorReport, f64) {
    check_scene_with(scene, opts, what, points, Cracks::None)
}

/// [`check_scene`] for interpenetrating parts (see [`assert_crack_free`]).
fn check_scene_with(
    scene: &Scene,
    opts: &BakeOptions,
    what: &str,
    points: usize,
    cracks: Cracks,
) -> (Bake, ErrorReport, f64) {
    let t = Instant::now();
    let bake = analytic(scene, opts);
    let seconds = t.elapsed().as_secs_f64();
    assert_values_in_range(&bake);
    assert_cracks(scene, &bake, what, cracks);
    let stats = bake.analytic.expect("analytic stats");
    assert_eq!(stats.faces_refacet_failed, 0, "{what}: refacet failures");
    let mut worst = ErrorReport::default();
    for l in 0..bake.lights.len() {
        let r = truth(scene, &bake, l, points);
        assert_eq!(
            r.misclassified_far, 0,
            "{what}: light {l}: {} of {} far points misclassified: {r:?}",
            r.misclassified_far, r.far_points
        );
        assert!(r.far_points > 0, "{what}: no far points: {r:?}");
        if r.mean_abs_error >= worst.mean_abs_error {
            worst = r;
        }
    }
    let (tris, verts, _) = output_size(scene, &bake);
    eprintln!(
        "{what}: {:.3} s, {} → {tris} triangles, {verts} vertices, ε = {:.3e}, mean error {:.5}, far points {}",
        seconds,
        scene.instances.iter().map(|i| i.triangles.len()).sum::<usize>(),
        bake.tolerance.eps,
        worst.mean_abs_error,
        worst.far_points
    );
    (bake, worst, seconds)
}

fn default_opts() -> BakeOptions {
    options(EpsilonSpec::default(), &[])
}

#[test]
fn cube_of_cubes_10_with_the_sun_along_the_grid() {
    let scene = load(&fixture("cube_of_cubes.glb"));
    let (bake, _, seconds) = check_scene(&scene, &default_opts(), "cube_of_cubes 10³", 20_000);
    // Seconds, not the paper's 20 minutes (an unoptimised test build on a shared machine).
    assert!(seconds < 60.0, "{seconds} s");
    // The ground under the block's footprint (x, z ∈ [−7, 7]) sees no light between the
    // columns: the 0.5 m gaps are open along the light, so they are lit, and the cubes'
    // shadows are exact squares. A point under a column centre is dark, a gap centre lit.
    let at = ground_value_at(&scene, &bake);
    let first = -6.75; // the first column's centre: centres 1.5 m apart around 0
    for i in 0..10 {
        let c = first + 1.5 * i as f64;
        assert!(at(c, c) < 1e-9, "under column {i}");
        assert!(at(c + 0.75, c) > 1.0 - 1e-9, "gap after column {i}");
    }
}

#[test]
fn collinear_and_coplanar_features() {
    for name in ["collinear_leaves.glb", "coplanar_quads.glb"] {
        let scene = load(&fixture(name));
        check_scene(&scene, &default_opts(), name, 20_000);
    }
    // Receivers coplanar with the light: under a sun exactly along −Y every vertical cube
    // face contains the light direction. Their values are a convention (edge-on: 1 on an
    // open sheet, the body's own shadow on a closed one); the ground and the tops are exact.
    let scene = load(&fixture("cube_of_cubes_4.glb"));
    check_scene(
        &scene,
        &default_opts(),
        "cube_of_cubes_4 (edge-on sides)",
        20_000,
    );
    // The same leaves under a sun exactly along their collinear direction s (given on the
    // command line in f64, without the node quaternion's f32 rounding).
    let scene = load(&fixture("collinear_leaves.glb"));
    let opts = BakeOptions {
        scene_lights: false,
        ..options(EpsilonSpec::default(), &[DVec3::new(0.25, -0.5, 0.5)])
    };
    check_scene(
        &scene,
        &opts,
        "collinear_leaves, sun exactly along s",
        20_000,
    );
}

#[test]
fn a_box_resting_on_the_ground_has_a_contact_shadow_without_leaks() {
    let scene = load(&fixture("box_resting.glb"));
    let (bake, _, _) = check_scene(&scene, &default_opts(), "box_resting", 20_000);
    let ground = scene
        .instances
        .iter()
        .position(|i| i.node_name == "Ground")
        .unwrap();
    let o = scene.origin;
    let at = |x: f64, z: f64| {
        value_at(&scene, &bake, ground, 0, DVec3::new(x, 0.0, z) - o).expect("on the ground")
    };
    let eps = bake.tolerance.eps;
    // Under the box (its footprint x, z ∈ [−0.5, 0.5]): no light leaks.
    for (x, z) in [(0.0, 0.0), (0.49, 0.49), (-0.49, 0.2), (0.3, -0.49)] {
        assert!(at(x, z) < 1e-9, "under the box at ({x}, {z})");
    }
    // The sun travels along (0.5, −1, 0.3): the shadow leaves the footprint toward +x, +z.
    // It starts at the contact edge: just beyond the +x side (4ε away) is dark, just beyond
    // the −x side is lit, and the lit side has no acne.
    assert!(
        at(0.5 + 4.0 * eps, 0.0) < 1e-9,
        "shadow starts at the +x contact edge"
    );
    assert!(
        at(0.0, 0.5 + 4.0 * eps) < 1e-9,
        "shadow starts at the +z contact edge"
    );
    assert!(
        at(-0.5 - 4.0 * eps, 0.0) > 1.0 - 1e-9,
        "lit right beyond the −x contact edge"
    );
    assert!(
        at(0.0, -0.5 - 4.0 * eps) > 1.0 - 1e-9,
        "lit right beyond the −z contact edge"
    );
    for k in 0..20 {
        let t = k as f64 / 19.0;
        assert!(
            at(-4.0 + 3.0 * t, -4.0 + 7.5 * t) > 1.0 - 1e-9,
            "acne at step {k}"
        );
    }
    // The box's lit faces are lit everywhere (no self-shadow acne on the top).
    let bx = scene
        .instances
        .iter()
        .position(|i| i.node_name == "Box")
        .unwrap();
    for (x, z) in [(0.0, 0.0), (0.45, 0.45), (-0.45, 0.45)] {
        let v = value_at(&scene, &bake, bx, 0, DVec3::new(x, 1.0, z) - o).expect("on the top");
        assert!(v > 1.0 - 1e-9, "box top at ({x}, {z}): {v}");
    }
}

#[test]
fn interpenetrating_parts() {
    let scene = load(&fixture("intersecting_boxes.glb"));
    check_scene(&scene, &default_opts(), "intersecting_boxes", 20_000);
    let sun = [DVec3::new(0.3, -1.0, 0.2)];
    for rel in [
        "suzanne/suzanne.glb",
        "kenney-nature/cactus_tall.glb",
        "kenney-nature/cactus_short.glb",
        "kenney-nature/tree_oak.glb",
        "kenney-nature/tree_pineRoundA.glb",
        "kenney-nature/tree_detailed.glb",
    ] {
        let scene = with_ground(load(&shared_scene(rel)));
        check_scene_with(
            &scene,
            &options(EpsilonSpec::default(), &sun),
            rel,
            20_000,
            Cracks::NoBoundary,
        );
    }
}

#[test]
fn faces_smaller_than_eps_merge_without_cracks_as_eps_grows() {
    let scene = load(&fixture("fine_sphere.glb"));
    let mut last = usize::MAX;
    for rel in [1e-5, 1e-4, 1e-3] {
        let (bake, _, _) = check_scene(
            &scene,
            &options(EpsilonSpec::Relative(rel), &[]),
            &format!("fine_sphere ε_rel {rel}"),
            20_000,
        );
        let (tris, _, _) = output_size(&scene, &bake);
        assert!(tris <= last, "ε_rel {rel}: {tris} triangles after {last}");
        last = tris;
    }
}

/// A dense grass patch (Kenney grass_large: crossed blades) on a ground plane, at ε_rel
/// 1e-4, 1e-3, 1e-2: completes without cracks (boundary kept), values in range, no refacet
/// failure, mean error within the README's 0.002 at the default ε. `exact`: also no misclassified point far
/// from boundaries; `monotone`: an output that does not grow with ε.
fn grass(exact: bool, monotone: bool) {
    let scene = with_ground(load(&shared_scene("kenney-nature/grass_large.glb")));
    let sun = [DVec3::new(0.3, -1.0, 0.2)];
    let (mut last, mut last_passed) = (usize::MAX, 0);
    for rel in [1e-4, 1e-3, 1e-2] {
        let opts = options(EpsilonSpec::Relative(rel), &sun);
        let what = format!("grass_large ε_rel {rel}");
        let bake = if exact {
            check_scene_with(&scene, &opts, &what, 20_000, Cracks::NoBoundary).0
        } else {
            let t = Instant::now();
            let bake = analytic(&scene, &opts);
            assert_values_in_range(&bake);
            assert_cracks(&scene, &bake, &what, Cracks::NoBoundary);
            assert_eq!(bake.analytic.unwrap().faces_refacet_failed, 0, "{what}");
            let r = truth(&scene, &bake, 0, 20_000);
            eprintln!(
                "{what}: {:.3} s, {} triangles, {r:?}",
                t.elapsed().as_secs_f64(),
                output_size(&scene, &bake).0
            );
            if rel <= 1e-4 {
                assert!(r.mean_abs_error < 0.002, "{what}: {r:?}");
            }
            bake
        };
        let (tris, _, _) = output_size(&scene, &bake);
        // The one way the output may grow with ε: lines passing within ε of an occluder's
        // edge are touched, not blocked (the paper's rule: never block a line that should
        // pass), so more midlines whose line an occluder face crosses pass at a larger ε
        // and land their pieces inside that occluder's shadow (triangles, no wrong value:
        // the far points are checked above). Then the growth must stay small.
        let passed = bake.analytic.unwrap().visibility.midlines_passed_crossed;
        if monotone && tris > last {
            assert!(
                passed > last_passed && tris * 100 <= last * 101,
                "{what}: {tris} triangles after {last} ({passed} midlines passed by ε-contact after {last_passed})"
            );
        }
        (last, last_passed) = (tris, passed);
    }
}

#[test]
fn dense_grass_merges_without_cracks_as_eps_grows() {
    grass(false, false);
}

#[test]
fn dense_grass_is_exact_away_from_boundaries() {
    grass(true, false);
}

#[test]
fn dense_grass_output_does_not_grow_with_eps() {
    grass(true, true);
}

/// Issue 3's real scenes on a ground plane under the sun (0.3, −1, 0.2), at the given
/// ε_rel: no far point wrong (20,000 truth points), values in range, no refacet failure,
/// boundary kept. The default ε of the cacti and the spider soup is checked above.
fn real_scene_at(rel_path: &str, eps_rel: &[f64]) {
    let scene = with_ground(load(&shared_scene(rel_path)));
    let sun = [DVec3::new(0.3, -1.0, 0.2)];
    for &rel in eps_rel {
        check_scene_with(
            &scene,
            &options(EpsilonSpec::Relative(rel), &sun),
            &format!("{rel_path} ε_rel {rel}"),
            20_000,
            Cracks::NoBoundary,
        );
    }
}

#[test]
fn real_scenes_are_exact_away_from_boundaries_at_larger_eps() {
    real_scene_at("kenney-nature/cactus_tall.glb", &[1e-3, 1e-2]);
    real_scene_at("kenney-nature/cactus_short.glb", &[1e-2]);
    real_scene_at("spider/Spider_binary_soup.glb", &[1e-3, 1e-2]);
    real_scene_at("polyhaven-dandelion_01/dandelion_01.gltf", &[1e-3, 1e-2]);
}

#[test]
fn dandelion_is_exact_away_from_boundaries() {
    real_scene_at("polyhaven-dandelion_01/dandelion_01.gltf", &[1e-4]);
}

#[test]
fn bunny_is_exact_away_from_boundaries() {
    real_scene_at("stanford-bunny/bun_zipper.glb", &[1e-4, 1e-3, 1e-2]);
}

/// cactus_short at ε_rel 1e-3: its 1 "far" point wrong of 19,299 (3 of 96,545 at 100,000)
/// lay 0.06–0.34ε from a true boundary on a sliver 1–2ε wide; the truth's one guard ring
/// stepped off the sliver (inside the cactus, all shadow) and missed it. The guard now
/// probes three rings (`reference::truth::compare`).
#[test]
fn real_scenes_are_exact_away_from_boundaries_at_eps_1e_3() {
    real_scene_at("kenney-nature/cactus_short.glb", &[1e-3]);
}

/// Issue 3: the misclassified area (points on the wrong side of ½, boundaries included)
/// shrinks with ε: it is the band within about ε of the true boundaries where ε-visibility
/// may merge or move them. Spider_binary_soup + ground, 20,000 points: 297 / 3 / 0 wrong
/// at ε_rel 1e-2 / 1e-3 / 1e-4, so each step is a factor of 10 or more, far beyond the
/// points' noise; asserted: at least halved at each step, none at 1e-4 beyond 0.05%.
#[test]
fn misclassified_area_shrinks_with_eps() {
    let scene = with_ground(load(&shared_scene("spider/Spider_binary_soup.glb")));
    let sun = [DVec3::new(0.3, -1.0, 0.2)];
    let areas: Vec<f64> = [1e-2, 1e-3, 1e-4]
        .iter()
        .map(|&rel| {
            let bake = analytic(&scene, &options(EpsilonSpec::Relative(rel), &sun));
            let r = truth(&scene, &bake, 0, 20_000);
            eprintln!("Spider_binary_soup ε_rel {rel}: {r:?}");
            r.misclassified_area
        })
        .collect();
    assert!(areas[0] > 0.0, "{areas:?}");
    for w in areas.windows(2) {
        assert!(
            w[1] <= 0.5 * w[0],
            "misclassified area against ε: {areas:?}"
        );
    }
    assert!(areas[2] <= 5e-4, "{areas:?}");
}

/// The scene with every triangle given its own three vertices.
pub(crate) fn soup(scene: &Scene) -> Scene {
    let mut s = scene.clone();
    for inst in &mut s.instances {
        let positions: Vec<DVec3> = inst
            .triangles
            .iter()
            .flat_map(|t| t.map(|v| inst.positions[v as usize]))
            .collect();
        inst.triangles = (0..inst.triangles.len() as u32)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect();
        inst.positions = positions;
    }
    s
}

/// Bakes `scene` and its soup twin; asserts the lit areas agree and returns the output
/// triangles of both.
fn soup_twin_triangles(name: &str, scene: &Scene) -> (usize, usize) {
    let sun = [DVec3::new(0.3, -1.0, 0.2)];
    let opts = options(
        EpsilonSpec::default(),
        if name == "spider.glb" { &sun } else { &[] },
    );
    let indexed = analytic(scene, &opts);
    let twin = soup(scene);
    // The spider's legs interpenetrate its body.
    let cracks = if name == "spider.glb" {
        Cracks::NoBoundary
    } else {
        Cracks::None
    };
    let (twin_bake, _, _) =
        check_scene_with(&twin, &opts, &format!("{name} as soup"), 8000, cracks);
    let (a, b) = (lit_area(scene, &indexed, 0), lit_area(&twin, &twin_bake, 0));
    assert!(
        (a - b).abs() <= 1e-9 * a.abs().max(1.0),
        "{name}: lit area {a} indexed, {b} as soup"
    );
    let (ta, _, _) = output_size(scene, &indexed);
    let (tb, _, _) = output_size(&twin, &twin_bake);
    if ta != tb {
        let stats = |b: &Bake| b.analytic.as_ref().map(|a| (a.visibility, a.refacet));
        eprintln!(
            "{name}: {ta} triangles indexed, {tb} as soup\nindexed {:?}\nas soup {:?}",
            stats(&indexed),
            stats(&twin_bake)
        );
    }
    (ta, tb)
}

fn spider_with_ground() -> Scene {
    with_ground(load(&shared_scene("spider/spider.glb")))
}

#[test]
fn soup_twins_cast_the_same_shadows() {
    for name in [
        "box_on_plane.glb",
        "box_resting.glb",
        "collinear_leaves.glb",
        "coplanar_quads.glb",
        "intersecting_boxes.glb",
        "cube_of_cubes_4.glb",
        "fine_sphere.glb",
        "box_on_plane_offset.glb",
    ] {
        let (ta, tb) = soup_twin_triangles(name, &load(&fixture(name)));
        assert_eq!(ta, tb, "{name}: output triangles indexed and as soup");
    }
    // The spider's lit area agrees; its triangle count does not (see the ignored test).
    soup_twin_triangles("spider.glb", &spider_with_ground());
}

#[test]
fn spider_soup_twin_has_the_same_triangles() {
    let (ta, tb) = soup_twin_triangles("spider.glb", &spider_with_ground());
    assert_eq!(ta, tb, "spider.glb: output triangles indexed and as soup");
}

/// The scene with exactly equal positions merged into one vertex (an indexed twin of soup).
pub(crate) fn indexed(scene: &Scene) -> Scene {
    let mut s = scene.clone();
    for inst in &mut s.instances {
        let mut ids = std::collections::HashMap::new();
        let mut positions = Vec::new();
        let remap: Vec<u32> = inst
            .positions
            .iter()
            .map(|p| {
                *ids.entry(p.to_array().map(f64::to_bits))
                    .or_insert_with(|| {
                        positions.push(*p);
                        positions.len() as u32 - 1
                    })
            })
            .collect();
        for t in &mut inst.triangles {
            *t = t.map(|v| remap[v as usize]);
        }
        inst.positions = positions;
    }
    s
}

#[test]
fn spider_soup_file_and_its_indexed_twin() {
    // `spider.glb` is not the soup's twin vertex for vertex: it is the OBJ version, scaled
    // ×24.2 and Z-up. The soup's indexed twin is the soup with equal positions merged.
    let sun = [DVec3::new(0.3, -1.0, 0.2)];
    let opts = options(EpsilonSpec::default(), &sun);
    let scene = with_ground(load(&shared_scene("spider/Spider_binary_soup.glb")));
    let twin = indexed(&scene);
    let shared: usize = twin.instances.iter().map(|i| i.positions.len()).sum();
    let unshared: usize = scene.instances.iter().map(|i| i.positions.len()).sum();
    assert!(shared < unshared / 2, "{shared} of {unshared} vertices");
    let what = "Spider_binary_soup + ground";
    let (a_bake, _, _) = check_scene_with(&scene, &opts, what, 20_000, Cracks::NoBoundary);
    let what = "Spider_binary_soup indexed + ground";
    let (b_bake, _, _) = check_scene_with(&twin, &opts, what, 20_000, Cracks::NoBoundary);
    let (a, b) = (lit_area(&scene, &a_bake, 0), lit_area(&twin, &b_bake, 0));
    assert!((a - b).abs() <= 1e-9 * a, "lit area: soup {a}, indexed {b}");
    assert_eq!(
        output_size(&scene, &a_bake).0,
        output_size(&twin, &b_bake).0
    );
}

#[test]
fn cad_soup_with_zero_area_duplicate_and_nonmanifold_faces() {
    let scene = with_ground(load(&shared_scene("2CylinderEngine/2CylinderEngine.glb")));
    let opts = options(EpsilonSpec::default(), &[DVec3::new(0.3, -1.0, 0.2)]);
    let (mut bake, _, _) = check_scene_with(
        &scene,
        &opts,
        "2CylinderEngine + ground",
        20_000,
        Cracks::NoBoundary,
    );
    // The long pipe (instance 1): facets 230 long and under ε wide as the light sees them,
    // passing through plates. Sampled densely on its own, since its area is a small part of
    // the scene's: swath pieces must land on every facet they cross, and the intersection
    // lines with the plates must not have gaps (1,354 of 86,792 far points were wrong).
    bake.primitives.retain(|p| p.instance == 1);
    let r = truth(&scene, &bake, 0, 40_000);
    assert_eq!(r.misclassified_far, 0, "the pipe: {r:?}");
    assert!(r.far_points > 30_000, "{r:?}");
}

/// The six meshes of 2CylinderEngine with the most zero-area faces (under 3,000 triangles
/// each: 11,178 triangles, 1,570 of zero area) over a ground square, under a sun.
fn cad_parts() -> (Scene, BakeOptions) {
    // The CI-sized part of the case above: the engine's meshes with the most defects.
    let full = load(&shared_scene("2CylinderEngine/2CylinderEngine.glb"));
    let mut scene = full.clone();
    let mut kept: Vec<(usize, usize)> = full
        .instances
        .iter()
        .enumerate()
        .map(|(i, inst)| {
            let p = epsbake::mesh::prepare_instance(&inst.positions, &inst.triangles, 0.0);
            let s = p.summary();
            (
                s.zero_area_faces + s.nonmanifold_edges + s.duplicate_faces,
                i,
            )
        })
        .filter(|(d, i)| *d > 0 && full.instances[*i].triangles.len() < 3000)
        .collect();
    kept.sort_by(|a, b| b.cmp(a));
    kept.truncate(6);
    let keep: Vec<usize> = kept.iter().map(|k| k.1).collect();
    scene.instances = keep.iter().map(|&i| full.instances[i].clone()).collect();
    let mut bounds = epsbake::geom::Aabb::EMPTY;
    for i in &scene.instances {
        for p in &i.positions {
            bounds.extend(*p);
        }
    }
    scene.bounds = bounds;
    let s = epsbake::mesh::prepare(&scene, 0.0).summary;
    assert!(s.zero_area_faces > 1000, "{s:?}");
    // `with_ground_plane` reloads the file (all of it): add the ground square here.
    let (lo, hi) = (bounds.min, bounds.max);
    let half = 1.5 * (hi.x - lo.x).max(hi.z - lo.z);
    let c = (lo + hi) * 0.5;
    let mut ground = scene.instances[0].clone();
    ground.node_name = "ground".into();
    ground.node_path = vec!["ground".into()];
    ground.positions = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .map(|(x, z)| DVec3::new(c.x + half * x, lo.y, c.z + half * z))
        .to_vec();
    ground.triangles = vec![[0, 2, 1], [0, 3, 2]];
    for p in &ground.positions {
        scene.bounds.extend(*p);
    }
    scene.instances.push(ground);
    let opts = options(EpsilonSpec::default(), &[DVec3::new(0.3, -1.0, 0.2)]);
    (scene, opts)
}

#[test]
fn cad_soup_parts_with_zero_area_faces() {
    // Completes, no refacet failure, values in range, crack-free (no new welded boundary:
    // faces collapsed by the weld and zero-area faces are split where their neighbours
    // are), and the mean error against the truth within the README's target (0.002). The
    // test below asserts no far point wrong.
    let (scene, opts) = cad_parts();
    let t = Instant::now();
    let bake = analytic(&scene, &opts);
    let seconds = t.elapsed().as_secs_f64();
    assert_values_in_range(&bake);
    assert_crack_free(&scene, &bake, "2CylinderEngine parts", false);
    assert_eq!(bake.analytic.unwrap().faces_refacet_failed, 0);
    let r = truth(&scene, &bake, 0, 20_000);
    eprintln!(
        "2CylinderEngine parts: {seconds:.3} s, {:?}, {r:?}",
        output_size(&scene, &bake).0
    );
    assert!(r.mean_abs_error < 0.002, "{r:?}");
    assert!(r.misclassified_far * 1000 < r.far_points, "{r:?}");
}

#[test]
fn cad_soup_parts_are_crack_free_and_exact() {
    let (scene, opts) = cad_parts();
    check_scene_with(
        &scene,
        &opts,
        "2CylinderEngine parts",
        20_000,
        Cracks::NoBoundary,
    );
}

/// A fixture's GLB with every node under a new root node `root` (scale or translation).
pub(crate) fn under_root(name: &str, root: Value) -> Scene {
    let bytes = std::fs::read(fixture(name)).unwrap();
    let (mut j, bin) = split_glb(&bytes);
    let s = j["scene"].as_u64().unwrap_or(0) as usize;
    let roots = j["scenes"][s]["nodes"].clone();
    let nodes = j["nodes"].as_array_mut().unwrap();
    let mut r = root;
    r["children"] = roots;
    nodes.push(r);
    j["scenes"][s]["nodes"] = json!([nodes.len() - 1]);
    let path = fixture(name).with_file_name(format!("rooted-{name}"));
    GltfFile::from_slice(&path, &pack_glb(&j, &bin))
        .and_then(epsbake::scene::load_file)
        .unwrap()
}

/// Scaled and offset variants of a fixture whose output topology (triangles, vertices, per
/// primitive) differs from the original's: `(fixture, variant, ε)` for each.
fn topology_changes(names: &[&str]) -> Vec<String> {
    let mut changed = Vec::new();
    for &name in names {
        let base = load(&fixture(name));
        // The file's sun, given in f64: a scaled node matrix would round its direction.
        let sun = BakeOptions {
            scene_lights: false,
            ..options(EpsilonSpec::default(), &[base.lights[0].direction])
        };
        let base_bake = analytic(&base, &sun);
        let reference = output_size(&base, &base_bake);
        let eps = base_bake.tolerance.eps;
        for (what, root, k) in [
            (
                "scale 1e-6",
                json!({"scale": [1e-6, 1e-6, 1e-6]}),
                1e-6f32 as f64,
            ),
            ("scale 1e6", json!({"scale": [1e6, 1e6, 1e6]}), 1e6),
            ("offset 1e7", json!({"translation": [1e7, -1e7, 1e7]}), 1.0),
        ] {
            let scene = under_root(name, root);
            // ε relative (the default) and ε absolute, scaled alike.
            for spec in [EpsilonSpec::default(), EpsilonSpec::Absolute(eps * k)] {
                let what = format!("{name} {what} {spec:?}");
                let opts = BakeOptions {
                    epsilon: spec,
                    ..sun.clone()
                };
                let (bake, _, _) = check_scene(&scene, &opts, &what, 4000);
                let size = output_size(&scene, &bake);
                if size != reference {
                    changed.push(format!("{what}: {size:?}, unscaled {reference:?}"));
                }
            }
        }
    }
    changed
}

#[test]
fn scaled_and_offset_scenes_have_the_same_topology() {
    let changed = topology_changes(&[
        "box_on_plane.glb",
        "coplanar_quads.glb",
        "collinear_leaves.glb",
        "intersecting_boxes.glb",
    ]);
    assert!(changed.is_empty(), "{changed:#?}");
}

#[test]
fn scaled_contact_and_coincident_scenes_have_the_same_topology() {
    let changed = topology_changes(&["box_resting.glb", "cube_of_cubes_4.glb"]);
    assert!(changed.is_empty(), "{changed:#?}");
}

#[test]
fn eps_from_1e_7_to_1e_1_of_the_scene_all_finish() {
    // Every ε finishes, crack-free, values in range, and exact away from boundaries up to
    // the default ε; the output does not grow with ε (fine_sphere grew 4,188 → 7,200 from
    // 1e-7 to 1e-5 when the silhouette test snapped faces within ε of the swath plane).
    // One exception below the default, coplanar_quads 167 → 175 from 1e-6 to 1e-5 (see
    // ROBUSTNESS.md): printed, not asserted.
    for name in [
        "box_on_plane.glb",
        "fine_sphere.glb",
        "intersecting_boxes.glb",
        "collinear_leaves.glb",
        "coplanar_quads.glb",
    ] {
        let scene = load(&fixture(name));
        let mut sizes = Vec::new();
        for e in -7..=-1 {
            let rel = 10f64.powi(e);
            let t = Instant::now();
            let bake = analytic(&scene, &options(EpsilonSpec::Relative(rel), &[]));
            assert_values_in_range(&bake);
            assert_crack_free(&scene, &bake, &format!("{name} ε_rel {rel}"), true);
            let (tris, verts, _) = output_size(&scene, &bake);
            let r = truth(&scene, &bake, 0, 4000);
            eprintln!(
                "{name} ε_rel 1e{e}: {:.3} s, {tris} triangles, {verts} vertices, mean error {:.5}, misclassified far {} of {}",
                t.elapsed().as_secs_f64(),
                r.mean_abs_error,
                r.misclassified_far,
                r.far_points
            );
            sizes.push((rel, tris, r.misclassified_far));
        }
        for &(rel, _, wrong) in sizes.iter().filter(|s| s.0 <= 1e-4) {
            assert_eq!(wrong, 0, "{name} ε_rel {rel}");
        }
        for w in sizes.windows(2) {
            if w[1].1 > w[0].1 {
                eprintln!(
                    "{name}: output grows from {} to {} triangles as ε_rel goes from {} to {}",
                    w[0].1, w[1].1, w[0].0, w[1].0
                );
                assert!(
                    name == "coplanar_quads.glb" && w[0].0 < 1e-4,
                    "{name}: grows from ε_rel {} to {}",
                    w[0].0,
                    w[1].0
                );
            }
        }
    }
}
