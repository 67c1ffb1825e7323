//! Graded splits around intersection and contact lines, for the soft lights' refinement.
//!
//! A contact line inside a big receiver face (a block's footprint on the Cornell box's
//! floor, two triangles) is cut in by its segments alone: the constrained triangulation
//! then joins the footprint's corners to the face's far corners, in slivers along the face's
//! long edges where a corner lies near them (3.5 cm from the floor's 2.8 m diagonal), and
//! refinement, which splits edges at their midpoints, keeps their shape while it resolves
//! the penumbrae there. So before the split, the lines' segments and the face's edges are
//! cut at midpoints, recursively, while a piece is longer than twice its middle's distance
//! to the face's boundary (segments) or to the lines' points (edges), and longer than twice
//! the refinement's shortest split edge: the pieces then shrink toward where the line comes
//! near, as the triangles must, and the triangulation's are about as wide as long.
//! An edge is graded from the points of all its faces (its parameters are canonical, from
//! its low vertex), and only where every face on it has lines, so both faces split it at the
//! same points and a face without lines gets no fan of slivers.

use std::collections::BTreeMap;

use glam::DVec3;

use crate::geom::segment_distance;
use crate::mesh::{Prepared, NONE};
use crate::visibility::{Discontinuity, FaceRef, TracePoint, INTERSECTION};

/// Splits the intersection and contact segments of `discs` in place and returns the extra
/// edge splits, (instance, welded edge) → canonical parameters (unsorted). `min_len`: no
/// piece is split below twice this (the refinement's shortest split edge).
pub fn grade_cuts(
    discs: &mut Vec<Discontinuity>,
    prepared: &Prepared,
    min_len: f64,
) -> BTreeMap<(u32, u32), Vec<f64>> {
    // Per face with lines: its lines' points (after their split).
    let mut points: BTreeMap<FaceRef, Vec<DVec3>> = BTreeMap::new();
    let mut graded = Vec::with_capacity(discs.len());
    for d in discs.drain(..) {
        if d.light != INTERSECTION {
            graded.push(d);
            continue;
        }
        let mesh = &prepared.instances[d.receiver.instance as usize];
        let tri = mesh.face_positions(d.receiver.face as usize);
        let to_boundary = |p: DVec3| {
            (0..3)
                .map(|k| segment_distance(p, tri[k], tri[(k + 1) % 3]))
                .fold(f64::INFINITY, f64::min)
        };
        let (a, b) = (d.a.position(), d.b.position());
        let cuts = bisect(a, b, &to_boundary, min_len);
        let face_points = points.entry(d.receiver).or_default();
        face_points.push(a);
        face_points.push(b);
        let mut ends: Vec<TracePoint> = Vec::with_capacity(cuts.len() + 2);
        ends.push(d.a.clone());
        for s in cuts {
            let p = a + (b - a) * s;
            face_points.push(p);
            ends.push(TracePoint::Interior(p));
        }
        ends.push(d.b.clone());
        for w in ends.windows(2) {
            graded.push(Discontinuity {
                receiver: d.receiver,
                a: w[0].clone(),
                b: w[1].clone(),
                light: INTERSECTION,
            });
        }
    }
    *discs = graded;

    let mut splits: BTreeMap<(u32, u32), Vec<f64>> = BTreeMap::new();
    let mut edges: Vec<(u32, u32)> = points
        .keys()
        .flat_map(|r| {
            let mesh = &prepared.instances[r.instance as usize];
            mesh.topology.face_edges[r.face as usize]
                .into_iter()
                .filter(|&e| e != NONE)
                .map(move |e| (r.instance, e))
        })
        .collect();
    edges.sort_unstable();
    edges.dedup();
    for (instance, e) in edges {
        let mesh = &prepared.instances[instance as usize];
        let mut near: Vec<DVec3> = Vec::new();
        let every_face_has_lines =
            mesh.topology.faces_of_edge(e).iter().all(|&face| {
                match points.get(&FaceRef { instance, face }) {
                    Some(ps) => {
                        near.extend_from_slice(ps);
                        true
                    }
                    None => false,
                }
            });
        if !every_face_has_lines {
            continue;
        }
        let v = mesh.topology.edges[e as usize].v;
        let (lo, hi) = (
            mesh.weld.positions[v[0] as usize],
            mesh.weld.positions[v[1] as usize],
        );
        let to_lines = |p: DVec3| {
            near.iter()
                .map(|q| p.distance(*q))
                .fold(f64::INFINITY, f64::min)
        };
        let ts = bisect(lo, hi, &to_lines, min_len);
        if !ts.is_empty() {
            splits.insert((instance, e), ts);
        }
    }
    splits
}

/// How much longer than twice a distance a piece must be to be cut: exact ties (a line
/// across a square face from edge to edge, its middle half its length from both) stay
/// uncut whatever rounding a scaled or moved copy of the face adds.
const TIE_SLACK: f64 = 1e-9;

/// The parameters (in (0, 1), increasing) where segment `a`–`b` is cut at midpoints,
/// recursively, while a piece is longer than twice `distance` of its middle and than
/// `2 min_len` (beyond [`TIE_SLACK`]).
fn bisect(a: DVec3, b: DVec3, distance: &dyn Fn(DVec3) -> f64, min_len: f64) -> Vec<f64> {
    let len = a.distance(b);
    let mut out = Vec::new();
    let mut pieces = vec![(0.0f64, 1.0f64)];
    while let Some((s0, s1)) = pieces.pop() {
        let piece = (s1 - s0) * len;
        let mid = 0.5 * (s0 + s1);
        let longer = |d: f64| piece > 2.0 * d * (1.0 + TIE_SLACK);
        if longer(min_len) && longer(distance(a + (b - a) * mid)) {
            out.push(mid);
            pieces.push((s0, mid));
            pieces.push((mid, s1));
        }
    }
    out.sort_by(f64::total_cmp);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::prepare_instance;
    use crate::mesh::topology::tests::cube;
    use crate::visibility::{intersection_boundaries, SceneFaces};

    /// A line across a 3 × 1 face from its bottom edge to its top, its middle half its length
    /// from both and farther from the sides (an exact tie): uncut, and uncut alike when the
    /// face is scaled or moved off exact coordinates (the rounding must not break the tie),
    /// for lines at many places across it.
    #[test]
    fn an_exact_tie_is_cut_alike_at_every_scale_and_offset() {
        let square = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(3.0, 0.0, 0.0),
            DVec3::new(3.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        let cuts = |k: f64, offset: DVec3, x: f64| {
            let p = square.map(|c| c * k + offset);
            let boundary = |q: DVec3| {
                (0..4)
                    .map(|i| segment_distance(q, p[i], p[(i + 1) % 4]))
                    .fold(f64::INFINITY, f64::min)
            };
            let (a, b) = (
                DVec3::new(x, 0.0, 0.0) * k + offset,
                DVec3::new(x, 1.0, 0.0) * k + offset,
            );
            bisect(a, b, &boundary, 1e-3 * k)
        };
        for i in 1..40 {
            // Where the bottom and top edges are the nearest.
            let x = 0.5 + i as f64 / 20.0;
            let exact = cuts(1.0, DVec3::ZERO, x);
            assert!(exact.is_empty(), "{x}: {exact:?}");
            for j in 0..50 {
                // Scales from 1e-3 to 1e3, offsets up to 1e3 (deterministic).
                let u = (j as f64 * 0.618_033_988_749_895).fract();
                let k = 10f64.powf(6.0 * u - 3.0);
                let offset = DVec3::new(1e3 * u, -7.0 * j as f64, 3.3 * j as f64);
                assert_eq!(cuts(k, offset, x), exact, "{x}, scale {k}, offset {offset}");
            }
        }
    }

    /// A 0.6 box and a 0.4 box resting on a 2 × 2 plate of two triangles (diagonal
    /// x = −z), one on each side of the diagonal, the first's corner (0.3, −0.35) 0.035
    /// from it, and a third plate triangle beside the second (no lines on it). The footprint's sides and the plate's edges are bisected: every
    /// piece within twice its middle's distance to the face's boundary (sides) or to the
    /// lines' points (edges) or within twice `min_len`, shorter toward the near corner;
    /// the edge shared with the third triangle is left alone; the sides still cover the
    /// footprints exactly.
    #[test]
    fn pieces_shrink_toward_the_lines_and_only_where_every_face_has_lines() {
        let v = DVec3::new;
        let plate = [
            v(-1., 0., -1.),
            v(1., 0., -1.),
            v(1., 0., 1.),
            v(-1., 0., 1.),
            v(3., 0., -1.),
        ];
        let (bp, bt) = cube(v(-0.3, 0.0, -0.95), 0.6);
        let (cp, ct) = cube(v(0.4, 0.0, 0.4), 0.4);
        let prepared = Prepared {
            instances: vec![
                prepare_instance(&plate, &[[0, 1, 3], [1, 2, 3], [1, 4, 2]], 0.0),
                prepare_instance(&bp, &bt, 0.0),
                prepare_instance(&cp, &ct, 0.0),
            ],
            ..Default::default()
        };
        let faces = SceneFaces::new(&prepared, &[0, 1, 2], &[0, 1, 2], 10.0);
        let (mut discs, _) = intersection_boundaries(&faces, 0.01);
        discs.retain(|d| d.receiver.instance == 0);
        let before: f64 = discs
            .iter()
            .map(|d| d.a.position().distance(d.b.position()))
            .sum();
        assert!((before - 4.0).abs() < 1e-9, "{before}");
        let min_len = 0.01;
        let splits = grade_cuts(&mut discs, &prepared, min_len);
        let after: f64 = discs
            .iter()
            .map(|d| d.a.position().distance(d.b.position()))
            .sum();
        assert!((after - before).abs() < 1e-9, "{before} → {after}");
        assert!(discs.len() > 3, "the sides are split: {}", discs.len());
        let mesh = &prepared.instances[0];
        let shared = mesh.topology.find_edge(1, 2).unwrap();
        assert!(!splits.contains_key(&(0, shared)), "{splits:?}");
        let diagonal = mesh.topology.find_edge(1, 3).unwrap();
        assert!(splits.contains_key(&(0, diagonal)), "{splits:?}");
        let points: Vec<DVec3> = discs
            .iter()
            .flat_map(|d| [d.a.position(), d.b.position()])
            .collect();
        let to_lines = |p: DVec3| {
            points
                .iter()
                .map(|q| p.distance(*q))
                .fold(f64::INFINITY, f64::min)
        };
        for (&(_, e), ts) in &splits {
            let ends = mesh.topology.edges[e as usize]
                .v
                .map(|w| mesh.weld.positions[w as usize]);
            let mut ts = ts.clone();
            ts.sort_by(f64::total_cmp);
            let cuts: Vec<f64> = std::iter::once(0.0).chain(ts).chain([1.0]).collect();
            for w in cuts.windows(2) {
                let (a, b) = (ends[0].lerp(ends[1], w[0]), ends[0].lerp(ends[1], w[1]));
                let (piece, mid) = (a.distance(b), (a + b) * 0.5);
                assert!(
                    piece <= 2.0 * min_len + 1e-12 || piece <= 2.0 * to_lines(mid) + 1e-12,
                    "edge {e}: piece {piece} at {mid}, {} from the lines",
                    to_lines(mid)
                );
            }
        }
        // Toward the corner near the diagonal the diagonal's pieces are shorter.
        let mut ts = splits[&(0, diagonal)].clone();
        ts.extend([0.0, 1.0]);
        ts.sort_by(f64::total_cmp);
        let gaps: Vec<f64> = ts.windows(2).map(|w| w[1] - w[0]).collect();
        let (shortest, longest) = gaps.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), g| {
            (lo.min(*g), hi.max(*g))
        });
        assert!(longest > 4.0 * shortest, "{ts:?}");
    }
}
