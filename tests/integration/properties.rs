//! Properties of the analytic bake on generated scenes (proptest): random boxes (one node
//! each, some rotated about Y, all floating above the ground) over a ground grid under one
//! or two random suns. Case counts are small so that CI stays fast; the scenes are tiny.
//!
//! - order independence: shuffled triangles (with rotated corners) and swapped lights give
//!   the same output size and the same lit area per light; so does the scene as soup;
//! - scale and offset invariance: ×1e-3, ×1e3 (ε relative) and a 1e6 offset give the same
//!   output topology;
//! - determinism: 1 and 2 worker threads give identical baked primitives;
//! - crack-free, values in [0, 1] (no NaN), validator-clean (a few cases);
//! - ground faces that no shadow boundary crosses are kept whole;
//! - every point farther than 3ε from a boundary is classified as the truth says.

use epsbake::baked::BakedGeometry;
use epsbake::geom::{DVec3, EpsilonSpec};
use epsbake::scene::{GltfFile, Scene};
use epsbake::visibility::area::AreaEvents;
use epsbake::{Bake, BakeOptions};
use proptest::prelude::*;
use serde_json::json;

use crate::bad_input::pack_glb;
use crate::robust::{
    analytic, assert_crack_free, assert_values_in_range, lit_area, options, output_size, soup,
    truth,
};
use crate::util::*;

/// A box: centre x, bottom y, centre z, half sizes, rotation about Y.
#[derive(Debug, Clone)]
struct BoxDesc {
    x: f64,
    bottom: f64,
    z: f64,
    half: [f64; 3],
    angle: f64,
}

impl BoxDesc {
    fn corners(&self) -> Vec<DVec3> {
        let (s, c) = self.angle.sin_cos();
        let mut out = Vec::new();
        for k in 0..8 {
            let l = DVec3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 } * self.half[0],
                if k & 2 == 0 { 0.0 } else { 2.0 } * self.half[1],
                if k & 4 == 0 { -1.0 } else { 1.0 } * self.half[2],
            );
            out.push(DVec3::new(
                self.x + c * l.x + s * l.z,
                self.bottom + l.y,
                self.z - s * l.x + c * l.z,
            ));
        }
        out
    }
}

/// Outward-wound cuboid faces over `corners()` (bit 0: +x, bit 1: +y, bit 2: +z).
const BOX_TRIANGLES: [[u16; 3]; 12] = [
    [0, 6, 2],
    [0, 4, 6], // −x
    [1, 7, 5],
    [1, 3, 7], // +x
    [0, 5, 4],
    [0, 1, 5], // −y
    [2, 7, 3],
    [2, 6, 7], // +y
    [0, 3, 1],
    [0, 2, 3], // −z
    [4, 7, 6],
    [4, 5, 7], // +z
];

const GROUND_HALF: f64 = 6.0;
const GROUND_CELLS: usize = 6;

/// The scene as a GLB: `Ground` (a grid at y = 0) and `Box0…` nodes. No lights (suns are
/// given to the bake).
fn scene_glb(boxes: &[BoxDesc]) -> Vec<u8> {
    scene_glb_under(boxes, None)
}

/// [`scene_glb`], its nodes children of `root` (a node with a transform) when given.
fn scene_glb_under(boxes: &[BoxDesc], root: Option<serde_json::Value>) -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    let mut add_mesh = |name: String, positions: Vec<[f32; 3]>, indices: Vec<u16>| {
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        let start = bin.len();
        for p in &positions {
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
                bin.extend_from_slice(&p[k].to_le_bytes());
            }
        }
        views.push(json!({"buffer": 0, "byteOffset": start, "byteLength": bin.len() - start, "target": 34962}));
        accessors.push(json!({"bufferView": views.len() - 1, "componentType": 5126,
            "count": positions.len(), "type": "VEC3", "min": min, "max": max}));
        let start = bin.len();
        for i in &indices {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": start, "byteLength": indices.len() * 2, "target": 34963}));
        accessors.push(json!({"bufferView": views.len() - 1, "componentType": 5123,
            "count": indices.len(), "type": "SCALAR"}));
        meshes.push(
            json!({"name": name, "primitives": [{"attributes": {"POSITION": accessors.len() - 2},
            "indices": accessors.len() - 1}]}),
        );
        nodes.push(json!({"name": name, "mesh": meshes.len() - 1}));
    };
    let n = GROUND_CELLS;
    let mut ground = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let u = -GROUND_HALF + 2.0 * GROUND_HALF * i as f64 / n as f64;
            let v = -GROUND_HALF + 2.0 * GROUND_HALF * j as f64 / n as f64;
            ground.push([u as f32, 0.0, v as f32]);
        }
    }
    let mut gi = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let a = (j * (n + 1) + i) as u16;
            let (b, c, d) = (a + 1, a + (n + 1) as u16 + 1, a + (n + 1) as u16);
            gi.extend([a, c, b, a, d, c]);
        }
    }
    add_mesh("Ground".into(), ground, gi);
    for (k, b) in boxes.iter().enumerate() {
        let p = b
            .corners()
            .iter()
            .map(|c| c.to_array().map(|x| x as f32))
            .collect();
        add_mesh(
            format!("Box{k}"),
            p,
            BOX_TRIANGLES.iter().flatten().copied().collect(),
        );
    }
    let mut roots: Vec<usize> = (0..nodes.len()).collect();
    if let Some(mut r) = root {
        r["children"] = json!(roots);
        nodes.push(r);
        roots = vec![nodes.len() - 1];
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": "epsbake properties test"},
        "scene": 0, "scenes": [{"nodes": roots}],
        "nodes": nodes, "meshes": meshes, "accessors": accessors, "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    pack_glb(&doc, &bin)
}

fn scene_of(boxes: &[BoxDesc]) -> Scene {
    scene_under(boxes, None)
}

fn scene_under(boxes: &[BoxDesc], root: Option<serde_json::Value>) -> Scene {
    let path = std::path::Path::new("/nonexistent-epsbake/generated.glb");
    GltfFile::from_slice(path, &scene_glb_under(boxes, root))
        .and_then(epsbake::scene::load_file)
        .unwrap()
}

fn box_strategy() -> impl Strategy<Value = BoxDesc> {
    (
        -3.0..3.0f64,
        0.3..2.5f64,
        -3.0..3.0f64,
        [0.15..1.0f64, 0.15..1.0f64, 0.15..1.0f64],
        prop_oneof![Just(0.0), 0.0..1.5f64],
    )
        .prop_map(|(x, bottom, z, half, angle)| BoxDesc {
            x,
            bottom,
            z,
            half,
            angle,
        })
}

/// A box as [`box_strategy`]'s, or resting: on the ground, or on the plane of another box's
/// bottom or top (y = 0.5 or 1.5, with some box of height 1 there), at exact coordinates.
fn resting_box_strategy() -> impl Strategy<Value = BoxDesc> {
    prop_oneof![
        box_strategy(),
        (
            prop_oneof![Just(0.0), Just(0.5), Just(1.5)],
            -2i32..=2,
            -2i32..=2,
            prop_oneof![Just(0.0), Just(0.5), 0.0..1.5f64],
        )
            .prop_map(|(bottom, x, z, angle)| BoxDesc {
                x: 0.5 * x as f64,
                bottom,
                z: 0.5 * z as f64,
                half: [0.5; 3],
                angle,
            }),
    ]
}

fn sun_strategy() -> impl Strategy<Value = DVec3> {
    (-0.8..0.8f64, -0.8..0.8f64).prop_map(|(x, z)| DVec3::new(x, -1.0, z))
}

fn opts(suns: &[DVec3]) -> BakeOptions {
    BakeOptions {
        scene_lights: false,
        ..options(EpsilonSpec::default(), suns)
    }
}

/// A 3° soft sun along `sun` (nothing from the file) at `--tolerance 0.04`, with `events`.
fn soft_sun(sun: DVec3, events: AreaEvents) -> BakeOptions {
    BakeOptions {
        sun_angle_deg: 3.0,
        tolerance: 0.04,
        area_events: events,
        ..opts(&[sun])
    }
}

/// Triangles and vertices in all, and per primitive ([`output_size`]).
type OutputSize = (usize, usize, Vec<(usize, usize)>);

/// The analytic bakes of `boxes` and of the same boxes under a root node `root`, each with
/// its output size.
fn bake_and_moved(
    boxes: &[BoxDesc],
    root: serde_json::Value,
    o: &BakeOptions,
) -> [(Bake, OutputSize); 2] {
    [scene_of(boxes), scene_under(boxes, Some(root))].map(|scene| {
        let bake = analytic(&scene, o);
        let size = output_size(&scene, &bake);
        (bake, size)
    })
}

/// A bake's EEE segments.
fn eee_segments(bake: &Bake) -> u64 {
    bake.analytic.as_ref().unwrap().visibility.eee_segments
}

/// 2-D distance (x, z) from point `p` to segment `ab`.
fn dist_point_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}

fn cross2(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Whether segment `ab` comes within `margin` of triangle `t` (2-D).
fn segment_near_triangle(a: [f64; 2], b: [f64; 2], t: [[f64; 2]; 3], margin: f64) -> bool {
    let inside = |p: [f64; 2]| {
        let s = [
            cross2(t[0], t[1], p),
            cross2(t[1], t[2], p),
            cross2(t[2], t[0], p),
        ];
        s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
    };
    if inside(a) || inside(b) {
        return true;
    }
    for k in 0..3 {
        let (c, d) = (t[k], t[(k + 1) % 3]);
        let crosses = cross2(a, b, c).signum() * cross2(a, b, d).signum() < 0.0
            && cross2(c, d, a).signum() * cross2(c, d, b).signum() < 0.0;
        if crosses
            || dist_point_segment(c, a, b) < margin
            || dist_point_segment(a, c, d) < margin
            || dist_point_segment(b, c, d) < margin
        {
            return true;
        }
    }
    false
}

/// The convex hull (2-D, x z) of a box's shadow on y = 0 under a sun along `d`.
fn shadow_hull(b: &BoxDesc, d: DVec3, origin: DVec3) -> Vec<[f64; 2]> {
    let mut pts: Vec<[f64; 2]> = b
        .corners()
        .iter()
        .map(|c| {
            let c = DVec3::from_array(c.to_array().map(|x| x as f32 as f64));
            let p = c - d * (c.y / d.y) - origin;
            [p.x, p.z]
        })
        .collect();
    pts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross2(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Ground faces that no box's shadow outline comes near (4ε) must be output whole: for
/// each, an output triangle made of its own three original vertices.
fn assert_unsplit_away_from_boundaries(
    scene: &Scene,
    bake: &epsbake::Bake,
    boxes: &[BoxDesc],
    sun: DVec3,
) {
    let ground = scene
        .instances
        .iter()
        .position(|i| i.node_name == "Ground")
        .unwrap();
    let Some(b) = bake.primitives.iter().find(|b| b.instance == ground) else {
        return;
    };
    let BakedGeometry::Refaceted {
        vertices,
        triangles,
    } = &b.geometry
    else {
        return; // nothing split
    };
    let d = sun.normalize();
    let hulls: Vec<Vec<[f64; 2]>> = boxes
        .iter()
        .map(|bx| shadow_hull(bx, d, scene.origin))
        .collect();
    let margin = 4.0 * bake.tolerance.eps;
    let pure = |v: u32| {
        let r = &vertices[v as usize];
        (r.weight[0] == 1.0 && r.weight[1] == 0.0 && r.weight[2] == 0.0).then_some(r.src[0])
    };
    let whole: std::collections::HashSet<[u32; 3]> = triangles
        .iter()
        .filter_map(|t| {
            let mut s = [pure(t[0])?, pure(t[1])?, pure(t[2])?];
            s.sort();
            Some(s)
        })
        .collect();
    let inst = &scene.instances[ground];
    for (f, t) in inst.triangles.iter().enumerate() {
        let tri = t.map(|v| {
            let p = inst.positions[v as usize];
            [p.x, p.z]
        });
        let crossed = hulls.iter().any(|h| {
            (0..h.len()).any(|k| segment_near_triangle(h[k], h[(k + 1) % h.len()], tri, margin))
        });
        if !crossed {
            let mut s = *t;
            s.sort();
            assert!(
                whole.contains(&s),
                "ground face {f} {t:?} was split though no boundary crosses it"
            );
        }
    }
}

/// The scene with each instance's triangles shuffled and their corners rotated (same
/// winding).
fn shuffle(scene: &Scene, seed: u64) -> Scene {
    let mut shuffled = scene.clone();
    let mut rng = epsbake::geom::rng::SplitMix64::new(seed);
    for inst in &mut shuffled.instances {
        for i in (1..inst.triangles.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            inst.triangles.swap(i, j);
        }
        for t in &mut inst.triangles {
            t.rotate_left((rng.next_u64() % 3) as usize);
        }
    }
    shuffled
}

/// 48 cases from a fixed seed, so CI runs the same cases every time; `scripts/robust.sh`
/// explores more with `EPSBAKE_PROPTEST_SEED` and `EPSBAKE_PROPTEST_CASES`.
fn config() -> ProptestConfig {
    let env = |k: &str, default: u64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    ProptestConfig {
        cases: env("EPSBAKE_PROPTEST_CASES", 48) as u32,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(env("EPSBAKE_PROPTEST_SEED", 6)),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn generated_scenes_bake_correctly(
        boxes in prop::collection::vec(box_strategy(), 1..4),
        sun in sun_strategy(),
    ) {
        let scene = scene_of(&boxes);
        let bake = analytic(&scene, &opts(&[sun]));
        assert_values_in_range(&bake);
        assert_crack_free(&scene, &bake, "generated", true);
        prop_assert_eq!(bake.analytic.unwrap().faces_refacet_failed, 0);
        let r = truth(&scene, &bake, 0, 3000);
        prop_assert_eq!(r.misclassified_far, 0, "{:?}", r);
        assert_unsplit_away_from_boundaries(&scene, &bake, &boxes, sun);
    }

    #[test]
    fn order_of_triangles_does_not_matter(
        boxes in prop::collection::vec(box_strategy(), 1..4),
        a in sun_strategy(),
        b in sun_strategy(),
        seed in any::<u64>(),
    ) {
        let scene = scene_of(&boxes);
        let shuffled = shuffle(&scene, seed);
        let x = analytic(&scene, &opts(&[a, b]));
        let y = analytic(&shuffled, &opts(&[a, b]));
        prop_assert_eq!(output_size(&scene, &x).0, output_size(&shuffled, &y).0);
        for l in 0..2 {
            let (p, q) = (lit_area(&scene, &x, l), lit_area(&shuffled, &y, l));
            prop_assert!((p - q).abs() <= 1e-9 * p.max(1.0), "light {}: {} vs {}", l, p, q);
        }
    }

    #[test]
    fn order_of_lights_does_not_matter(
        boxes in prop::collection::vec(box_strategy(), 1..4),
        a in sun_strategy(),
        b in sun_strategy(),
    ) {
        let scene = scene_of(&boxes);
        let ab = analytic(&scene, &opts(&[a, b]));
        let ba = analytic(&scene, &opts(&[b, a]));
        prop_assert_eq!(output_size(&scene, &ab).0, output_size(&scene, &ba).0);
        for (l, m) in [(0, 1), (1, 0)] {
            let (x, y) = (lit_area(&scene, &ab, l), lit_area(&scene, &ba, m));
            prop_assert!((x - y).abs() <= 1e-9 * x.max(1.0), "light {}: {} vs {}", l, x, y);
        }
    }

    /// Issue 3's invariance on generated scenes: the same output topology (triangles and
    /// vertices per primitive) when the scene and ε are scaled together by 1e-3 or 1e3
    /// (ε relative to the scene, the default) or the scene is moved 1e6 away.
    #[test]
    fn scale_and_offset_do_not_change_the_topology(
        boxes in prop::collection::vec(box_strategy(), 1..4),
        sun in sun_strategy(),
        variant in 0..3usize,
    ) {
        let root = [
            json!({"scale": [1e-3, 1e-3, 1e-3]}),
            json!({"scale": [1e3, 1e3, 1e3]}),
            json!({"translation": [1e6, -1e6, 1e6]}),
        ][variant].clone();
        let (base, moved) = (scene_of(&boxes), scene_under(&boxes, Some(root.clone())));
        let o = opts(&[sun]);
        let (x, y) = (analytic(&base, &o), analytic(&moved, &o));
        // ε follows the scene's size (and so shows the transform was applied).
        let k = [1e-3, 1e3, 1.0][variant];
        prop_assert!((y.tolerance.eps / (k * x.tolerance.eps) - 1.0).abs() < 1e-6);
        prop_assert_eq!(output_size(&base, &x), output_size(&moved, &y), "{}", root);
    }

    /// Issue 4's invariance on generated scenes: under a 3° soft sun, with boxes resting on
    /// the ground or on each other's planes and pushed into each other (contact and
    /// intersection lines), the same output topology when scaled by 1e-3 or 1e3 or moved
    /// 1e6 away, without events and with all of them.
    #[test]
    fn soft_sun_scale_and_offset_do_not_change_the_topology(
        boxes in prop::collection::vec(resting_box_strategy(), 1..4),
        sun in sun_strategy(),
        variant in 0..3usize,
        all in any::<bool>(),
    ) {
        let root = [
            json!({"scale": [1e-3, 1e-3, 1e-3]}),
            json!({"scale": [1e3, 1e3, 1e3]}),
            json!({"translation": [1e6, -1e6, 1e6]}),
        ][variant].clone();
        let events = if all { AreaEvents::All } else { AreaEvents::Off };
        let [(_, x), (_, y)] = bake_and_moved(&boxes, root.clone(), &soft_sun(sun, events));
        prop_assert_eq!(x, y, "{}", root);
    }

    /// The same scene as triangle soup (every triangle its own three vertices, no
    /// connectivity) casts the same shadows with the same number of triangles.
    #[test]
    fn soup_bakes_like_the_indexed_mesh(
        boxes in prop::collection::vec(box_strategy(), 1..4),
        sun in sun_strategy(),
    ) {
        let scene = scene_of(&boxes);
        let twin = soup(&scene);
        let o = opts(&[sun]);
        let (x, y) = (analytic(&scene, &o), analytic(&twin, &o));
        prop_assert_eq!(output_size(&scene, &x).0, output_size(&twin, &y).0);
        let (p, q) = (lit_area(&scene, &x, 0), lit_area(&twin, &y, 0));
        prop_assert!((p - q).abs() <= 1e-9 * p.max(1.0), "{} vs {}", p, q);
    }

    #[test]
    fn thread_count_does_not_change_the_bake(
        boxes in prop::collection::vec(box_strategy(), 1..5),
        a in sun_strategy(),
        b in sun_strategy(),
    ) {
        let scene = scene_of(&boxes);
        let o = opts(&[a, b]);
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| analytic(&scene, &o).primitives)
        };
        prop_assert_eq!(run(1), run(2));
    }
}

#[test]
fn generated_scenes_are_validator_clean() {
    // A few generated scenes through the writer and the Khronos validator (one node process
    // for all of them).
    let dir = tempdir();
    let mut rng = epsbake::geom::rng::SplitMix64::new(6);
    let mut unit = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let mut outs = Vec::new();
    for k in 0..4 {
        let boxes: Vec<BoxDesc> = (0..1 + k % 3)
            .map(|_| BoxDesc {
                x: -3.0 + 6.0 * unit(),
                bottom: 0.3 + 2.0 * unit(),
                z: -3.0 + 6.0 * unit(),
                half: [0.2 + 0.8 * unit(), 0.2 + 0.8 * unit(), 0.2 + 0.8 * unit()],
                angle: 1.5 * unit(),
            })
            .collect();
        let input = dir.path().join(format!("in{k}.glb"));
        std::fs::write(&input, scene_glb(&boxes)).unwrap();
        let sun = format!("{},-1,{}", 1.6 * unit() - 0.8, 1.6 * unit() - 0.8);
        let out = dir.path().join(format!("out{k}.glb"));
        epsbake_ok(&[
            "bake",
            s(&input),
            "-o",
            s(&out),
            "--method",
            "analytic",
            "--sun",
            &sun,
            "-q",
        ]);
        outs.push(input);
        outs.push(out);
    }
    let files: Vec<&std::path::Path> = outs.iter().map(|p| p.as_path()).collect();
    assert_valid(&files);
}

/// proptest's minimal case (seed 1, 200 cases) where shuffling the triangles changes the
/// output size.
fn shuffle_counterexample() -> (Vec<BoxDesc>, [DVec3; 2], u64) {
    let b = |x, bottom, z, half, angle| BoxDesc {
        x,
        bottom,
        z,
        half,
        angle,
    };
    (
        vec![
            b(0.0, 0.3, 0.0, [0.15, 0.15, 0.15], 0.0),
            b(
                -0.3592995536903133,
                1.4671669276958557,
                -2.568243506905656,
                [0.15, 0.5127905287713622, 0.8506043988037434],
                1.314081980663655,
            ),
            b(
                -1.3266777924113964,
                0.859991938011842,
                -2.0592414273115294,
                [0.9867092168264447, 0.42802531790014325, 0.15],
                0.8208468615782576,
            ),
        ],
        [
            DVec3::new(-0.5411018687290006, -1.0, 0.0),
            DVec3::new(0.0, -1.0, -0.3031843284043046),
        ],
        4699381178092104599,
    )
}

/// Proptest seed 1 at 400 cases: a box's side face is left a swath piece shorter than the
/// ESL tolerance under the second sun; which of its ends a piece took depended on the
/// face's corner order (146 vs 148 triangles).
fn shuffle_counterexample_short_piece() -> (Vec<BoxDesc>, [DVec3; 2], u64) {
    let b = |x, bottom, z, half, angle| BoxDesc {
        x,
        bottom,
        z,
        half,
        angle,
    };
    (
        vec![
            b(
                1.9950251882702505,
                0.3,
                1.9421659176923178,
                [0.15, 0.6961355961663566, 0.1589385294433768],
                0.5832201600415755,
            ),
            b(
                1.980610260318344,
                1.7055956362438882,
                1.5271761815132854,
                [0.6210892080034366, 0.15, 0.9879821043086783],
                0.0,
            ),
        ],
        [
            DVec3::new(0.0, -1.0, 0.0),
            DVec3::new(-0.4598114382193467, -1.0, -0.15027201237608867),
        ],
        557674115357544825,
    )
}

#[test]
fn shuffled_triangles_counterexample() {
    for (boxes, suns, seed) in [
        shuffle_counterexample(),
        shuffle_counterexample_short_piece(),
    ] {
        shuffled_triangles_keep_their_output(&boxes, suns, seed);
    }
}

fn shuffled_triangles_keep_their_output(boxes: &[BoxDesc], suns: [DVec3; 2], seed: u64) {
    let scene = scene_of(boxes);
    let shuffled = shuffle(&scene, seed);
    let mut sizes = Vec::new();
    for s in [&scene, &shuffled] {
        let mut per_light = Vec::new();
        for sun in suns {
            let bake = analytic(s, &opts(&[sun]));
            per_light.push(output_size(s, &bake).2);
        }
        sizes.push(per_light);
    }
    assert_eq!(
        sizes[0], sizes[1],
        "per light, per primitive (triangles, vertices)"
    );
}

#[test]
fn misclassified_counterexample() {
    let boxes = [
        BoxDesc {
            x: -2.419648040147904,
            bottom: 0.3,
            z: 1.6265004458261356,
            half: [0.5134787835222822, 0.15, 0.9838441258995229],
            angle: 0.0,
        },
        BoxDesc {
            x: -2.9867237478826474,
            bottom: 0.3,
            z: 1.1624515981035648,
            half: [0.2988574085231421, 0.15, 0.6280434848036407],
            angle: 0.5048297146155971,
        },
    ];
    let sun = DVec3::new(0.013710750487137394, -1.0, 0.5688136972946793);
    let scene = scene_of(&boxes);
    let bake = analytic(&scene, &opts(&[sun]));
    let r = truth(&scene, &bake, 0, 3000);
    assert_eq!(r.misclassified_far, 0, "{r:?}");
}

/// The paper's coplanar-edge case (section 4.3, the 2-D line set): a sun with no x
/// component, so the plane x = 1 holds the light's lines, and two boxes whose +x faces both
/// lie in it. Every edge of those faces is in one swath plane, and the faces themselves are
/// edge-on: the swath of each box's silhouette edges meets the other box only in that plane
/// (coplanar or touching faces, which graze the lines and block nothing), so the two
/// shadows on the ground share one straight boundary along x = 1 that runs from the upper
/// box's shadow into the lower one's, lit beyond it, dark before it, at every z.
#[test]
fn coplanar_edges_in_one_swath_plane_share_one_boundary() {
    let boxes = [
        // x ∈ [−1, 1], y ∈ [1.5, 2.5], z ∈ [−0.5, 0.5]: shadow z ∈ [−0.05, 1.25].
        BoxDesc {
            x: 0.0,
            bottom: 1.5,
            z: 0.0,
            half: [1.0, 0.5, 0.5],
            angle: 0.0,
        },
        // x ∈ [0, 1], y ∈ [0.3, 0.8], z ∈ [1.1, 1.9]: shadow z ∈ [1.19, 2.14].
        BoxDesc {
            x: 0.5,
            bottom: 0.3,
            z: 1.5,
            half: [0.5, 0.25, 0.4],
            angle: 0.0,
        },
    ];
    let sun = DVec3::new(0.0, -1.0, 0.3);
    let scene = scene_of(&boxes);
    let bake = analytic(&scene, &opts(&[sun]));
    assert_values_in_range(&bake);
    assert_crack_free(&scene, &bake, "coplanar edges", true);
    let stats = bake.analytic.unwrap();
    assert_eq!(stats.faces_refacet_failed, 0);
    assert!(
        stats.visibility.coplanar_faces > 0,
        "the +x faces lie in the swath plane x = 1: {:?}",
        stats.visibility
    );
    let r = truth(&scene, &bake, 0, 20_000);
    assert_eq!(r.misclassified_far, 0, "{r:?}");

    let at = crate::robust::ground_value_at(&scene, &bake);
    let off = 4.0 * bake.tolerance.eps;
    // Along the shared boundary: the upper box's shadow, the overlap, the lower box's.
    for z in [0.0, 0.6, 1.2, 1.22, 1.24, 1.6, 2.1] {
        assert!(at(1.0 - off, z) < 1e-9, "shadow at x = 1 − 4ε, z = {z}");
        assert!(at(1.0 + off, z) > 1.0 - 1e-9, "lit at x = 1 + 4ε, z = {z}");
    }
    // Beyond both shadows along the line: lit on both sides.
    for z in [-0.3, 2.4] {
        assert!(at(1.0 - off, z) > 1.0 - 1e-9, "lit at z = {z}");
    }
}

/// A case the property above found (at 200 cases): a floating unit box under a 3° sun
/// travelling in the plane z = 0, with the VE cones. A ground triangle as long as the box's
/// face diagonal had the box as a "small caster" (forcing its split) at scale 1e-3 and not
/// at 1: the ground got 1,354 triangles against 1,348.
#[test]
fn soft_sun_in_a_box_face_plane_refines_alike_when_scaled() {
    let boxes = [BoxDesc {
        x: 1.0,
        bottom: 0.5,
        z: 0.0,
        half: [0.5; 3],
        angle: 0.0,
    }];
    let sun = DVec3::new(0.6658416007935251, -1.0, 0.0);
    let o = soft_sun(sun, AreaEvents::CornersAndEdges);
    let [(_, x), (_, y)] = bake_and_moved(&boxes, json!({"scale": [1e-3, 1e-3, 1e-3]}), &o);
    assert_eq!(x, y);
}

/// A case the property above found (at 400 cases): a box duplicated in place (two
/// instances, every edge twice) resting on the ground under a vertical 3° sun, with all
/// events. The EEE pairs of edges meeting at a corner are VE wedges through it, whose lines
/// met the edges "within them" at their ends as rounding decided: scaled by 1e-3, 970 EEE
/// segments against 813 and 1,738 ground triangles against 1,530. Such pairs make no EEE
/// swath, and the duplicate adds none.
#[test]
fn a_box_duplicated_in_place_bakes_alike_when_scaled() {
    let b = BoxDesc {
        x: 0.0,
        bottom: 0.0,
        z: -0.5,
        half: [0.5; 3],
        angle: 0.5,
    };
    let sun = DVec3::new(0.0, -1.0, 0.0);
    let boxes = [b.clone(), b];
    let root = json!({"scale": [1e-3, 1e-3, 1e-3]});
    let [(x, xs), (_, ys)] = bake_and_moved(&boxes, root, &soft_sun(sun, AreaEvents::All));
    assert_eq!(xs, ys);
    let edges = analytic(
        &scene_of(&boxes),
        &soft_sun(sun, AreaEvents::CornersAndEdges),
    );
    assert_eq!((eee_segments(&x), eee_segments(&edges)), (0, 0));
}

/// A 5° soft sun over two floating boxes, the upper one turned and offset, with
/// `--area-events=all`: the EEE swaths of its outline through an edge of each box (skew) are
/// traced (the sun's edges are edges of directions), and the output is validator-clean,
/// crack-free, independent of the thread count and within the tolerance of the truth.
#[test]
fn soft_sun_eee_swaths_over_two_boxes_are_valid_and_deterministic() {
    let boxes = [
        BoxDesc {
            x: 0.0,
            bottom: 0.8,
            z: 0.0,
            half: [0.5; 3],
            angle: 0.0,
        },
        BoxDesc {
            x: 0.5,
            bottom: 2.2,
            z: 0.3,
            half: [0.4, 0.3, 0.4],
            angle: 0.5,
        },
    ];
    let dir = tempdir();
    let input = dir.path().join("two_boxes.glb");
    std::fs::write(&input, scene_glb_under(&boxes, None)).unwrap();
    let (o2, o1) = (dir.path().join("t2.glb"), dir.path().join("t1.glb"));
    for (o, threads) in [(&o2, "2"), (&o1, "1")] {
        epsbake_ok(&[
            "bake",
            s(&input),
            "-o",
            s(o),
            "--sun",
            "-0.4,-1,0.3",
            "--sun-angle",
            "5",
            "--area-events=all",
            "--tolerance",
            "0.02",
            "--threads",
            threads,
            "-q",
        ]);
    }
    crate::soft::assert_deterministic_valid_crack_free(&input, &o2, &o1, "the output");
    let scene = scene_of(&boxes);
    let o = BakeOptions {
        sun_angle_deg: 5.0,
        tolerance: 0.02,
        area_events: AreaEvents::All,
        ..opts(&[DVec3::new(-0.4, -1.0, 0.3)])
    };
    let bake = analytic(&scene, &o);
    let v = &bake.analytic.as_ref().expect("analytic stats").visibility;
    assert!(v.eee_swaths > 0 && v.eee_segments > 0, "{v:?}");
    let err = crate::soft::truth_error(&scene, &bake, 2000, 256);
    assert!(err <= 0.02, "mean error {err}");
}

/// A case the property above found (at 400 cases): two unit boxes floating side by side with
/// coplanar tops and bottoms, the second turned, under a vertical 3° sun, with all events.
/// At the ends of EEE windows (VEE lines through a box corner) a third edge through the same
/// corner gave an E4 event at the end itself, and the end sample's line, as close to that
/// edge as rounding put it, was blocked or not: at scale 1e-3, 190 EEE segments against 197
/// and 10 fewer ground triangles.
#[test]
fn eee_windows_ending_on_an_e4_event_bake_alike_when_scaled() {
    let boxes = [
        BoxDesc {
            x: -1.0,
            bottom: 1.5,
            z: 0.0,
            half: [0.5; 3],
            angle: 0.0,
        },
        BoxDesc {
            x: 0.0,
            bottom: 1.5,
            z: 0.0,
            half: [0.5; 3],
            angle: 0.27494377475050175,
        },
    ];
    let sun = DVec3::new(0.0, -1.0, 0.0);
    let root = json!({"scale": [1e-3, 1e-3, 1e-3]});
    let [(x, xs), (y, ys)] = bake_and_moved(&boxes, root, &soft_sun(sun, AreaEvents::All));
    assert_eq!(xs, ys);
    assert!(eee_segments(&x) > 0);
    assert_eq!(eee_segments(&x), eee_segments(&y));
}
