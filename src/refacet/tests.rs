use std::collections::HashMap;

use glam::{DVec2, DVec3};
use proptest::prelude::*;

use super::*;
use crate::geom::rng::SplitMix64;

fn split_point(c: [DVec2; 3], k: usize, t: f64) -> DVec2 {
    c[k] * (1.0 - t) + c[(k + 1) % 3] * t
}

fn area(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    0.5 * (b - a).perp_dot(c - a)
}

fn seg(a: DVec2, b: DVec2, tag: u32) -> Segment2 {
    Segment2 { a, b, tag }
}

fn v(x: f64, y: f64) -> DVec2 {
    DVec2::new(x, y)
}

/// A roomy, asymmetric test triangle, centred.
fn base_corners() -> [DVec2; 3] {
    let c = [v(-2.0, -1.0), v(2.2, -1.1), v(0.1, 2.0)];
    let g = (c[0] + c[1] + c[2]) / 3.0;
    c.map(|p| p - g)
}

fn run(input: &FaceInput, tol: f64) -> (FaceOutput, RefacetStats) {
    let mut stats = RefacetStats::default();
    let out = refacet_face(input, tol, &mut stats).expect("refacet_face failed");
    check(input, tol, &out, &stats);
    (out, stats)
}

/// Every invariant of the output; panics with a message.
fn check(input: &FaceInput, tol: f64, out: &FaceOutput, stats: &RefacetStats) {
    let c = input.corners;
    let pts = &out.points;
    assert_eq!(stats.constraints_refused, 0, "spade refused constraints");
    // Point order: corners, splits, interior.
    for k in 0..3 {
        let mut e = [0.0; 3];
        e[k] = 1.0;
        assert_eq!(pts[k].bary, e);
        assert_eq!(pts[k].on_edge, None);
        assert_eq!(pts[k].pos, c[k]);
    }
    let mut i = 3;
    let mut polygon = Vec::new();
    for k in 0..3 {
        polygon.push(k as u32);
        for &t in &input.edge_splits[k] {
            assert_eq!(pts[i].on_edge, Some((k as u8, t)));
            let mut b = [0.0; 3];
            b[k] = 1.0 - t;
            b[(k + 1) % 3] = t;
            assert_eq!(pts[i].bary, b);
            polygon.push(i as u32);
            i += 1;
        }
    }
    for p in &pts[i..] {
        assert_eq!(p.on_edge, None);
        assert!(p.bary.iter().all(|&w| w >= 0.0));
        assert!((p.bary.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let r = c[0] * p.bary[0] + c[1] * p.bary[1] + c[2] * p.bary[2];
        let scale = (c[1] - c[0]).length();
        assert!(
            (r - p.pos).length() <= 1e-12 * scale,
            "bary {r} vs {}",
            p.pos
        );
    }
    // Triangles: valid, ccw, cover the face exactly.
    let mut used = vec![false; pts.len()];
    let mut sum = 0.0;
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for t in &out.triangles {
        for &k in t {
            used[k as usize] = true;
        }
        let [a, b, cc] = t.map(|k| pts[k as usize].pos);
        assert!(orient2d(a, b, cc) > 0.0, "triangle {t:?} not ccw");
        sum += area(a, b, cc);
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    assert!(used.iter().all(|&u| u), "unused output point");
    let whole = area(c[0], c[1], c[2]);
    assert!(
        ((sum - whole) / whole).abs() < 1e-9,
        "area {sum} vs {whole}"
    );
    // Boundary: exactly the corners and the given splits, in order (no T-junctions).
    assert!(directed.values().all(|&n| n == 1), "non-manifold edge");
    let mut boundary: Vec<(u32, u32)> = directed
        .keys()
        .filter(|&&(a, b)| !directed.contains_key(&(b, a)))
        .copied()
        .collect();
    boundary.sort_unstable();
    let mut want: Vec<(u32, u32)> = (0..polygon.len())
        .map(|i| (polygon[i], polygon[(i + 1) % polygon.len()]))
        .collect();
    want.sort_unstable();
    assert_eq!(boundary, want, "boundary edges");
    // Constrained edges are output edges.
    for &([a, b], _) in &out.constrained {
        assert!(a < b);
        assert!(
            directed.contains_key(&(a, b)) || directed.contains_key(&(b, a)),
            "constrained edge {a}-{b} is not a triangle edge"
        );
    }
    // Coverage: every input segment (inside the face) is followed by edges with its tag.
    for s in &input.segments {
        let len = (s.b - s.a).length();
        if len < 10.0 * tol {
            continue;
        }
        let edges: Vec<(DVec2, DVec2)> = out
            .constrained
            .iter()
            .filter(|(_, t)| *t == s.tag)
            .map(|([a, b], _)| (pts[*a as usize].pos, pts[*b as usize].pos))
            .collect();
        for k in 1..20 {
            let f = k as f64 / 20.0;
            if f * len < 5.0 * tol || (1.0 - f) * len < 5.0 * tol {
                continue;
            }
            let p = s.a + (s.b - s.a) * f;
            let d = edges
                .iter()
                .map(|&(a, b)| super::arrange::dist_to_segment(p, [a, b]))
                .fold(f64::INFINITY, f64::min);
            assert!(
                d <= 5.0 * tol,
                "segment tag {} not covered at {p} (distance {d}, tol {tol})",
                s.tag
            );
        }
    }
}

#[test]
fn no_segments_returns_the_input_triangle() {
    let input = FaceInput {
        corners: base_corners(),
        ..Default::default()
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(out.triangles, vec![[0, 1, 2]]);
    assert_eq!(out.points.len(), 3);
    assert!(out.constrained.is_empty());
    assert_eq!(stats.faces, 1);
    assert_eq!(stats.output_triangles, 1);
}

#[test]
fn splits_only_fan_the_boundary() {
    let input = FaceInput {
        corners: base_corners(),
        edge_splits: [vec![0.3, 0.6], vec![], vec![0.5]],
        segments: vec![],
    };
    let (out, _) = run(&input, 1e-6);
    assert_eq!(out.points.len(), 6);
    assert_eq!(out.triangles.len(), 4);
}

#[test]
fn one_segment_edge_to_edge() {
    let c = base_corners();
    let input = FaceInput {
        corners: c,
        edge_splits: [vec![0.5], vec![0.4], vec![]],
        segments: vec![seg(split_point(c, 0, 0.5), split_point(c, 1, 0.4), 7)],
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(out.points.len(), 5);
    assert_eq!(out.triangles.len(), 3);
    assert_eq!(out.constrained, vec![([3, 4], 7)]);
    assert_eq!(stats.crossings, 0);
}

#[test]
fn segment_running_slightly_outside_is_clipped() {
    let c = base_corners();
    let (s0, s1) = (split_point(c, 0, 0.5), split_point(c, 1, 0.4));
    let d = (s1 - s0).normalize() * 0.5e-6;
    let input = FaceInput {
        corners: c,
        edge_splits: [vec![0.5], vec![0.4], vec![]],
        segments: vec![seg(s0 - d, s1 + d, 7)],
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(out.constrained, vec![([3, 4], 7)]);
    assert_eq!(stats.endpoints_snapped_far, 0);
}

#[test]
fn segment_ending_inside() {
    let c = base_corners();
    let input = FaceInput {
        corners: c,
        edge_splits: [vec![0.5], vec![], vec![]],
        segments: vec![seg(split_point(c, 0, 0.5), v(0.0, 0.0), 1)],
    };
    let (out, _) = run(&input, 1e-6);
    assert_eq!(out.points.len(), 5);
    assert_eq!(out.points[4].pos, v(0.0, 0.0));
    assert_eq!(out.triangles.len(), 4);
    assert_eq!(out.constrained, vec![([3, 4], 1)]);
}

#[test]
fn two_crossing_segments() {
    let c = base_corners();
    let input = FaceInput {
        corners: c,
        edge_splits: [vec![0.3, 0.7], vec![0.5], vec![0.5]],
        segments: vec![
            seg(split_point(c, 0, 0.3), split_point(c, 1, 0.5), 1),
            seg(split_point(c, 0, 0.7), split_point(c, 2, 0.5), 2),
        ],
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(stats.crossings, 1);
    assert_eq!(out.points.len(), 8);
    assert_eq!(out.triangles.len(), 7);
    assert_eq!(out.constrained.len(), 4);
}

#[test]
fn crossings_closer_than_tol_merge() {
    // Three lines through almost one point: three crossings within 1e-9 become one point.
    let c = base_corners();
    let p = v(0.1, 0.05);
    let mut segments = Vec::new();
    for (i, ang) in [0.1f64, 1.2, 2.3].into_iter().enumerate() {
        let d = v(ang.cos(), ang.sin()) * 0.5;
        let off = v(1e-10 * i as f64, -2e-10 * i as f64);
        segments.push(seg(p - d + off, p + d + off, i as u32));
    }
    let input = FaceInput {
        corners: c,
        edge_splits: Default::default(),
        segments,
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(stats.crossings, 3);
    assert_eq!(out.points.len(), 3 + 6 + 1);
    assert_eq!(out.constrained.len(), 6);
}

/// Segments through (almost) one point: spade's own split mode panics on this.
fn fan_input(seed: u64, n: usize, to_boundary: bool) -> (FaceInput, f64) {
    let c = base_corners();
    let mut rng = SplitMix64::new(SplitMix64::seed_from(&[seed, n as u64]));
    let centre = v(0.05, -0.1);
    let tol = 1e-6;
    let mut splits: [Vec<f64>; 3] = Default::default();
    let mut segments = Vec::new();
    for i in 0..n {
        let ang = rng.next_f64() * std::f64::consts::TAU;
        let d = v(ang.cos(), ang.sin());
        let jitter = v(rng.next_f64() - 0.5, rng.next_f64() - 0.5) * 2e-9;
        let a = centre + jitter;
        if to_boundary {
            // Ray to the boundary: the exit point becomes a split of that edge.
            let mut best = (f64::INFINITY, 0usize, 0.0);
            for k in 0..3 {
                let (p, q) = (c[k], c[(k + 1) % 3]);
                let e = q - p;
                let den = d.perp_dot(e);
                if den.abs() < 1e-12 {
                    continue;
                }
                let s = (p - a).perp_dot(e) / den;
                let t = (p - a).perp_dot(d) / den;
                if s > 0.0 && (0.0..=1.0).contains(&t) && s < best.0 {
                    best = (s, k, t);
                }
            }
            let (_, k, t) = best;
            let t = t.clamp(1e-3, 1.0 - 1e-3);
            splits[k].push(t);
            segments.push(seg(a, split_point(c, k, t), i as u32));
        } else {
            let (l0, l1) = (0.05 + 0.4 * rng.next_f64(), 0.05 + 0.4 * rng.next_f64());
            segments.push(seg(a - d * l0, a + d * l1, i as u32));
        }
    }
    for s in &mut splits {
        s.sort_by(f64::total_cmp);
        s.dedup();
    }
    // Rays whose splits were deduplicated still end at an existing split.
    (
        FaceInput {
            corners: c,
            edge_splits: splits,
            segments,
        },
        tol,
    )
}

#[test]
fn fan_of_100_segments_through_one_point() {
    for seed in 0..20 {
        let (input, tol) = fan_input(seed, 100, false);
        let (out, stats) = run(&input, tol);
        assert!(stats.crossings > 4000, "{stats:?}");
        // The crossings near the centre collapse to very few points.
        let centre = v(0.05, -0.1);
        let near = out
            .points
            .iter()
            .filter(|p| (p.pos - centre).length() < 1e-4)
            .count();
        // (Pairs at a tiny angle cross a few tol away from the centre.)
        assert!((1..=25).contains(&near), "{near} points near the centre");
    }
}

#[test]
fn fan_of_100_rays_to_the_boundary() {
    for seed in 0..20 {
        let (input, tol) = fan_input(seed, 100, true);
        let (out, stats) = run(&input, tol);
        assert_eq!(stats.endpoints_snapped_far, 0);
        assert!(out.triangles.len() >= 100);
    }
}

#[test]
fn fan_of_400_segments_is_not_quadratic_in_rounds() {
    let (input, tol) = fan_input(99, 400, false);
    let (_, stats) = run(&input, tol);
    assert_eq!(stats.rounds_capped, 0);
}

#[test]
fn nearly_parallel_within_tol_share_edges() {
    let input = FaceInput {
        corners: base_corners(),
        edge_splits: Default::default(),
        segments: vec![
            seg(v(-0.5, 0.0), v(0.5, 0.0), 1),
            seg(v(-0.3, 1e-9), v(0.4, -1e-9), 2),
        ],
    };
    let (out, stats) = run(&input, 1e-6);
    // Their lines cross at x = 0.05, 1e-9 off: within tol they overlap, so that is no
    // crossing (rounding would move it anywhere along them). b0 and b1 split the first:
    // a0-b0 (1), b0-b1 (1 and 2), b1-a1 (1).
    assert_eq!(stats.crossings, 0);
    assert_eq!(out.points.len(), 7);
    assert_eq!(out.constrained.len(), 4);
}

/// A ground face of `properties::shuffled_triangles_counterexample`: five boundary pieces
/// along one line (a shadow edge drawn by several swaths), overlapping. Rotating the
/// corners moves the face frame's origin by an ulp, which made two overlapping pieces cross
/// properly in exact arithmetic one way and not the other (15 or 13 triangles).
#[test]
#[allow(clippy::approx_constant)] // the face frame's exact bits, one ulp off √2
fn overlapping_collinear_pieces_do_not_depend_on_the_corner_order() {
    let corners = [
        v(1.414213562373095, -0.4714045207910317),
        v(5.551115123125783e-17, 0.9428090415820634),
        v(-1.414213562373095, -0.4714045207910316),
    ];
    let splits: [Vec<f64>; 3] = [
        vec![0.19205054030226446],
        vec![0.7626694299506307, 0.9938347194456636],
        vec![0.006165280554336405, 0.07500000298023224, 0.907380123016229],
    ];
    let pieces = |end: f64| {
        let (a, b) = (
            v(-1.0872964748193163, -0.3566194760225871),
            v(-1.202081519587761, -0.4714045207910316),
        );
        let (c, d) = (
            v(-1.1846434728362059, end),
            v(-0.9725114300508719, -0.24183443125414256),
        );
        vec![
            seg(a, b, 0),
            seg(a, d, 0),
            seg(a, c, 0),
            seg(b, c, 0),
            seg(
                v(-1.3967755156215396, -0.4714045207910316),
                v(-1.4054945389973172, -0.46268549741525394),
                0,
            ),
            seg(d, c, 0),
            seg(
                v(-0.9725114300508719, -0.24183443125414267),
                v(-1.078577451443539, -0.1357684098614757),
                0,
            ),
            seg(
                v(1.142613083616552, -0.19980404203448865),
                v(1.1522449900215415, -0.4714045207910315),
                0,
            ),
        ]
    };
    let mut sizes = Vec::new();
    // The two frames' corner orders, each with the one coordinate rounded either way.
    for rot in [0, 1] {
        for end in [-0.4539664740394766, -0.4539664740394765] {
            let mut input = FaceInput {
                corners,
                edge_splits: splits.clone(),
                segments: pieces(end),
            };
            input.corners.rotate_left(rot);
            input.edge_splits.rotate_left(rot);
            let (out, stats) = run(&input, 1.7152661388297184e-5);
            assert_eq!(stats.crossings, 0, "rotation {rot}, end {end}");
            sizes.push(out.triangles.len());
        }
    }
    assert!(sizes.iter().all(|&n| n == 13), "{sizes:?}");
}

#[test]
fn nearly_parallel_crossing() {
    let ang = 1e-4f64;
    let d = v(ang.cos(), ang.sin());
    let p = v(0.1, 0.0);
    let input = FaceInput {
        corners: base_corners(),
        edge_splits: Default::default(),
        segments: vec![
            seg(v(-0.5, 0.0), v(0.5, 0.0), 1),
            seg(p - d * 0.55, p + d * 0.45, 2),
        ],
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(stats.crossings, 1);
    assert_eq!(out.points.len(), 8);
    assert_eq!(out.constrained.len(), 4);
}

#[test]
fn nearly_parallel_apart_stay_apart() {
    let input = FaceInput {
        corners: base_corners(),
        edge_splits: Default::default(),
        segments: vec![
            seg(v(-0.5, 0.0), v(0.5, 0.0), 1),
            seg(v(-0.5, 1e-5), v(0.5, 1.1e-5), 2),
        ],
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(stats.crossings, 0);
    assert_eq!(out.points.len(), 7);
    assert_eq!(out.constrained.len(), 2);
}

#[test]
fn collinear_overlapping_segments() {
    let input = FaceInput {
        corners: base_corners(),
        edge_splits: Default::default(),
        segments: vec![
            seg(v(-0.5, 0.0), v(0.2, 0.0), 1),
            seg(v(-0.2, 0.0), v(0.5, 0.0), 2),
        ],
    };
    let (out, _) = run(&input, 1e-6);
    assert_eq!(out.points.len(), 7);
    let idx = |x: f64| out.points.iter().position(|p| p.pos == v(x, 0.0)).unwrap() as u32;
    let (a0, b0, a1, b1) = (idx(-0.5), idx(-0.2), idx(0.2), idx(0.5));
    let mm = |a: u32, b: u32| [a.min(b), a.max(b)];
    let mut want = vec![
        (mm(a0, b0), 1),
        (mm(b0, a1), 1),
        (mm(b0, a1), 2),
        (mm(a1, b1), 2),
    ];
    want.sort_unstable();
    assert_eq!(out.constrained, want);
}

#[test]
fn duplicate_segments() {
    let a = v(-0.5, 0.1);
    let b = v(0.4, -0.2);
    let input = FaceInput {
        corners: base_corners(),
        edge_splits: Default::default(),
        segments: vec![seg(a, b, 1), seg(b, a, 2), seg(a, b, 1)],
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(out.points.len(), 5);
    assert_eq!(out.constrained, vec![([3, 4], 1), ([3, 4], 2)]);
    assert!(stats.points_merged >= 4);
}

#[test]
fn segments_shorter_than_tol_are_dropped() {
    let input = FaceInput {
        corners: base_corners(),
        edge_splits: Default::default(),
        segments: vec![seg(v(0.0, 0.0), v(0.4e-6, 0.3e-6), 1)],
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(stats.segments_dropped_short, 1);
    assert_eq!(out.triangles, vec![[0, 1, 2]]);
}

#[test]
fn endpoint_near_a_corner_snaps_to_it() {
    let c = base_corners();
    let g = (c[0] + c[1] + c[2]) / 3.0;
    let near = c[0] + (g - c[0]).normalize() * 0.5e-6;
    let input = FaceInput {
        corners: c,
        edge_splits: [vec![], vec![0.5], vec![]],
        segments: vec![seg(near, split_point(c, 1, 0.5), 3)],
    };
    let (out, _) = run(&input, 1e-6);
    assert_eq!(out.points.len(), 4);
    assert_eq!(out.triangles.len(), 2);
    assert_eq!(out.constrained, vec![([0, 3], 3)]);
}

#[test]
fn segment_along_an_edge_follows_the_boundary() {
    let c = base_corners();
    let input = FaceInput {
        corners: c,
        edge_splits: [vec![0.25, 0.5, 0.75], vec![], vec![]],
        segments: vec![seg(split_point(c, 0, 0.25), split_point(c, 0, 0.75), 4)],
    };
    let (out, _) = run(&input, 1e-6);
    assert_eq!(out.constrained, vec![([3, 4], 4), ([4, 5], 4)]);
}

#[test]
fn endpoint_without_split_is_an_error_or_a_counted_snap() {
    let c = base_corners();
    let len = (c[1] - c[0]).length();
    let on_edge = split_point(c, 0, 0.5);
    let input = FaceInput {
        corners: c,
        edge_splits: Default::default(),
        segments: vec![seg(v(0.0, 0.0), on_edge, 9)],
    };
    let mut stats = RefacetStats::default();
    match refacet_face(&input, 1e-6, &mut stats) {
        Err(RefacetError::MissingSplit {
            segment: 0,
            tag: 9,
            edge: 0,
            ..
        }) => {}
        other => panic!("expected MissingSplit, got {other:?}"),
    }
    // A split 3 tol away: snapped and counted.
    let input = FaceInput {
        edge_splits: [vec![0.5 + 3e-6 / len], vec![], vec![]],
        ..input
    };
    let (out, stats) = run(&input, 1e-6);
    assert_eq!(stats.endpoints_snapped_far, 1);
    assert_eq!(out.points.len(), 5);
}

#[test]
fn bad_inputs_are_errors() {
    let c = base_corners();
    let mut stats = RefacetStats::default();
    let cw = FaceInput {
        corners: [c[0], c[2], c[1]],
        ..Default::default()
    };
    assert_eq!(
        refacet_face(&cw, 1e-6, &mut stats),
        Err(RefacetError::DegenerateFace)
    );
    let bad_splits = FaceInput {
        corners: c,
        edge_splits: [vec![0.5, 0.5], vec![], vec![]],
        segments: vec![],
    };
    assert!(matches!(
        refacet_face(&bad_splits, 1e-6, &mut stats),
        Err(RefacetError::BadSplits { edge: 0, .. })
    ));
    let nan = FaceInput {
        corners: c,
        edge_splits: Default::default(),
        segments: vec![seg(v(f64::NAN, 0.0), v(0.0, 0.0), 0)],
    };
    assert!(matches!(
        refacet_face(&nan, 1e-6, &mut stats),
        Err(RefacetError::NonFiniteSegment { segment: 0, .. })
    ));
    assert!(matches!(
        refacet_face(&nan, f64::NAN, &mut stats),
        Err(RefacetError::BadTolerance(_))
    ));
}

/// A generic configuration: crossings, an interior end, a corner end, boundary ends.
fn generic_input(scale: f64) -> FaceInput {
    let c = base_corners();
    let segs = [
        (split_point(c, 0, 0.3), split_point(c, 1, 0.6)),
        (split_point(c, 0, 0.7), split_point(c, 2, 0.45)),
        (c[2], v(0.13, -0.21)),
        (v(-0.71, -0.33), v(0.52, 0.17)),
        (v(-0.2, -0.6), v(-0.2 + 1e-7, 0.4)),
    ];
    FaceInput {
        corners: c.map(|p| p * scale),
        edge_splits: [vec![0.3, 0.7], vec![0.6], vec![0.45]],
        segments: segs
            .iter()
            .enumerate()
            .map(|(i, &(a, b))| seg(a * scale, b * scale, i as u32))
            .collect(),
    }
}

#[test]
fn huge_and_tiny_faces_give_the_same_topology() {
    let (unit, s1) = run(&generic_input(1.0), 1e-6);
    for scale in [1e6, 1e-6] {
        let (out, s) = run(&generic_input(scale), 1e-6 * scale);
        assert_eq!(out.points.len(), unit.points.len(), "scale {scale}");
        assert_eq!(out.triangles.len(), unit.triangles.len(), "scale {scale}");
        assert_eq!(out.constrained, unit.constrained, "scale {scale}");
        assert_eq!(s, s1, "scale {scale}");
    }
}

#[test]
fn face_frame_round_trip() {
    let tri = [
        DVec3::new(1.0, 2.0, 3.0),
        DVec3::new(4.0, 2.5, 3.5),
        DVec3::new(2.0, 5.0, 2.0),
    ];
    let f = FaceFrame::new(tri).unwrap();
    let c = f.corners_2d(tri);
    assert!(orient2d(c[0], c[1], c[2]) > 0.0);
    assert!(((c[0] + c[1] + c[2]) / 3.0).length() < 1e-12);
    for p in tri {
        assert!((f.to_3d(f.to_2d(p)) - p).length() < 1e-12);
    }
    assert!(f.u.dot(f.normal).abs() < 1e-15);
    // u runs along the longest edge (here 1 → 2).
    assert!(((c[2] - c[1]).y).abs() < 1e-12);
    assert!((c[2] - c[1]).x > 0.0);
    assert!(FaceFrame::new([tri[0], tri[1], tri[0] * 2.0 - tri[1]]).is_none());
    assert!(FaceFrame::new([tri[0], tri[0], tri[1]]).is_none());
}

#[test]
fn recipes_are_exact_on_corners_and_edges() {
    let c = base_corners();
    let input = FaceInput {
        corners: c,
        edge_splits: [vec![0.5], vec![], vec![]],
        segments: vec![seg(split_point(c, 0, 0.5), v(0.0, 0.0), 1)],
    };
    let (out, _) = run(&input, 1e-6);
    let corners = [10, 11, 12];
    assert_eq!(out.points[1].recipe(corners), VertexRecipe::original(11));
    let r = out.points[3].recipe(corners);
    assert_eq!(r.src, [10, 11, 10]);
    assert_eq!(r.weight, [0.5, 0.5, 0.0]);
    assert_eq!(out.points[4].recipe(corners).src, corners);
}

#[test]
fn stats_add() {
    let mut a = RefacetStats {
        faces: 1,
        crossings: 2,
        ..Default::default()
    };
    a += a;
    assert_eq!(a.faces, 2);
    assert_eq!(a.crossings, 4);
}

/// A random face: triangle, splits and segments between splits, corners and interior points
/// (some shared or nearly shared, to make fans and merges).
fn random_face(rng: &mut SplitMix64, nseg: usize) -> (FaceInput, f64) {
    loop {
        let mut c = [0; 3].map(|_| v(rng.next_f64() * 20.0 - 10.0, rng.next_f64() * 20.0 - 10.0));
        if orient2d(c[0], c[1], c[2]) < 0.0 {
            c.swap(1, 2);
        }
        if let Some(face) = build_face(c, rng, nseg) {
            return face;
        }
    }
}

fn min_angle_ok(c: [DVec2; 3]) -> bool {
    (0..3).all(|k| {
        let a = c[(k + 1) % 3] - c[k];
        let b = c[(k + 2) % 3] - c[k];
        let cos = a.dot(b) / (a.length() * b.length());
        cos.is_finite() && cos < (3f64).to_radians().cos()
    })
}

fn build_face(c: [DVec2; 3], rng: &mut SplitMix64, nseg: usize) -> Option<(FaceInput, f64)> {
    if !(orient2d(c[0], c[1], c[2]) > 0.0) || !min_angle_ok(c) {
        return None;
    }
    let g = (c[0] + c[1] + c[2]) / 3.0;
    let c = c.map(|p| p - g);
    let longest = (0..3)
        .map(|k| (c[(k + 1) % 3] - c[k]).length())
        .fold(0.0, f64::max);
    let tol = 1e-6 * longest;
    let mut splits: [Vec<f64>; 3] = Default::default();
    for s in &mut splits {
        let n = (rng.next_u64() % 4) as usize;
        for _ in 0..n {
            s.push(0.02 + 0.96 * rng.next_f64());
        }
        s.sort_by(f64::total_cmp);
        s.dedup_by(|a, b| *a - *b < 0.01);
    }
    let interior = |rng: &mut SplitMix64| {
        let w = [0; 3].map(|_| 0.05 + rng.next_f64());
        let s = w[0] + w[1] + w[2];
        c[0] * (w[0] / s) + c[1] * (w[1] / s) + c[2] * (w[2] / s)
    };
    let pool = [interior(rng), interior(rng)];
    let end = |rng: &mut SplitMix64| -> DVec2 {
        let sel = rng.next_u64() as usize;
        match sel % 6 {
            0 => c[(sel / 6) % 3],
            1 => {
                let k = (sel / 6) % 3;
                if splits[k].is_empty() {
                    interior(rng)
                } else {
                    split_point(c, k, splits[k][(sel / 18) % splits[k].len()])
                }
            }
            2 | 3 => interior(rng),
            4 => pool[(sel / 6) % 2],
            _ => {
                let j = v(rng.next_f64() - 0.5, rng.next_f64() - 0.5) * 0.2 * tol;
                pool[(sel / 6) % 2] + j
            }
        }
    };
    let segments = (0..nseg)
        .map(|i| {
            let a = end(rng);
            let b = end(rng);
            seg(a, b, i as u32)
        })
        .collect();
    Some((
        FaceInput {
            corners: c,
            edge_splits: splits,
            segments,
        },
        tol,
    ))
}

fn scaled(input: &FaceInput, k: f64) -> FaceInput {
    FaceInput {
        corners: input.corners.map(|p| p * k),
        edge_splits: input.edge_splits.clone(),
        segments: input
            .segments
            .iter()
            .map(|s| seg(s.a * k, s.b * k, s.tag))
            .collect(),
    }
}

#[test]
fn thousand_random_faces_with_ten_segments() {
    let mut rng = SplitMix64::new(12345);
    let mut total = RefacetStats::default();
    for _ in 0..1000 {
        let (input, tol) = random_face(&mut rng, 10);
        let (_, stats) = run(&input, tol);
        total += stats;
    }
    assert_eq!(total.faces, 1000);
    assert_eq!(total.constraints_refused, 0);
    assert!(total.crossings > 1000, "{total:?}");
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        max_global_rejects: 1_000_000,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_faces_are_valid_deterministic_and_scale_invariant(
        seed in any::<u64>(),
        corners in prop::array::uniform3((-10.0f64..10.0, -10.0f64..10.0)),
        nseg in 0usize..16,
    ) {
        let c = corners.map(|(x, y)| v(x, y));
        let c = if orient2d(c[0], c[1], c[2]) < 0.0 { [c[0], c[2], c[1]] } else { c };
        let mut rng = SplitMix64::new(seed);
        let face = build_face(c, &mut rng, nseg);
        prop_assume!(face.is_some());
        let (input, tol) = face.unwrap();
        let (out, stats) = run(&input, tol);
        // Determinism.
        let (again, stats_again) = run(&input, tol);
        prop_assert_eq!(&out, &again);
        prop_assert_eq!(stats, stats_again);
        // Scale invariance.
        let (big, big_stats) = run(&scaled(&input, 1e3), tol * 1e3);
        prop_assert_eq!(big.points.len(), out.points.len());
        prop_assert_eq!(big.triangles.len(), out.triangles.len());
        prop_assert_eq!(&big.constrained, &out.constrained);
        prop_assert_eq!(big_stats, stats);
    }
}

#[test]
fn dense_faces_with_a_coarse_tolerance() {
    // Many segments and a tolerance 1000× the default: merges, reroutes and near-incidences
    // everywhere.
    let mut rng = SplitMix64::new(777);
    let mut total = RefacetStats::default();
    for _ in 0..300 {
        let (input, tol) = random_face(&mut rng, 40);
        let (_, stats) = run(&input, tol * 1000.0);
        total += stats;
    }
    assert_eq!(total.constraints_refused, 0);
    assert!(total.points_merged > 0, "{total:?}");
}

/// Slow in a debug build: `cargo test --release -- --ignored fan_of_1000`.
#[test]
#[ignore]
fn fan_of_1000_segments_through_one_point() {
    for to_boundary in [false, true] {
        let (input, tol) = fan_input(5, 1000, to_boundary);
        let (_, stats) = run(&input, tol);
        assert_eq!(stats.rounds_capped, 0);
    }
}

#[test]
fn fan_face_keeps_every_split_on_the_boundary() {
    // A collinear face (no frame, no area) whose neighbours split two of its edges.
    let splits = [vec![0.25, 0.5], vec![], vec![0.75]];
    let out = fan_face([DVec2::ZERO; 3], &splits);
    assert_eq!(out.points.len(), 3 + 3 + 1);
    assert_eq!(out.points[3].on_edge, Some((0, 0.25)));
    assert_eq!(out.points[5].on_edge, Some((2, 0.75)));
    assert_eq!(out.points[5].bary, [0.75, 0.0, 0.25]);
    // Polygon 0, 3, 4, 1, 2, 5 fanned from the centroid 6: each polygon edge in exactly
    // one triangle, in the corners' order.
    assert_eq!(out.triangles.len(), 6);
    let polygon = [0u32, 3, 4, 1, 2, 5];
    for i in 0..6 {
        let (a, b) = (polygon[i], polygon[(i + 1) % 6]);
        let n = out
            .triangles
            .iter()
            .filter(|t| (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b))
            .count();
        assert_eq!(n, 1, "edge {a} → {b}");
    }
    assert!(out.triangles.iter().all(|t| t.contains(&6)));
}

#[test]
fn ladder_face_cuts_a_collapsed_face_into_bands_between_matching_splits() {
    // Corners 2 and 0 welded (edge 2 collapsed), apex 1: edge 0 runs up from the base to the
    // apex, edge 1 back down; the welded edge's splits at 0.3 and 0.6 from the base are
    // 0.4 and 0.7 along edge 1.
    let corners = [
        DVec2::new(0.0, 0.0),
        DVec2::new(10.0, 0.0),
        DVec2::new(0.0, 1.0),
    ];
    let splits = [vec![0.3, 0.6], vec![0.4, 0.7], vec![]];
    let out = ladder_face(corners, &splits, 2);
    assert_eq!(out.points.len(), 3 + 4, "no centroid");
    assert_eq!(out.triangles.len(), 5);
    let pos = |p: u32| out.points[p as usize].pos;
    let mut area = 0.0;
    for t in &out.triangles {
        let a = orient2d(pos(t[0]), pos(t[1]), pos(t[2]));
        assert!(a > 0.0, "{t:?} counter-clockwise");
        area += 0.5 * a;
        // Every triangle lies in one band: between x = 0, 3, 6, 10 (the rungs).
        let xs = t.map(|p| pos(p).x);
        let (lo, hi) = (
            xs.iter().copied().fold(f64::INFINITY, f64::min),
            xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        assert!(
            [(0.0, 3.0), (3.0, 6.0), (6.0, 10.0)]
                .iter()
                .any(|(a, b)| lo >= a - 1e-12 && hi <= b + 1e-12),
            "{t:?} spans x {lo}..{hi}"
        );
    }
    assert!((area - 5.0).abs() < 1e-12, "covers the face: {area}");
    // Splits that do not pair up: the centroid fan.
    let odd = [vec![0.3], vec![0.4, 0.7], vec![]];
    assert_eq!(ladder_face(corners, &odd, 2), fan_face(corners, &odd));
}

#[test]
fn cocircular_quads_take_the_same_diagonal_at_every_scale() {
    // A right triangle cut by an axis-aligned cross: the rectangles between the cross, the
    // legs and the corner are cocircular quads, whose free diagonal the Delaunay criterion
    // leaves to the coordinates' rounding (as the rect fixture's grid, at 1e-3 scale).
    let c = [v(0.0, 0.0), v(1.0, 0.0), v(0.0, 1.0)];
    let g = (c[0] + c[1] + c[2]) / 3.0;
    let c = c.map(|p| p - g);
    let at = |x: f64, y: f64| v(x, y) - g;
    let input = FaceInput {
        corners: c,
        edge_splits: [vec![0.2], vec![0.3, 0.8], vec![0.7]],
        segments: vec![
            seg(at(0.2, 0.0), at(0.2, 0.8), 0),
            seg(at(0.0, 0.3), at(0.7, 0.3), 0),
        ],
    };
    let tol = 1e-6;
    let (out, _) = run(&input, tol);
    assert_eq!(out.points.len(), 8, "{:?}", out.points);
    for k in [1e-3, 1e3, 0.37, 3.1, 1.7e-5, 6.02e4] {
        let (o, _) = run(&scaled(&input, k), tol * k);
        assert_eq!(o.triangles, out.triangles, "scale {k}");
    }
}
