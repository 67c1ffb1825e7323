//! ε predicates between a line and the scene's elements (the paper's section 4.1, Fig. 4–5).
//!
//! Every predicate takes the paper's ε (`eps`, scene units) by name: a vertex, an edge or a
//! face *interacts* with a line when its distance to the line is at most ε (the line is a
//! fat line of radius ε; vertices are spheres, edges capsules). All distances are measured
//! in the plane perpendicular to the line, in a frame re-based at the foot of the face's
//! first vertex on the line, so the result does not depend on where along the line its
//! origin lies nor on how far the scene is from the world origin (at 1e6 the f64 spacing is
//! ~1e-10, far below any ε); scaling the input and ε together scales every distance alike.

use glam::{DVec2, DVec3};

/// A line `origin + t · dir`, `dir` of unit length; `t` grows away from the light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub origin: DVec3,
    pub dir: DVec3,
}

impl Line {
    /// `None` when `dir` is zero or not finite.
    pub fn new(origin: DVec3, dir: DVec3) -> Option<Line> {
        let dir = dir.try_normalize()?;
        origin.is_finite().then_some(Line { origin, dir })
    }

    /// The line parameter of the foot of `p`.
    pub fn param(&self, p: DVec3) -> f64 {
        (p - self.origin).dot(self.dir)
    }

    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + self.dir * t
    }
}

/// The plane perpendicular to a line, centred on the line near some point: `to_2d` gives a
/// point's offset from the line (its length is the distance to the line) and `depth` its
/// parameter along the line.
#[derive(Debug, Clone, Copy)]
pub struct CrossSection {
    /// A point of the line (the foot of the reference point).
    pub centre: DVec3,
    /// The centre's parameter on the line.
    pub t0: f64,
    pub u: DVec3,
    pub v: DVec3,
    pub dir: DVec3,
}

/// Two unit vectors `u`, `v` with `(u, v, d)` orthonormal for the unit direction `d`: `u`
/// from `d` and the axis of its smallest component (stable under small changes of `d`).
pub fn perpendicular_frame(d: DVec3) -> (DVec3, DVec3) {
    let helper = if d.x.abs() <= d.y.abs() && d.x.abs() <= d.z.abs() {
        DVec3::X
    } else if d.y.abs() <= d.z.abs() {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let u = d.cross(helper).normalize();
    (u, d.cross(u))
}

impl CrossSection {
    /// The cross-section at the foot of `near` on `line`.
    pub fn new(line: &Line, near: DVec3) -> CrossSection {
        let t0 = line.param(near);
        let centre = line.at(t0);
        let (u, v) = perpendicular_frame(line.dir);
        CrossSection {
            centre,
            t0,
            u,
            v,
            dir: line.dir,
        }
    }

    /// Offset of `p` from the line in the cross-section plane.
    pub fn to_2d(&self, p: DVec3) -> DVec2 {
        let r = p - self.centre;
        DVec2::new(r.dot(self.u), r.dot(self.v))
    }

    /// Parameter of `p`'s foot on the line.
    pub fn depth(&self, p: DVec3) -> f64 {
        self.t0 + (p - self.centre).dot(self.dir)
    }
}

/// Distance from `p` to `line` (compare with ε: a fat vertex meets the fat line when ≤ ε).
pub fn vertex_line_distance(p: DVec3, line: &Line) -> f64 {
    CrossSection::new(line, p).to_2d(p).length()
}

/// The closest approach of the 2-D segment `a`–`b` to the origin: (distance, parameter on
/// the segment in [0, 1]).
fn segment_origin_2d(a: DVec2, b: DVec2) -> (f64, f64) {
    let ab = b - a;
    let len2 = ab.length_squared();
    let u = if len2 > 0.0 {
        (-a.dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((a + ab * u).length(), u)
}

/// Distance between the segment `a`–`b` and `line`, with the parameter `u ∈ [0, 1]` of the
/// segment's closest point (the paper's fat edge: it meets the fat line when ≤ ε). The
/// result is symmetric in `a`, `b` (swapping them gives the same distance and `1 − u`).
pub fn edge_line_distance(a: DVec3, b: DVec3, line: &Line) -> (f64, f64) {
    // Re-based at the segment's middle so that both orders round alike.
    let cs = CrossSection::new(line, (a + b) * 0.5);
    segment_origin_2d(cs.to_2d(a), cs.to_2d(b))
}

fn cross2(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Whether the origin lies in the closed 2-D triangle `p` (either winding). For a projected
/// triangle of (near) zero area this is only true on it, which the ε tests around it make
/// irrelevant.
fn contains_origin(p: &[DVec2; 3]) -> bool {
    let s = [cross2(p[0], p[1]), cross2(p[1], p[2]), cross2(p[2], p[0])];
    (s[0] >= 0.0 && s[1] >= 0.0 && s[2] >= 0.0) || (s[0] <= 0.0 && s[1] <= 0.0 && s[2] <= 0.0)
}

/// Distance between the triangle `tri` and `line` (0 when the line pierces it).
pub fn face_line_distance(tri: &[DVec3; 3], line: &Line) -> f64 {
    let cs = CrossSection::new(line, tri[0]);
    let p = tri.map(|x| cs.to_2d(x));
    if contains_origin(&p) {
        return 0.0;
    }
    (0..3)
        .map(|k| segment_origin_2d(p[k], p[(k + 1) % 3]).0)
        .fold(f64::INFINITY, f64::min)
}

/// How a fat line (radius ε) meets a triangle (the paper's Fig. 5). Edge `k` joins corners
/// `k` and `k + 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StabKind {
    /// Farther than ε from the triangle.
    None,
    /// Pierces the interior farther than ε from every edge: the line is blocked.
    Full,
    /// Within ε of edge `k` only (not of its vertices).
    Edge(u8),
    /// Within ε of corner `k`, and of no edge but the two at that corner.
    Vertex(u8),
    /// Within ε of several elements that no single vertex or edge explains: two or more
    /// corners, or two edges away from their shared corner (a face smaller than ε, a sliver).
    Multi,
}

/// A stab and where it happens along the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stab {
    pub kind: StabKind,
    /// Line parameter of the interaction: the pierce point for a full stab, else the foot of
    /// the closest point of the nearest element.
    pub t: f64,
    /// The triangle's distance to the line.
    pub distance: f64,
}

/// Classifies the stab of the fat line of radius `eps` (scene units, the paper's ε) against
/// `tri`. Independent of the corners' rotation only up to the numbering of `k`.
pub fn classify_stab(tri: &[DVec3; 3], line: &Line, eps: f64) -> Stab {
    let cs = CrossSection::new(line, tri[0]);
    let p = tri.map(|x| cs.to_2d(x));
    let depth = tri.map(|x| cs.depth(x));
    let vd = p.map(|x| x.length());
    let ed: [(f64, f64); 3] = [0, 1, 2].map(|k| segment_origin_2d(p[k], p[(k + 1) % 3]));
    let near_v: Vec<usize> = (0..3).filter(|&k| vd[k] <= eps).collect();
    let near_e: Vec<usize> = (0..3).filter(|&k| ed[k].0 <= eps).collect();
    let inside = contains_origin(&p);
    let min_e = (0..3)
        .min_by(|&x, &y| ed[x].0.total_cmp(&ed[y].0))
        .unwrap_or(0);
    let edge_t = |k: usize| depth[k] + (depth[(k + 1) % 3] - depth[k]) * ed[k].1;
    let distance = if inside { 0.0 } else { ed[min_e].0 };
    if near_e.is_empty() {
        if !inside {
            return Stab {
                kind: StabKind::None,
                t: edge_t(min_e),
                distance,
            };
        }
        // Pierce point by barycentric coordinates of the origin in the projected triangle.
        let area = cross2(p[1] - p[0], p[2] - p[0]);
        let w1 = cross2(-p[0], p[2] - p[0]) / area;
        let w2 = cross2(p[1] - p[0], -p[0]) / area;
        let t = depth[0] + (depth[1] - depth[0]) * w1 + (depth[2] - depth[0]) * w2;
        return Stab {
            kind: StabKind::Full,
            t,
            distance,
        };
    }
    let kind = match near_v.as_slice() {
        [] if near_e.len() == 1 => StabKind::Edge(near_e[0] as u8),
        [k] if near_e.iter().all(|&e| e == *k || (e + 1) % 3 == *k) => StabKind::Vertex(*k as u8),
        _ => StabKind::Multi,
    };
    let t = match kind {
        StabKind::Vertex(k) => depth[k as usize],
        StabKind::Edge(k) => edge_t(k as usize),
        _ => edge_t(min_e),
    };
    Stab { kind, t, distance }
}

/// Float slack (not ε) for angles: arcs whose ends are closer than this are in contact. The
/// ends of two face wedges sharing an edge are computed from the same edge vector, so they
/// agree to rounding; this only absorbs the rounding of wrapping angles into [0, 2π).
pub const ANGLE_SLACK: f64 = 1e-12;

const TAU: f64 = std::f64::consts::TAU;

/// An arc of the circle of directions around a line: `start` in [0, 2π), `len` in [0, 2π].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    pub start: f64,
    pub len: f64,
}

impl Arc {
    pub const FULL: Arc = Arc {
        start: 0.0,
        len: TAU,
    };

    fn angle(p: DVec2) -> f64 {
        let a = p.y.atan2(p.x);
        if a < 0.0 {
            a + TAU
        } else {
            a
        }
    }

    /// The shorter arc from direction `a` to direction `b` (2-D, non-zero).
    pub fn between(a: DVec2, b: DVec2) -> Arc {
        let (ta, tb) = (Arc::angle(a), Arc::angle(b));
        let mut d = tb - ta;
        if d > std::f64::consts::PI {
            d -= TAU;
        } else if d < -std::f64::consts::PI {
            d += TAU;
        }
        if d >= 0.0 {
            Arc { start: ta, len: d }
        } else {
            Arc { start: tb, len: -d }
        }
    }
}

/// The directions in which the 2-D triangle `p` lies, seen from the origin (an anchor: the
/// line, or the point of an element nearest to it): the whole turn when the origin is
/// strictly inside; a half turn when it lies on an edge; the wedge at a corner when it is
/// that corner; else the arc spanned by the corners (less than a half turn). `None` for a
/// triangle whose projection is a segment (edge-on: it covers no direction; relative
/// [`PIERCE_SLACK`]).
pub fn subtended_arc(p: &[DVec2; 3]) -> Option<Arc> {
    let area = cross2(p[1] - p[0], p[2] - p[0]);
    let size2 = (p[1] - p[0])
        .length_squared()
        .max((p[2] - p[0]).length_squared())
        .max((p[2] - p[1]).length_squared());
    if !(area.abs() > PIERCE_SLACK * size2) {
        return None;
    }
    let s = [cross2(p[0], p[1]), cross2(p[1], p[2]), cross2(p[2], p[0])];
    if s.iter().all(|x| *x > 0.0) || s.iter().all(|x| *x < 0.0) {
        return Some(Arc::FULL);
    }
    let pts: Vec<DVec2> = p.iter().copied().filter(|x| *x != DVec2::ZERO).collect();
    if pts.len() == 2 {
        return Some(Arc::between(pts[0], pts[1]));
    }
    let mut a = p.map(Arc::angle);
    a.sort_by(f64::total_cmp);
    let gaps = [a[1] - a[0], a[2] - a[1], a[0] + TAU - a[2]];
    let (g, _) = gaps
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |(bi, bg), (i, &x)| {
            if x > bg {
                (i, x)
            } else {
                (bi, bg)
            }
        });
    // The arc starts after the largest gap.
    Some(Arc {
        start: a[(g + 1) % 3],
        len: TAU - gaps[g],
    })
}

/// Whether `arcs` together cover the whole turn, arcs in contact (within [`ANGLE_SLACK`])
/// counting as joined.
pub fn covers_full_turn(arcs: &[Arc]) -> bool {
    let mut pieces: Vec<(f64, f64)> = Vec::with_capacity(arcs.len() * 2);
    for a in arcs {
        if a.len >= TAU - ANGLE_SLACK {
            return true;
        }
        let end = a.start + a.len;
        if end > TAU {
            pieces.push((a.start, TAU));
            pieces.push((0.0, end - TAU));
        } else {
            pieces.push((a.start, end));
        }
    }
    pieces.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    let mut reach = 0.0f64;
    for (s, e) in pieces {
        if s > reach + ANGLE_SLACK {
            return false;
        }
        reach = reach.max(e);
    }
    reach >= TAU - ANGLE_SLACK
}

/// Whether the triangle is edge-on to the line: its projection along it is a segment (area
/// within rounding of its size, [`PIERCE_SLACK`] relative). An edge-on face blocks nothing;
/// a fat line grazing it meets its edges.
pub fn is_edge_on(tri: &[DVec3; 3], line: &Line) -> bool {
    let cs = CrossSection::new(line, tri[0]);
    let p = tri.map(|x| cs.to_2d(x));
    edge_on_2d(&p, tri)
}

fn edge_on_2d(p: &[DVec2; 3], tri: &[DVec3; 3]) -> bool {
    let area = cross2(p[1] - p[0], p[2] - p[0]).abs();
    let size2 = (tri[1] - tri[0])
        .length_squared()
        .max((tri[2] - tri[0]).length_squared())
        .max((tri[2] - tri[1]).length_squared());
    !(area > PIERCE_SLACK * size2)
}

/// Whether the line pierces the triangle (closed), the triangle not being edge-on to it.
pub fn pierces(tri: &[DVec3; 3], line: &Line) -> bool {
    let cs = CrossSection::new(line, tri[0]);
    let p = tri.map(|x| cs.to_2d(x));
    !edge_on_2d(&p, tri) && contains_origin(&p)
}

/// Float slack (relative to a face's squared size) below which a face's projection along a
/// line counts as a segment (the face is edge-on: it cannot be pierced).
pub const PIERCE_SLACK: f64 = 1e-12;

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const EPS: f64 = 0.01;

    fn down(x: f64, z: f64) -> Line {
        Line::new(DVec3::new(x, 10.0, z), DVec3::NEG_Y).unwrap()
    }

    /// A unit right triangle in y = 0: corners (0,0,0), (1,0,0), (0,0,1).
    const TRI: [DVec3; 3] = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, 0.0, 1.0),
    ];

    #[test]
    fn distances_to_a_line() {
        let l = down(0.3, 0.4);
        assert!((vertex_line_distance(DVec3::new(0.3, -5.0, 0.4), &l)).abs() < 1e-12);
        assert!((vertex_line_distance(DVec3::new(0.0, 3.0, 0.0), &l) - 0.5).abs() < 1e-12);
        // Segment along x at z = 0: closest at x = 0.3, distance 0.4.
        let (d, u) = edge_line_distance(DVec3::ZERO, DVec3::X, &l);
        assert!((d - 0.4).abs() < 1e-12 && (u - 0.3).abs() < 1e-12);
        // Past the segment's end: the end vertex is the closest point.
        let (d, u) = edge_line_distance(DVec3::ZERO, DVec3::X, &down(2.0, 0.0));
        assert!((d - 1.0).abs() < 1e-12 && u == 1.0);
        assert_eq!(face_line_distance(&TRI, &l), 0.0);
        let d = face_line_distance(&TRI, &down(1.0, 1.0));
        assert!((d - 0.5f64.sqrt()).abs() < 1e-12);
        // A skew segment: the lines' common perpendicular.
        let (d, _) = edge_line_distance(
            DVec3::new(-1.0, 0.0, 0.25),
            DVec3::new(1.0, 2.0, 0.25),
            &down(0.0, 0.0),
        );
        assert!((d - 0.25).abs() < 1e-12);
    }

    #[test]
    fn arcs_and_full_turns() {
        let p = |x: f64, y: f64| DVec2::new(x, y);
        // Origin inside, on an edge, at a corner, outside; edge-on.
        let tri = [p(-1.0, -1.0), p(2.0, -1.0), p(-1.0, 2.0)];
        assert_eq!(subtended_arc(&tri), Some(Arc::FULL));
        let on_edge = [p(-1.0, 0.0), p(1.0, 0.0), p(0.0, 1.0)];
        let a = subtended_arc(&on_edge).unwrap();
        assert!((a.len - std::f64::consts::PI).abs() < 1e-12 && a.start.abs() < 1e-12);
        let corner = [p(0.0, 0.0), p(1.0, 0.0), p(0.0, 1.0)];
        let a = subtended_arc(&corner).unwrap();
        assert!((a.len - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let outside = [p(1.0, -1.0), p(2.0, 1.0), p(1.0, 1.0)];
        let a = subtended_arc(&outside).unwrap();
        assert!((a.len - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((a.start - (TAU - std::f64::consts::FRAC_PI_4)).abs() < 1e-12);
        assert_eq!(
            subtended_arc(&[p(-1.0, 0.0), p(1.0, 0.0), p(2.0, 0.0)]),
            None
        );
        // Two half turns in contact close the turn; with a gap they do not; arcs wrapping
        // through 0 count on both sides.
        let up = subtended_arc(&on_edge).unwrap();
        let down = subtended_arc(&on_edge.map(|x| -x)).unwrap();
        assert!(covers_full_turn(&[up, down]));
        assert!(!covers_full_turn(&[up]));
        let arc = |s: f64| Arc { start: s, len: 1.7 };
        assert!(covers_full_turn(&[arc(5.5), arc(0.9), arc(2.4), arc(3.9)]));
        assert!(!covers_full_turn(&[arc(5.5), arc(0.9), arc(2.7), arc(3.9)]));
        assert!(covers_full_turn(&[Arc::FULL]));
        assert!(!covers_full_turn(&[]));
    }

    #[test]
    fn five_kinds_of_stab() {
        let kind = |x: f64, z: f64| classify_stab(&TRI, &down(x, z), EPS).kind;
        assert_eq!(kind(0.3, 0.3), StabKind::Full);
        assert_eq!(kind(2.0, 2.0), StabKind::None);
        // Just outside and just inside edge 0 (z = 0), away from its corners.
        assert_eq!(kind(0.5, -0.005), StabKind::Edge(0));
        assert_eq!(kind(0.5, 0.005), StabKind::Edge(0));
        assert_eq!(kind(0.5, 0.5), StabKind::Edge(1));
        assert_eq!(kind(-0.005, 0.5), StabKind::Edge(2));
        assert_eq!(kind(0.004, 0.004), StabKind::Vertex(0));
        assert_eq!(kind(1.005, 0.0), StabKind::Vertex(1));
        assert_eq!(kind(-0.003, 1.002), StabKind::Vertex(2));
        // Outside and closer than ε to a corner from beyond it.
        assert_eq!(kind(-0.007, -0.007), StabKind::Vertex(0));
        // A face smaller than ε: every corner is within ε.
        let small = TRI.map(|p| p * 0.004);
        assert_eq!(
            classify_stab(&small, &down(0.001, 0.001), EPS).kind,
            StabKind::Multi
        );
        // A sliver narrower than ε, crossed away from its corners: two edges, no vertex.
        let sliver = [
            DVec3::ZERO,
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.5, 0.0, 0.01),
        ];
        assert_eq!(
            classify_stab(&sliver, &down(0.5, 0.002), EPS).kind,
            StabKind::Multi
        );
    }

    #[test]
    fn stab_depths_follow_the_line() {
        // A tilted triangle: y = x. The pierce point's depth is 10 − y.
        let tilted = TRI.map(|p| DVec3::new(p.x, p.x, p.z));
        let s = classify_stab(&tilted, &down(0.3, 0.3), EPS);
        assert_eq!(s.kind, StabKind::Full);
        assert!((s.t - (10.0 - 0.3)).abs() < 1e-12);
        let s = classify_stab(&tilted, &down(0.5, -0.005), EPS);
        assert_eq!(s.kind, StabKind::Edge(0));
        assert!((s.t - 9.5).abs() < 1e-12);
    }

    #[test]
    fn edge_on_face_is_never_full() {
        // The face contains the line's direction: it projects to a segment, every edge of
        // which the grazing line is within ε of — a multi stab (no single element explains
        // it), never a full one.
        let wall = [DVec3::ZERO, DVec3::X, DVec3::new(0.0, 1.0, 0.0)];
        assert_eq!(
            classify_stab(&wall, &down(0.5, 0.005), EPS).kind,
            StabKind::Multi
        );
        assert_eq!(
            classify_stab(&wall, &down(0.5, 0.02), EPS).kind,
            StabKind::None
        );
        assert!(!pierces(&wall, &down(0.5, 0.0)));
        assert!(is_edge_on(&wall, &down(0.5, 0.0)) && !is_edge_on(&TRI, &down(0.5, 0.0)));
        assert!(pierces(&TRI, &down(0.0, 0.0)));
    }

    fn classify_transformed(tri: &[DVec3; 3], line: &Line, scale: f64, offset: DVec3) -> Stab {
        let t = |p: DVec3| p * scale + offset;
        let l = Line::new(t(line.origin), line.dir).unwrap();
        classify_stab(&tri.map(t), &l, EPS * scale)
    }

    fn arb_point() -> impl Strategy<Value = DVec3> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    /// Classification far (relative 1e-6) from every ε threshold, so that rounding of the
    /// transformed inputs cannot move it across one.
    fn away_from_thresholds(tri: &[DVec3; 3], line: &Line) -> bool {
        let cs = CrossSection::new(line, tri[0]);
        let p = tri.map(|x| cs.to_2d(x));
        let margin = 1e-6;
        let vd = p.map(|x| x.length());
        let ed = [0, 1, 2].map(|k| segment_origin_2d(p[k], p[(k + 1) % 3]).0);
        let s = [cross2(p[0], p[1]), cross2(p[1], p[2]), cross2(p[2], p[0])];
        vd.iter().chain(&ed).all(|d| (d - EPS).abs() > margin) && s.iter().all(|x| x.abs() > margin)
    }

    proptest! {
        #[test]
        fn classification_is_invariant_under_scale_and_offset(
            a in arb_point(), b in arb_point(), c in arb_point(),
            o in arb_point(), d in arb_point(),
            pull in 0.0..1.0f64,
        ) {
            let tri = [a * 0.05, b * 0.05, c * 0.05];
            // Lines pass near the triangle: origin pulled toward its centroid.
            let centroid = (tri[0] + tri[1] + tri[2]) / 3.0;
            let origin = centroid + (o * 0.03 - centroid) * pull + DVec3::Y;
            let Some(line) = Line::new(origin, d + DVec3::NEG_Y * 1.5) else {
                return Ok(());
            };
            prop_assume!(away_from_thresholds(&tri, &line));
            let base = classify_stab(&tri, &line, EPS);
            for (scale, offset) in [
                (1e-3, DVec3::ZERO),
                (1e3, DVec3::ZERO),
                (1.0, DVec3::splat(1e6)),
                (1e3, DVec3::new(-1e6, 2e6, 1e6)),
            ] {
                let k = classify_transformed(&tri, &line, scale, offset);
                prop_assert_eq!(k.kind, base.kind, "scale {} offset {}", scale, offset);
            }
        }

        #[test]
        fn edge_distance_is_symmetric_and_line_origin_free(
            a in arb_point(), b in arb_point(), o in arb_point(), d in arb_point(),
            shift in -100.0..100.0f64,
        ) {
            let Some(line) = Line::new(o, d) else { return Ok(()); };
            let (d1, u1) = edge_line_distance(a, b, &line);
            let (d2, u2) = edge_line_distance(b, a, &line);
            prop_assert!((d1 - d2).abs() <= 1e-12);
            if (a - b).length() > 1e-6 {
                prop_assert!((u1 + u2 - 1.0).abs() <= 1e-6);
            }
            // Moving the line's origin along it changes nothing.
            let moved = Line::new(line.at(shift), line.dir).unwrap();
            prop_assert!((edge_line_distance(a, b, &moved).0 - d1).abs() <= 1e-9);
            prop_assert!((vertex_line_distance(a, &moved) - vertex_line_distance(a, &line)).abs() <= 1e-9);
        }

        #[test]
        fn face_distance_bounds_the_stab(
            a in arb_point(), b in arb_point(), c in arb_point(),
            o in arb_point(), d in arb_point(),
        ) {
            let tri = [a * 0.05, b * 0.05, c * 0.05];
            let Some(line) = Line::new(o * 0.05, d) else { return Ok(()); };
            let s = classify_stab(&tri, &line, EPS);
            let dist = face_line_distance(&tri, &line);
            prop_assert!((s.distance - dist).abs() <= 1e-12);
            prop_assert_eq!(s.kind == StabKind::None, dist > EPS);
            // A face's distance is at most each of its edges' and vertices'.
            for k in 0..3 {
                prop_assert!(dist <= edge_line_distance(tri[k], tri[(k + 1) % 3], &line).0 + 1e-12);
                prop_assert!(dist <= vertex_line_distance(tri[k], &line) + 1e-12);
            }
            // Rotating the corners renumbers edges and vertices, nothing else.
            let rot = [tri[1], tri[2], tri[0]];
            let r = classify_stab(&rot, &line, EPS).kind;
            let renumber = |k: u8| (k + 2) % 3;
            let expect = match s.kind {
                StabKind::Edge(k) => StabKind::Edge(renumber(k)),
                StabKind::Vertex(k) => StabKind::Vertex(renumber(k)),
                other => other,
            };
            if away_from_thresholds(&tri, &line) {
                prop_assert_eq!(r, expect);
            }
        }
    }
}
