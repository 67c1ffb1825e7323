//! The edge generator/blocker test (the paper's section 4.1, Fig. 6a–b): a line of the
//! family through an edge is blocked by it when the edge's faces lie on both sides of the
//! plane through the edge and the line; otherwise the edge is a generator (a silhouette).

use glam::DVec3;

use super::family::LineFamily;
use super::predicates::{covers_full_turn, Arc};

/// What an edge is to the family's lines through it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeRole {
    /// A silhouette: lines through it graze the surface; it bounds a shadow.
    Generator,
    /// Faces on both sides: lines through it enter the surface.
    Blocker,
    /// The edge is parallel to the lines (within the given ε over its length): its
    /// endpoints' events come from the neighbouring edges. (The swaths are enumerated with
    /// a hundredth of ε, `super::family_boundaries`: a silhouette rim of such edges has no
    /// neighbour to cast its shadow.)
    AlongLines,
}

/// Classifies edge `a`–`b` with the opposite vertices `opposite` of its faces. `eps` (scene
/// units) is the paper's ε: a face whose opposite vertex is within ε of the plane through
/// the edge and the line is edge-on and counts on neither side.
pub fn classify_edge(
    a: DVec3,
    b: DVec3,
    opposite: &[DVec3],
    family: &LineFamily,
    eps: f64,
) -> EdgeRole {
    let edge = b - a;
    let len = edge.length();
    let d = family.dir_at((a + b) * 0.5);
    let normal = edge.cross(d);
    // |e × d| is the edge's extent across the lines: below ε it is parallel to them.
    if len == 0.0 || normal.length() <= eps {
        return EdgeRole::AlongLines;
    }
    if opposite.len() < 2 {
        return EdgeRole::Generator;
    }
    let n = normal.normalize();
    let (mut above, mut below) = (false, false);
    for c in opposite {
        let h = n.dot(*c - a);
        above |= h > eps;
        below |= h < -eps;
    }
    if above && below {
        EdgeRole::Blocker
    } else {
        EdgeRole::Generator
    }
}

/// The silhouette test for enumerating swaths: like [`classify_edge`] (edges along the lines
/// within ε make no swath), but the sides of the faces are their exact sides, up to rounding
/// ([`FOLD_SLACK`], as [`surface_continues`]), not ε-snapped. Snapping a face within ε of the plane onto it
/// (counting it on neither side) makes every edge of a finely tessellated surface near its
/// terminator a silhouette once ε is of the order of the facets, so the swaths — and the
/// output — would grow with ε. With the exact sides the silhouette edges of a closed surface
/// are one loop whatever ε, and ε merges what the swaths cast (ESLs, segments) as it should.
/// The cast's edge test ([`classify_edge`]) keeps the ε snap: there it only decides whether
/// an ESL is blocked, and the paper's rule is never to block a line that should pass.
pub fn classify_silhouette(
    a: DVec3,
    b: DVec3,
    opposite: &[DVec3],
    family: &LineFamily,
    eps: f64,
) -> EdgeRole {
    let edge = b - a;
    let len = edge.length();
    let d = family.dir_at((a + b) * 0.5);
    if len == 0.0 || edge.cross(d).length() <= eps {
        return EdgeRole::AlongLines;
    }
    if opposite.len() < 2 {
        return EdgeRole::Generator;
    }
    // Heights from the edge's midpoint, so that the answer does not depend on which end is
    // `a` (swapping the ends negates the normal and every height exactly).
    let Some(n) = edge.cross(d).try_normalize() else {
        return EdgeRole::AlongLines;
    };
    let m = (a + b) * 0.5;
    let slack = FOLD_SLACK * len;
    let (mut above, mut below) = (false, false);
    for c in opposite {
        let r = *c - m;
        let h = n.dot(r);
        let slack = slack.max(FOLD_SLACK * r.length());
        above |= h > slack;
        below |= h < -slack;
    }
    if above && below {
        EdgeRole::Blocker
    } else {
        EdgeRole::Generator
    }
}

/// Float slack (relative to the lengths involved, not ε) for [`surface_continues`].
pub const FOLD_SLACK: f64 = 1e-9;

/// Whether the surface continues across edge `a`–`b` for lines along `dir`: some opposite
/// vertex of its faces lies strictly on each side of the plane through the edge and the
/// line (beyond rounding, [`FOLD_SLACK`]). Unlike [`classify_edge`] this does not snap faces
/// within ε of the plane onto it, so it stays meaningful for faces smaller than ε (the
/// multi-face grows across such edges).
///
/// Heights are taken from the edge's midpoint, so the answer does not depend on which end is
/// `a` (swapping the ends negates the normal and every height exactly): an edge's ends come
/// in the order of the welded vertices' indices, which differ between a mesh and its soup.
pub fn surface_continues(a: DVec3, b: DVec3, opposite: &[DVec3], dir: DVec3) -> bool {
    let normal = (b - a).cross(dir);
    let Some(n) = normal.try_normalize() else {
        return false;
    };
    let m = (a + b) * 0.5;
    let (mut above, mut below) = (false, false);
    for c in opposite {
        let r = *c - m;
        let h = n.dot(r);
        let slack = FOLD_SLACK * r.length();
        above |= h > slack;
        below |= h < -slack;
    }
    above && below
}

/// What a vertex is to a line through it (the paper's Fig. 6c).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VertexRole {
    /// The projected face wedges leave a gap: the line grazes the surface there.
    Generator,
    /// The wedges close a full turn: the line enters the surface.
    Blocker,
}

/// Float slack (relative to an edge's length, not ε): an edge of the vertex whose projection
/// along the line is shorter than this fraction of it runs along the line, and its faces'
/// wedges have no direction there.
pub const ALONG_SLACK: f64 = 1e-9;

/// The vertex test: projects the faces around vertex `v` — each given by its two other
/// corners `wedges[i]` — onto the plane perpendicular to `dir`; each face is a slice of pie
/// around `v`; if the slices in contact close the whole turn, the vertex is a blocker for
/// lines along `dir` through it, else a generator (a silhouette vertex). Faces edge-on to
/// the line (a corner's edge along it, or a wedge of zero opening) are segments and cover
/// nothing. Arcs in contact are joined within [`super::predicates::ANGLE_SLACK`].
pub fn classify_vertex(v: DVec3, wedges: &[[DVec3; 2]], dir: DVec3) -> VertexRole {
    let Some(d) = dir.try_normalize() else {
        return VertexRole::Generator;
    };
    let (u, w) = super::predicates::perpendicular_frame(d);
    let proj = |x: DVec3| {
        let r = x - v;
        let p = glam::DVec2::new(r.dot(u), r.dot(w));
        (p.length() > ALONG_SLACK * r.length()).then_some(p)
    };
    let arcs: Vec<Arc> = wedges
        .iter()
        .filter_map(|[a, b]| {
            let (pa, pb) = (proj(*a)?, proj(*b)?);
            let arc = Arc::between(pa, pb);
            // A face whose wedge opens a half turn or nothing is edge-on: a segment.
            let c = pa.x * pb.y - pa.y * pb.x;
            (c.abs() > ALONG_SLACK * pa.length() * pb.length()).then_some(arc)
        })
        .collect();
    if covers_full_turn(&arcs) {
        VertexRole::Blocker
    } else {
        VertexRole::Generator
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-6;

    #[test]
    fn flat_interior_edge_blocks_and_fold_is_a_silhouette() {
        let down = LineFamily::Parallel { dir: DVec3::NEG_Y };
        let (a, b) = (DVec3::ZERO, DVec3::X);
        // Ground: faces on either side of the edge, both in y = 0.
        let ground = [DVec3::new(0.5, 0.0, 1.0), DVec3::new(0.5, 0.0, -1.0)];
        assert_eq!(classify_edge(a, b, &ground, &down, EPS), EdgeRole::Blocker);
        // A roof ridge lit from above: its faces fall away to either side, so lines through
        // it enter the roof.
        let ridge = [DVec3::new(0.5, -1.0, 1.0), DVec3::new(0.5, -1.0, -1.0)];
        assert_eq!(classify_edge(a, b, &ridge, &down, EPS), EdgeRole::Blocker);
        // A fold where both faces lie on one side of the vertical plane: silhouette.
        let fold = [DVec3::new(0.5, -1.0, 1.0), DVec3::new(0.5, 1.0, 1.0)];
        assert_eq!(classify_edge(a, b, &fold, &down, EPS), EdgeRole::Generator);
        // Boundary edge of an open sheet.
        assert_eq!(
            classify_edge(a, b, &ground[..1], &down, EPS),
            EdgeRole::Generator
        );
    }

    /// The fan of a vertex at the origin: corners on a ring at heights `h(k)`.
    fn fan(n: usize, h: impl Fn(usize) -> f64) -> Vec<[DVec3; 2]> {
        let ring: Vec<DVec3> = (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                DVec3::new(a.cos(), h(k), a.sin())
            })
            .collect();
        (0..n).map(|k| [ring[k], ring[(k + 1) % n]]).collect()
    }

    #[test]
    fn vertex_wedges_closing_a_full_turn_block() {
        let down = DVec3::NEG_Y;
        // Flat ground and a cone's apex seen along its axis: the pie is whole.
        assert_eq!(
            classify_vertex(DVec3::ZERO, &fan(6, |_| 0.0), down),
            VertexRole::Blocker
        );
        assert_eq!(
            classify_vertex(DVec3::ZERO, &fan(7, |_| -1.0), down),
            VertexRole::Blocker
        );
        // The same apex seen from the side: every face lies below it, the pie is open.
        assert_eq!(
            classify_vertex(DVec3::ZERO, &fan(7, |_| -1.0), DVec3::X),
            VertexRole::Generator
        );
        // A cube's corner seen along the vertical: one face lies flat (a quarter turn), the
        // two sides are edge-on. A silhouette vertex.
        let corner = [
            [DVec3::X, DVec3::Z],
            [DVec3::X, DVec3::NEG_Y],
            [DVec3::Z, DVec3::NEG_Y],
        ];
        assert_eq!(
            classify_vertex(DVec3::ZERO, &corner, down),
            VertexRole::Generator
        );
        // An open fan: the ground's corner vertex (three quarters of a turn).
        let mut open = fan(4, |_| 0.0);
        open.pop();
        assert_eq!(
            classify_vertex(DVec3::ZERO, &open, down),
            VertexRole::Generator
        );
        // Order of the faces and of each face's corners does not matter.
        let mut shuffled: Vec<[DVec3; 2]> = fan(6, |_| 0.0)
            .into_iter()
            .rev()
            .map(|[a, b]| [b, a])
            .collect();
        shuffled.swap(0, 3);
        assert_eq!(
            classify_vertex(DVec3::ZERO, &shuffled, down),
            VertexRole::Blocker
        );
    }

    #[test]
    fn silhouettes_do_not_multiply_with_eps() {
        // An edge of a finely tessellated surface near its terminator, lit from above: one
        // face dips just below the edge's vertical plane (within ε), the other rises well
        // above it. The surface continues across the edge, so lines through it enter the
        // surface: not a silhouette, whatever ε. The ε-snapped cast test counts the first
        // face as edge-on and lets the line pass (the paper's rule: never block a line that
        // should pass), which is right for a cast but would make a swath of every such edge.
        let down = LineFamily::Parallel { dir: DVec3::NEG_Y };
        let (a, b) = (DVec3::ZERO, DVec3::X);
        let band = [DVec3::new(0.5, -1.0, -0.5e-6), DVec3::new(0.5, 1.0, 1.0)];
        for eps in [1e-9, 1e-7, 1e-6, 1e-5, 1e-3] {
            assert_eq!(
                classify_silhouette(a, b, &band, &down, eps),
                EdgeRole::Blocker,
                "ε {eps}"
            );
        }
        assert_eq!(classify_edge(a, b, &band, &down, 1e-6), EdgeRole::Generator);
        assert_eq!(classify_edge(a, b, &band, &down, 1e-7), EdgeRole::Blocker);
        // The true silhouette, the fold, the open sheet's boundary and a face exactly edge-on
        // stay generators; flat ground and the ridge stay blockers; an edge along the light
        // makes no swath.
        let fold = [DVec3::new(0.5, -1.0, 1.0), DVec3::new(0.5, 1.0, 1.0)];
        let ground = [DVec3::new(0.5, 0.0, 1.0), DVec3::new(0.5, 0.0, -1.0)];
        let ridge = [DVec3::new(0.5, -1.0, 1.0), DVec3::new(0.5, -1.0, -1.0)];
        let edge_on = [DVec3::new(0.5, -1.0, 0.0), DVec3::new(0.5, 0.0, 1.0)];
        for eps in [1e-9, 1e-6, 1e-3] {
            let role = |opp: &[DVec3]| classify_silhouette(a, b, opp, &down, eps);
            assert_eq!(role(&fold), EdgeRole::Generator);
            assert_eq!(role(&ground[..1]), EdgeRole::Generator);
            assert_eq!(role(&edge_on), EdgeRole::Generator);
            assert_eq!(role(&ground), EdgeRole::Blocker);
            assert_eq!(role(&ridge), EdgeRole::Blocker);
            assert_eq!(
                classify_silhouette(DVec3::ZERO, DVec3::NEG_Y, &edge_on, &down, eps),
                EdgeRole::AlongLines
            );
        }
    }

    #[test]
    fn edge_on_faces_and_edges_along_the_light() {
        let down = LineFamily::Parallel { dir: DVec3::NEG_Y };
        let (a, b) = (DVec3::ZERO, DVec3::X);
        // One face exactly in the vertical plane (edge-on), the other to one side.
        let faces = [DVec3::new(0.5, -1.0, 0.0), DVec3::new(0.5, 0.0, 1.0)];
        assert_eq!(classify_edge(a, b, &faces, &down, EPS), EdgeRole::Generator);
        let vertical = (DVec3::ZERO, DVec3::new(0.0, -1.0, 0.0));
        assert_eq!(
            classify_edge(vertical.0, vertical.1, &faces, &down, EPS),
            EdgeRole::AlongLines
        );
        // Point light: the same ridge seen from a light beside it is a silhouette.
        let lamp = LineFamily::Point {
            pos: DVec3::new(0.5, 0.0, 5.0),
        };
        let ridge = [DVec3::new(0.5, -1.0, 1.0), DVec3::new(0.5, -1.0, -1.0)];
        assert_eq!(classify_edge(a, b, &ridge, &lamp, EPS), EdgeRole::Generator);
    }

    proptest::proptest! {
        /// The vertex test does not depend on the order of the faces, the order of each
        /// face's corners, the scale or the position of the fan.
        #[test]
        fn vertex_test_is_order_scale_and_offset_free(
            heights in proptest::collection::vec(-1.0..1.0f64, 3..9),
            dir in (-1.0..1.0f64, -1.0..-0.1f64, -1.0..1.0f64),
            open in proptest::bool::ANY,
            scale in proptest::sample::select(vec![1e-3, 1.0, 1e3]),
            offset in proptest::sample::select(vec![0.0, 1e6]),
        ) {
            let n = heights.len();
            let mut wedges = fan(n, |k| heights[k]);
            if open {
                wedges.pop();
            }
            let dir = DVec3::new(dir.0, dir.1, dir.2);
            let base = classify_vertex(DVec3::ZERO, &wedges, dir);
            let o = DVec3::splat(offset);
            let moved: Vec<[DVec3; 2]> = wedges
                .iter()
                .rev()
                .map(|[a, b]| [*b * scale + o, *a * scale + o])
                .collect();
            proptest::prop_assert_eq!(classify_vertex(o, &moved, dir), base);
        }
    }
}
