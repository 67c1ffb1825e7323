//! The sampled bake against hand-computed cases.

use epsbake::accel::Bvh;
use epsbake::geom::{DVec3, EpsilonSpec, Tolerance};
use epsbake::reference::{ReceiverPoint, Sampler};
use epsbake::scene::{Light, LightKind, LightSource};

use crate::util::*;

/// World positions of a node's vertices and their baked `_SHADOWMASK.x`.
fn ground_values(out: &std::path::Path, node: &str) -> Vec<(DVec3, f64)> {
    let scene = epsbake::scene::load(out).unwrap();
    let inst = scene
        .instances
        .iter()
        .find(|i| i.node_name == node)
        .unwrap();
    let mask = attribute(out, node, "_SHADOWMASK");
    inst.positions
        .iter()
        .zip(mask.values.chunks(4))
        .map(|(p, m)| (*p + scene.origin, m[0]))
        .collect()
}

#[test]
fn box_over_plane_shadows_exactly_the_vertex_under_it() {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--method",
        "sampled",
        "-q",
    ]);
    let values = ground_values(&out, "Ground");
    assert!(!values.is_empty());
    for (p, v) in values {
        // The sun travels along (0.3, -1, 0.2): the ray from the centre meets the box 1–2 m up.
        let expected = if p.length() < 1e-6 { 0.0 } else { 1.0 };
        assert_eq!(v, expected, "ground vertex {p}");
    }
}

#[test]
fn subdivided_ground_follows_the_shadow() {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--method",
        "sampled",
        "--subdivide",
        "3",
        "--receivers",
        "Ground",
        "-q",
    ]);
    let values = ground_values_refaceted(&out);
    let l = DVec3::new(0.3, -1.0, 0.2).normalize();
    let mut shadowed = 0;
    for (p, v) in values {
        // Exact answer: does the ray toward the sun cross the box [-.5,.5]×[1,2]×[-.5,.5]?
        let hits = (0..=100).any(|k| {
            let q = p - l * (1.0 + k as f64 / 100.0) / -l.y;
            q.x.abs() < 0.5 && q.z.abs() < 0.5
        });
        let near_edge = (0..=100).any(|k| {
            let q = p - l * (1.0 + k as f64 / 100.0) / -l.y;
            (q.x.abs() - 0.5).abs() < 1e-3 || (q.z.abs() - 0.5).abs() < 1e-3
        });
        if !near_edge {
            assert_eq!(v, if hits { 0.0 } else { 1.0 }, "at {p}");
        }
        shadowed += hits as usize;
    }
    assert!(
        shadowed > 4,
        "the shadow covers several subdivided vertices"
    );
}

fn ground_values_refaceted(out: &std::path::Path) -> Vec<(DVec3, f64)> {
    let scene = epsbake::scene::load(out).unwrap();
    let inst = scene
        .instances
        .iter()
        .find(|i| i.node_name == "Ground")
        .unwrap();
    let mask = attribute(out, "Ground", "_SHADOWMASK");
    assert_eq!(mask.count, inst.positions.len());
    inst.positions
        .iter()
        .zip(mask.values.chunks(4))
        .map(|(p, m)| (*p + scene.origin, m[0]))
        .collect()
}

fn rect_light(width: f64, height: f64, at: DVec3) -> Light {
    Light {
        name: "rect".into(),
        source: LightSource::CommandLine,
        kind: LightKind::Rect { width, height },
        color: DVec3::ONE,
        intensity: 1.0,
        position: at,
        direction: DVec3::NEG_Y,
        x_axis: DVec3::X,
        y_axis: DVec3::Z,
        range: None,
        polygon: Vec::new(),
    }
}

/// Point-to-parallel-rectangle form factor with the point below a corner (a × b at height c).
fn corner_form_factor(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
}

#[test]
fn rect_light_irradiance_matches_the_closed_form() {
    let tolerance = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 10.0);
    let empty = Bvh::build(&[]);
    let light = rect_light(2.0, 1.0, DVec3::new(0.0, 1.5, 0.0));
    let sampler = Sampler {
        occluders: &empty,
        tolerance: &tolerance,
        area_samples: 4096,
    };
    let point = ReceiverPoint {
        position: DVec3::ZERO,
        normal: DVec3::Y,
        oriented: false,
    };
    let (irr, _) = sampler.irradiance(&point, &light, 7);
    let expected = std::f64::consts::PI * 4.0 * corner_form_factor(1.0, 0.5, 1.5);
    assert!(
        (irr.unoccluded / expected - 1.0).abs() < 2e-3,
        "{} vs {expected}",
        irr.unoccluded
    );
    assert_eq!(irr.occluded, irr.unoccluded);

    // A half-plane blocker at mid-height hides exactly the x > 0 half of the light.
    let blocker = [
        [
            DVec3::new(0.0, 0.75, -10.0),
            DVec3::new(10.0, 0.75, -10.0),
            DVec3::new(10.0, 0.75, 10.0),
        ],
        [
            DVec3::new(0.0, 0.75, -10.0),
            DVec3::new(10.0, 0.75, 10.0),
            DVec3::new(0.0, 0.75, 10.0),
        ],
    ];
    let bvh = Bvh::build(&blocker);
    let sampler = Sampler {
        occluders: &bvh,
        tolerance: &tolerance,
        area_samples: 4096,
    };
    let (irr, _) = sampler.irradiance(&point, &light, 7);
    let v = irr.visibility(false);
    assert!((v - 0.5).abs() < 5e-3, "{v}");
}

#[test]
fn rect_light_fixture_has_umbra_under_the_occluder_and_light_at_the_edges() {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    epsbake_ok(&[
        "bake",
        s(&fixture("rect_light_over_plane.glb")),
        "-o",
        s(&out),
        "--method",
        "sampled",
        "--samples",
        "256",
        "-q",
    ]);
    let values = ground_values(&out, "Ground");
    let (_, centre) = values
        .iter()
        .min_by(|a, b| a.0.length().total_cmp(&b.0.length()))
        .copied()
        .unwrap();
    assert!(centre < 0.05, "umbra under the occluder: {centre}");
    let far = values
        .iter()
        .filter(|(p, _)| p.x.abs() > 4.9 && p.z.abs() > 4.9);
    for (p, v) in far {
        assert_eq!(*v, 1.0, "corner {p} is unoccluded");
    }
}

/// Ground shadow values keyed by position in units of the scene scale, sorted.
fn keyed_values(file: &str, scale: f64, offset: DVec3) -> Vec<([i64; 3], u32)> {
    let dir = tempdir();
    let out = dir.path().join("o.glb");
    epsbake_ok(&[
        "bake",
        s(&fixture(file)),
        "-o",
        s(&out),
        "--method",
        "sampled",
        "--subdivide",
        "2",
        "-q",
    ]);
    let mut v: Vec<([i64; 3], u32)> = ground_values_refaceted(&out)
        .into_iter()
        .map(|(p, v)| {
            let q = (p - offset) / scale;
            (
                [q.x, q.y, q.z].map(|c| (c * 1e3).round() as i64),
                (v as f32).to_bits(),
            )
        })
        .collect();
    v.sort();
    v.dedup();
    v
}

#[test]
fn scaled_offset_and_soup_twins_bake_alike() {
    let reference = keyed_values("box_on_plane.glb", 1.0, DVec3::ZERO);
    assert!(reference.iter().any(|(_, v)| *v == 0) && reference.iter().any(|(_, v)| *v != 0));
    for (file, scale, offset) in [
        ("box_on_plane_soup.glb", 1.0, DVec3::ZERO),
        ("box_on_plane_small.glb", 1e-3, DVec3::ZERO),
        ("box_on_plane_large.glb", 1e3, DVec3::ZERO),
        ("box_on_plane_offset.glb", 1.0, DVec3::new(1e6, 0.0, 1e6)),
    ] {
        assert_eq!(keyed_values(file, scale, offset), reference, "{file}");
    }
}
