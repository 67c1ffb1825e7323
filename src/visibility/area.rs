//! Area-light events with one generator on the emitter (as in the paper's soft shadows):
//! the EV swaths (an emitter corner and an occluder edge), the VE wedges (an emitter edge
//! and an occluder vertex) and the EEE swaths (an emitter edge and two occluder edges),
//! with the VV, VEE and E4 extremal stabbing lines that cut them.
//!
//! EV: seen from one corner of a polygonal emitter, these are exactly the hard shadow
//! boundaries of a point light at that corner: the same silhouette test, swaths, ESLs and
//! fat-ray validation ([`super::family_boundaries`]) find them, cut by the VV (corner,
//! occluder vertex) and VEE (corner, two occluder edges) lines.
//!
//! VE: for an emitter edge and an occluder vertex beyond the emitter's plane that some line
//! from the edge through it grazes (the vertex test, [`classify_vertex`]), the wedge of
//! those lines beyond the vertex is traced by the same swath machinery with the roles
//! swapped ([`swath::trace_vertex_wedge`]: a pencil through the vertex, parameterised along
//! the emitter edge): the faces crossing the wedge's plane between the edge and the vertex
//! may block, those beyond receive; it is cut by the VV lines through the emitter's corners
//! (its ends), the VEE lines through the vertex and an occluder edge crossing the plane
//! (fat-ray cast from the emitter edge), and where the vertex test changes; each piece is
//! validated by its midline and lands as one segment per receiver face.
//!
//! EEE: for an emitter edge e(t) and two occluder edges E1, E2, the line from e(t) meeting
//! both lines is unique (the planes through e(t) and each edge meet in it); the lines sweep
//! a ruled quadric, whose trace on a receiver face is a conic arc (`trace_eee`). The
//! candidates are every pair with some t where the line meets both within them as
//! silhouettes (`complete_eee_candidates`): for each occluder edge that is a silhouette from
//! part of the emitter edge, the BVH gives the faces in the tetrahedron of that part and the
//! edge (a pair's nearer edge lies in its farther one's), whose edges are tested in closed
//! form; the pairs the VEE lines of the EV swaths and VE wedges name are among them. The t
//! range is cut in closed form where the line passes an end of either edge (VEE lines),
//! where either edge's silhouette status changes (e(t) crosses one of its faces' planes) and
//! at the emitter's corners; inside, the line is sampled on a grid and once between each
//! two consecutive E4 events (the t where it crosses a third edge: a quadratic) of the edges
//! of the faces its lines sweep until they leave the scene's box, those not hidden behind
//! the first face the line meets beyond the farther edge, so no blocker or landing face is
//! stepped over, however far or narrow; it is bisected where its fat-ray validity (both
//! edges met, unoccluded from the emitter) or its landing face changes; pieces end on
//! receiver edges at canonical edge points and on E4 lines (a third, occluder edge) exactly
//! where the family meets that edge; the landing points are joined by chords within ε/2 of
//! the conic.
//!
//! Across such a surface the irradiance of the emitter changes its derivative, so the
//! segments go to the receivers tagged with the area light: the faces are split along them,
//! and the exact per-vertex shading and the refinement of [`crate::shade`] start from a mesh
//! whose edges already follow the penumbra's outline.
//!
//! Disks and soft suns (and polygons of more than [`MAX_EVENT_CORNERS`] corners) are
//! polygons of many sides standing for a smooth outline: most of their corners' events are
//! artefacts of the polygon. What is real is the outline of each penumbra: for an occluder
//! edge, the two planes through it that support the emitter (the outer boundary of the
//! penumbra and the inner one of the umbra), through its extremal corners ([`Outline`]:
//! found per edge in O(1) on a disk's regular polygon by walking from the circle's tangents,
//! by comparing every corner on other polygons; an edge parallel to an emitter edge has
//! both ends). Each corner traces the EV swaths of just the edges it is extremal for, so a
//! disk or soft sun costs about two hard bakes whatever its corner count; a soft sun's
//! corners are directions (parallel families). From [`AreaEvents::Corners`] up.
//!
//! From [`AreaEvents::CornersAndEdges`] up, their VE events too: the cone of lines from the
//! outline through an occluder vertex, whose trace is where the vertex's projection crosses
//! the outline (the rounded corners of a penumbra, where the EV planes of the vertex's edges
//! end). It is real only where the vertex is grazed, and the vertex test changes only where
//! the emitter point crosses a plane through the vertex and two of its faces' corners (a
//! face's plane; on a folded fan, two faces' corners): per vertex the outline is cut where
//! those planes cross it (a plane clear of a disk's circle in O(1)), each arc classified
//! once and each cut edge by [`grazed_from_edge`] ([`cone_grazed_edges`]); the grazed runs
//! are traced as VE wedges in chords of several polygon edges where every skipped corner's
//! line stays within ε/2 of the chord's over the scene ([`cone_chords`]; a soft sun's chords
//! run between points two scene diagonals out toward its directions). With
//! [`AreaEvents::All`], their EEE swaths are traced too ([`outline_eee`]): on the smooth
//! outline they are the lines through it meeting two occluder edges, so each pair is traced
//! on just the polygon edges that reach the region of the emitter's plane whose lines meet
//! both within them, not on every edge. A soft sun's emitter edge is an edge of directions
//! ([`EmitterEdge`]): its line at t is the line of direction −w(t) meeting both edges,
//! started beyond the scene, and its E4 events are the roots of a quadratic in Plücker
//! coordinates ([`Eee::e4_quadratic`]).
//!
//! Not covered: events with no generator on the emitter; the refinement places vertices
//! along them.

use std::cmp::Ordering;

use glam::DVec3;
use rayon::prelude::*;

use super::fatray::{self, Element, FatRay};
use super::predicates::Line;
use super::silhouette::{classify_silhouette, classify_vertex, EdgeRole, VertexRole};
use super::{
    family_boundaries, swath, Discontinuity, FaceRef, LineFamily, SceneFaces, TracePoint,
    VisibilityStats,
};
use crate::accel::Ray;
use crate::geom::{segment_distance, segments_distance, Aabb};
use crate::mesh::NONE;
use crate::scene::{Emitter, Light, LightKind};

/// Which events of area lights are traced (each level adds to the one before).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub enum AreaEvents {
    /// None: the refinement alone places vertices in penumbrae.
    #[default]
    Off,
    /// The EV swaths from the emitters' corners (a disk's, soft sun's or large polygon's:
    /// from the corners where the planes through the edge support it, the outlines).
    Corners,
    /// And the VE wedges of the emitters' edges (emitters of at most
    /// [`MAX_EVENT_CORNERS`] corners; of the others, the cones through occluder vertices
    /// over the outline's grazed arcs).
    CornersAndEdges,
    /// And the EEE swaths (an emitter edge and two occluder edges) ended by E4 lines.
    All,
}

/// Emitters with more corners than this (disks, soft suns, large merged emissive polygons)
/// and distant ones get the EV events of the penumbra and umbra outlines (each edge traced
/// from its extremal corners), the VE cones through occluder vertices, and with
/// [`AreaEvents::All`] the EEE swaths of their edges where the outline's lines meet both
/// edges.
pub const MAX_EVENT_CORNERS: usize = 8;

/// The EV (with [`AreaEvents::CornersAndEdges`] also the VE, with [`AreaEvents::All`] also
/// the EEE) events of every area light with at most [`MAX_EVENT_CORNERS`] corners, the
/// outlines' EV events, VE cones and EEE swaths of the others, tagged with its
/// light index, in a deterministic order (light; EV: corner, occluder, edge; then VE: emitter
/// edge, occluder, vertex, an outline's cones: occluder, vertex, chord; then EEE: emitter
/// edge, edge pair).
pub fn area_boundaries(
    faces: &SceneFaces,
    occluders: &[usize],
    lights: &[Light],
    events: AreaEvents,
    eps: f64,
) -> (Vec<Discontinuity>, VisibilityStats) {
    let mut all = Vec::new();
    let mut stats = VisibilityStats::default();
    if events == AreaEvents::Off {
        return (all, stats);
    }
    for (l, light) in lights.iter().enumerate() {
        light_events(
            faces, occluders, light, l as u32, eps, events, &mut all, &mut stats,
        );
    }
    (all, stats)
}

/// The events of one light (`light`, tagged `l`): the EV swaths from its corners, then, as
/// `events` asks, the VE wedges and the EEE swaths of its edges. Distant emitters and emitters
/// with more than [`MAX_EVENT_CORNERS`] corners: the outlines ([`outline_events`]) and, as
/// `events` asks, the cones through occluder vertices ([`outline_cones`]) and the EEE swaths
/// ([`outline_eee`]).
#[allow(clippy::too_many_arguments)]
fn light_events(
    faces: &SceneFaces,
    occluders: &[usize],
    light: &Light,
    l: u32,
    eps: f64,
    events: AreaEvents,
    all: &mut Vec<Discontinuity>,
    stats: &mut VisibilityStats,
) {
    let (wedges, eee) = (
        events >= AreaEvents::CornersAndEdges,
        events >= AreaEvents::All,
    );
    let Some(e) = Emitter::of(light, eps) else {
        return;
    };
    let plane_offset = e.direction.dot(e.origin);
    // The emitter lights one side of its plane: an edge with no end beyond it by more than
    // ε casts no event (this drops the emitter's own mesh, which lies in it); a vertex
    // casts none unless it is beyond it. A distant emitter lights everything.
    let beyond = |p: DVec3| e.distant || e.direction.dot(p) - plane_offset > eps;
    let casts = |a: DVec3, b: DVec3| beyond(a) || beyond(b);
    if e.distant || e.polygon.len() > MAX_EVENT_CORNERS {
        // A disk, a soft sun or a large polygon: the penumbra and umbra outlines, their
        // cones through occluder vertices and their EEE swaths.
        let regular = matches!(
            light.kind,
            LightKind::Disk { .. } | LightKind::SoftSun { .. }
        );
        let outline = Outline::new(&e, regular);
        outline_events(faces, occluders, &outline, &casts, l, eps, all, stats);
        if wedges {
            outline_cones(faces, occluders, &outline, &beyond, l, eps, all, stats);
        }
        outline_eee(faces, occluders, &e, events, &casts, l, eps, all, stats);
        return;
    }
    let corners = e.corners();
    let n = corners.len();
    // The VEE lines the EV swaths and VE wedges find, per emitter edge (k: corners k, k+1):
    // the candidates of the EEE swaths.
    let mut vee: Vec<(usize, [Element; 2])> = Vec::new();
    for (k, &corner) in corners.iter().enumerate() {
        stats.emitter_corners += 1;
        let family = LineFamily::Point { pos: corner };
        let mut found = Vec::new();
        let sink = eee.then_some(&mut found);
        family_boundaries(
            faces, occluders, &family, &casts, None, l, eps, all, stats, sink,
        );
        // Corner k ends emitter edges k − 1 and k.
        for pair in found {
            vee.push(((k + n - 1) % n, pair));
            vee.push((k, pair));
        }
    }
    if !wedges {
        return;
    }
    for k in 0..n {
        let edge = (corners[k], corners[(k + 1) % n]);
        stats.emitter_edges += 1;
        let mut found = Vec::new();
        vertex_wedges(
            faces, occluders, edge, &beyond, l, eps, all, stats, &mut found,
        );
        vee.extend(found.into_iter().map(|pair| (k, pair)));
    }
    if !eee {
        return;
    }
    let edges = EmitterEdge::around(&EmitterPoint::corners(&e));
    let candidates = all_eee_candidates(faces, occluders, &edges, e.direction, &casts, &vee, eps);
    let candidates: Vec<(EmitterEdge, Element, Element)> = candidates
        .into_iter()
        .map(|(k, a, b)| (edges[k], a, b))
        .collect();
    let grid = EEE_SAMPLES;
    trace_eee_candidates(faces, e.direction, &candidates, grid, l, eps, all, stats);
}

/// Traces the EEE swaths `candidates` (emitter edge, E1, E2; lit side `away`) of light `l`
/// in parallel (each window from `grid` + 1 samples), appending the segments and counters
/// in the candidates' order.
#[allow(clippy::too_many_arguments)]
fn trace_eee_candidates(
    faces: &SceneFaces,
    away: DVec3,
    candidates: &[(EmitterEdge, Element, Element)],
    grid: usize,
    l: u32,
    eps: f64,
    all: &mut Vec<Discontinuity>,
    stats: &mut VisibilityStats,
) {
    let (found, found_stats) = candidates
        .par_iter()
        .map(|&(edge, e1, e2)| {
            let mut st = VisibilityStats::default();
            let mut out = Vec::new();
            let natives = [e1, e2];
            trace_eee(faces, edge, away, natives, grid, l, eps, &mut st, &mut out);
            (out, st)
        })
        .reduce(
            || (Vec::new(), VisibilityStats::default()),
            |(mut a, mut sa), (b, sb)| {
                a.extend(b);
                sa += sb;
                (a, sa)
            },
        );
    all.extend(found);
    *stats += found_stats;
}

/// With [`AreaEvents::All`], the EEE swaths of an emitter with many corners (a disk, a soft
/// sun, a large polygon), whose edges stand for a smooth outline: there the events are the
/// lines through the outline (a soft sun's: along its directions) that meet two occluder
/// edges, traced on the chords [`outline_eee_candidates`] gives, as a polygon's
/// ([`trace_eee_candidates`]), in the order (chord, E1, E2).
#[allow(clippy::too_many_arguments)]
fn outline_eee(
    faces: &SceneFaces,
    occluders: &[usize],
    e: &Emitter,
    events: AreaEvents,
    casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
    l: u32,
    eps: f64,
    all: &mut Vec<Discontinuity>,
    stats: &mut VisibilityStats,
) {
    if events < AreaEvents::All || e.polygon.len() < 3 {
        return;
    }
    let corners = EmitterPoint::corners(e);
    let candidates: Vec<(EmitterEdge, Element, Element)> =
        outline_eee_candidates(faces, occluders, e, casts, eps)
            .into_iter()
            .map(|(chord, a, b)| (chord_of(&corners, chord), a, b))
            .collect();
    let grid = OUTLINE_EEE_SAMPLES;
    trace_eee_candidates(faces, e.direction, &candidates, grid, l, eps, all, stats);
}

/// The emitter edge of the chord from corner `from` to corner `to` of `corners`.
fn chord_of(corners: &[EmitterPoint], [from, to]: [usize; 2]) -> EmitterEdge {
    EmitterEdge {
        a: corners[from].p,
        b: corners[to].p,
        distant: corners[from].distant,
    }
}

/// The EEE candidates of an emitter with many corners (`e`): the pairs
/// [`outline_eee_pairs`] gives, each on just the outline's edges that reach the region of
/// the emitter's plane from which the line meeting both meets them within them
/// ([`outline_eee_edges`]), not on every edge, those runs of edges traced on chords as long
/// as the lines stay within ε/2 ([`eee_chords`]: a swath over a polygon finer than ε costs
/// one trace, not one per edge), each chord kept if it has a window ([`Eee::windows`]).
/// (chord [from, to], E1, E2), sorted.
fn outline_eee_candidates(
    faces: &SceneFaces,
    occluders: &[usize],
    e: &Emitter,
    casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
    eps: f64,
) -> Vec<([usize; 2], Element, Element)> {
    let corners = EmitterPoint::corners(e);
    let pairs = outline_eee_pairs(faces, occluders, &bounding_rectangle(e), casts, eps);
    let mut candidates: Vec<([usize; 2], Element, Element)> = pairs
        .par_iter()
        .flat_map_iter(|&(a, b)| {
            let ends = [a, b].map(|x| edge_ends(faces, x));
            let mut marked = vec![false; corners.len()];
            for k in outline_eee_edges(&corners, ends, e.direction, eps) {
                marked[k] = true;
            }
            let corners = &corners;
            eee_chords(corners, &marked, ends, e.direction, faces.diagonal, eps)
                .into_iter()
                .filter(move |&chord| {
                    Eee::new(faces, chord_of(corners, chord), e.direction, [a, b], eps)
                        .is_some_and(|s| !s.windows().is_empty())
                })
                .map(move |chord| (chord, a, b))
        })
        .collect();
    candidates.sort_unstable();
    candidates
}

/// The chords (corner `[from, to]`, counter-clockwise) on which the EEE swath of occluder
/// edges `edges` is traced over the `marked` edges of the outline `corners` (lit side
/// `away`): each run cut into chords ([`chords_of_runs`]) as long as every corner a chord
/// skips has its line meeting both edges within ε/2 of the line from the chord's point
/// nearest it, where the lines leave the scene (`diagonal` beyond the farther edge: the
/// lines pass through both edges, so they part most there).
fn eee_chords(
    corners: &[EmitterPoint],
    marked: &[bool],
    edges: [[DVec3; 2]; 2],
    away: DVec3,
    diagonal: f64,
    eps: f64,
) -> Vec<[usize; 2]> {
    let n = corners.len();
    let reach = DISTANT_CORNER_REACH * diagonal;
    let line = |x: EmitterPoint| x.line_meeting(&edges, away, reach);
    let fits = |from: usize, len: usize| {
        let chord = chord_of(corners, [from % n, (from + len) % n]);
        let ab = chord.b - chord.a;
        (1..len).all(|j| {
            let p = corners[(from + j) % n];
            let t = ((p.p - chord.a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            let (Some((xp, dp)), Some((xq, dq))) = (line(p), line(chord.at(t))) else {
                return false;
            };
            let far = edges
                .iter()
                .filter_map(|&edge| closest_on_lines(xp, dp, edge).map(|(lambda, _)| lambda))
                .fold(0.0f64, f64::max);
            let end = xp + dp * (far + diagonal);
            (end - xq).cross(dq).length() <= 0.5 * eps
        })
    };
    chords_of_runs(marked, fits)
}

/// The ends of occluder edge `x` (an [`Element::Edge`]; a vertex's position twice).
fn edge_ends(faces: &SceneFaces, x: Element) -> [DVec3; 2] {
    match x {
        Element::Edge { instance, edge } => {
            let mesh = &faces.prepared.instances[instance as usize];
            mesh.topology.edges[edge as usize]
                .v
                .map(|w| mesh.weld.positions[w as usize])
        }
        Element::Vertex { instance, vertex } => {
            [faces.prepared.instances[instance as usize].weld.positions[vertex as usize]; 2]
        }
    }
}

/// The rectangle of emitter `e`'s plane that bounds its polygon (in its own axes; a distant
/// one's: of directions).
fn bounding_rectangle(e: &Emitter) -> [EmitterPoint; 4] {
    let (mut lo, mut hi) = (glam::DVec2::splat(f64::MAX), glam::DVec2::splat(f64::MIN));
    for p in &e.polygon {
        (lo, hi) = (lo.min(*p), hi.max(*p));
    }
    [(lo.x, lo.y), (hi.x, lo.y), (hi.x, hi.y), (lo.x, hi.y)]
        .map(|(x, y)| EmitterPoint::of(e, glam::DVec2::new(x, y)))
}

/// Every pair of casting occluder edges (E1 < E2, sharing no vertex) that may have an EEE
/// swath from some point of the emitter's bounding rectangle `rect`: both silhouettes from
/// some point of it (the status changes only across an edge's faces' planes: constant over
/// the rectangle unless one crosses it, else decided at a corner), the nearer inside the
/// hull of the rectangle and the farther (it lies on a segment from the emitter to it; a
/// distant one's: of the farther and its moves beyond the scene toward the corners).
/// Sorted, deduplicated.
fn outline_eee_pairs(
    faces: &SceneFaces,
    occluders: &[usize],
    rect: &[EmitterPoint; 4],
    casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
    eps: f64,
) -> Vec<(Element, Element)> {
    let silhouette_somewhere = |[p, q]: [DVec3; 2], opposite: &[DVec3]| {
        let crossed = opposite.iter().any(|&o| {
            let n = (q - p).cross(o - p);
            let side = rect.map(|x| x.side(n, p));
            side.iter().any(|&v| v >= 0.0) && side.iter().any(|&v| v <= 0.0)
        });
        crossed
            || rect.iter().any(|&x| {
                classify_silhouette(p, q, opposite, &x.family(), eps) == EdgeRole::Generator
            })
    };
    let capable = capable_edges(faces, occluders, casts, |ends, opposite| {
        silhouette_somewhere(ends, opposite).then_some(())
    });
    let shaft = |ends: [DVec3; 2], _: &()| {
        let mut pts = Vec::with_capacity(10);
        for x in rect {
            x.shaft_points(&ends, faces.diagonal, &mut pts);
        }
        pts.extend(ends);
        pts
    };
    shaft_pairs(faces, &capable, shaft, |_, _, _| true, eps)
}

/// The casting occluder edges (`casts`) with what `capable` finds of them (from their ends
/// and their faces' third corners; None: not capable), sorted by element, deduplicated.
fn capable_edges<D: Send>(
    faces: &SceneFaces,
    occluders: &[usize],
    casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
    capable: impl Fn([DVec3; 2], &[DVec3]) -> Option<D> + Sync,
) -> Vec<(Element, [DVec3; 2], D)> {
    let mut out: Vec<(Element, [DVec3; 2], D)> = Vec::new();
    for &i in occluders {
        let mesh = &faces.prepared.instances[i];
        let found: Vec<_> = (0..mesh.topology.edges.len() as u32)
            .into_par_iter()
            .filter_map(|e| {
                let (ends, opposite) = mesh.edge_and_opposite_corners(e);
                if !casts(ends[0], ends[1]) {
                    return None;
                }
                let element = Element::Edge {
                    instance: i as u32,
                    edge: e,
                };
                Some((element, ends, capable(ends, &opposite)?))
            })
            .collect();
        out.extend(found);
    }
    out.sort_by_key(|c| c.0);
    out.dedup_by_key(|c| c.0);
    out
}

/// Every pair (E1 < E2, sharing no vertex) of the `capable` edges (sorted by element) whose
/// nearer edge lies in the farther's shaft: for each edge, the BVH gives the occluder faces
/// meeting the hull of `shaft(its ends, its data)`, and their capable edges are paired with
/// it where `keep(its data, theirs, [E1, E2])`. Sorted, deduplicated.
fn shaft_pairs<D: Sync>(
    faces: &SceneFaces,
    capable: &[(Element, [DVec3; 2], D)],
    shaft: impl Fn([DVec3; 2], &D) -> Vec<DVec3> + Sync,
    keep: impl Fn(&D, &D, [Element; 2]) -> bool + Sync,
    eps: f64,
) -> Vec<(Element, Element)> {
    let ends_of = |e: Element| match e {
        Element::Edge { instance, edge } => {
            faces.prepared.instances[instance as usize].topology.edges[edge as usize].v
        }
        Element::Vertex { .. } => [NONE; 2],
    };
    let mut out: Vec<(Element, Element)> = capable
        .par_iter()
        .flat_map_iter(|(e1, ends, d1)| {
            let e1 = *e1;
            let hull = Hull::of(&shaft(*ends, d1), eps);
            let mut near: Vec<Element> = Vec::new();
            faces.bvh.query_where(
                |bx| hull.overlaps(bx),
                |g| {
                    if !faces.is_occluder[g as usize] {
                        return;
                    }
                    let r = faces.faces[g as usize];
                    let topo = &faces.prepared.instances[r.instance as usize].topology;
                    near.extend(
                        topo.face_edges[r.face as usize]
                            .iter()
                            .filter(|&&edge| edge != NONE)
                            .map(|&edge| Element::Edge {
                                instance: r.instance,
                                edge,
                            }),
                    );
                },
            );
            near.sort_unstable();
            near.dedup();
            let (ends_of, keep) = (&ends_of, &keep);
            near.into_iter().filter_map(move |e2| {
                let j = capable.binary_search_by_key(&e2, |c| c.0).ok()?;
                let (Element::Edge { instance: i1, .. }, Element::Edge { instance: i2, .. }) =
                    (e1, e2)
                else {
                    return None;
                };
                let (v1, v2) = (ends_of(e1), ends_of(e2));
                // Edges through one vertex: their lines all pass through it (a VE wedge).
                if e2 == e1 || (i1 == i2 && v1.iter().any(|v| v2.contains(v))) {
                    return None;
                }
                let natives = [e1.min(e2), e1.max(e2)];
                keep(d1, &capable[j].2, natives).then_some((natives[0], natives[1]))
            })
        })
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// The edges of the convex outline `corners` (edge k: corners k, k + 1; lit side `away`)
/// that reach the region of its plane from which the line meeting the lines of `edges`
/// meets both within them: those with an end inside, or crossed by the region's boundary
/// (the planes through an end of one edge and the other edge, where the line passes that
/// end). Sorted.
fn outline_eee_edges(
    corners: &[EmitterPoint],
    edges: [[DVec3; 2]; 2],
    away: DVec3,
    eps: f64,
) -> Vec<usize> {
    let inside = |x: EmitterPoint| -> bool {
        // No single line (the planes coincide): kept, the windows decide.
        let Some((x, dir)) = x.line_meeting(&edges, away, 1.0) else {
            return true;
        };
        edges.iter().all(|&e| {
            let slack = eps / (e[1] - e[0]).length();
            closest_on_lines(x, dir, e).is_none_or(|(_, u)| u >= -slack && u <= 1.0 + slack)
        })
    };
    let mut planes: Vec<(DVec3, DVec3)> = Vec::with_capacity(4);
    for i in 0..2 {
        let [a, b] = edges[1 - i];
        for v in edges[i] {
            planes.push(((a - v).cross(b - v), v));
        }
    }
    let n = corners.len();
    let ins: Vec<bool> = corners.iter().map(|&x| inside(x)).collect();
    (0..n)
        .filter(|&k| {
            let (x0, x1) = (corners[k], corners[(k + 1) % n]);
            ins[k]
                || ins[(k + 1) % n]
                || planes
                    .iter()
                    .any(|&(m, v)| x0.side(m, v) * x1.side(m, v) <= 0.0)
        })
        .collect()
}

/// Sine of the angle between two planes through an occluder edge under which two corners of
/// an emitter span one supporting plane (the edge parallel to an emitter edge): both are
/// extremal.
const TIE_SINE: f64 = 1e-9;

/// The corners of an emitter with many corners (a disk, a soft sun, a large polygon) as seen
/// from the lines of occluder edges: which corners the planes through a line that support
/// the emitter (every corner on one side) pass through.
struct Outline {
    /// A finite emitter's world corners, or a distant one's directions toward its corners.
    at: Vec<DVec3>,
    distant: bool,
    /// A regular polygon (corner k at angle 2πk/n in the emitter's frame, convex): its
    /// circumradius, for a first guess walked to the extremal corners; `None`: any polygon,
    /// every corner is compared.
    radius: Option<f64>,
    origin: DVec3,
    ex: DVec3,
    ey: DVec3,
    direction: DVec3,
}

impl Outline {
    fn new(e: &Emitter, regular: bool) -> Outline {
        Outline {
            at: EmitterPoint::corners(e).into_iter().map(|c| c.p).collect(),
            distant: e.distant,
            radius: regular.then(|| e.polygon[0].length()),
            origin: e.origin,
            ex: e.ex,
            ey: e.ey,
            direction: e.direction,
        }
    }

    /// The line family of corner `k`: a point light there, or for a distant emitter the
    /// parallel lines arriving from that corner of its disk of directions.
    fn family(&self, k: usize) -> LineFamily {
        if self.distant {
            LineFamily::Parallel {
                dir: -self.at[k].normalize(),
            }
        } else {
            LineFamily::Point { pos: self.at[k] }
        }
    }

    /// The corners (ascending, without repeats) whose plane through the line a + s d (`d`
    /// unit) has every corner on one side, two but for ties; none when no plane through
    /// the line supports the emitter (it meets the emitter, or lies in its plane).
    fn extremal(&self, a: DVec3, d: DVec3, out: &mut Vec<u32>) {
        let n = self.at.len();
        let w: &dyn Fn(usize) -> DVec3 = if self.distant {
            &|k| self.at[k]
        } else {
            &|k| self.at[k] - a
        };
        // > 0: corner j's plane is counter-clockwise about d of corner k's.
        let side = |k: usize, j: usize| d.dot(w(k).cross(w(j)));
        let tie = |k: usize, j: usize| TIE_SINE * d.cross(w(k)).length() * d.cross(w(j)).length();
        let (lo, hi) = match self.radius {
            Some(r) => {
                let [g_lo, g_hi] = self.guesses(a, d, r);
                // Convex: the planes' angle is unimodal around the polygon, so walking to a
                // neighbour further round ends at the extremal corner; it never ends when
                // the line meets the emitter (n steps).
                let walk = |mut k: usize, sign: f64| -> Option<usize> {
                    for _ in 0..=n {
                        let (next, prev) = ((k + 1) % n, (k + n - 1) % n);
                        if sign * side(k, next) > 0.0 {
                            k = next;
                        } else if sign * side(k, prev) > 0.0 {
                            k = prev;
                        } else {
                            return Some(k);
                        }
                    }
                    None
                };
                let (Some(lo), Some(hi)) = (walk(g_lo, -1.0), walk(g_hi, 1.0)) else {
                    return;
                };
                (lo, hi)
            }
            None => {
                let (mut lo, mut hi) = (0, 0);
                for j in 1..n {
                    if side(hi, j) > 0.0 {
                        hi = j;
                    }
                    if side(lo, j) < 0.0 {
                        lo = j;
                    }
                }
                // The scan orders the corners only if they span less than a half-turn.
                if (0..n).any(|j| side(hi, j) > tie(hi, j) || side(lo, j) < -tie(lo, j)) {
                    return;
                }
                (lo, hi)
            }
        };
        if !(side(lo, hi) > tie(lo, hi)) {
            return;
        }
        let from = out.len();
        for k in [lo, hi] {
            out.push(k as u32);
            let tied: Vec<usize> = match self.radius {
                Some(_) => vec![(k + 1) % n, (k + n - 1) % n],
                None => (0..n).collect(),
            };
            for j in tied {
                if j != k && side(k, j).abs() <= tie(k, j) {
                    out.push(j as u32);
                }
            }
        }
        let mut found = out.split_off(from);
        found.sort_unstable();
        found.dedup();
        out.extend(found);
    }

    /// First guesses of the lower and upper extremal corners of a regular polygon of
    /// circumradius `r`: the tangents of its circle from where the line a + s d meets the
    /// emitter's plane (a distant emitter: the plane at unit distance, the line's direction
    /// there), in the emitter's frame.
    fn guesses(&self, a: DVec3, d: DVec3, r: f64) -> [usize; 2] {
        let n = self.at.len();
        let den = d.dot(self.direction);
        let x = if self.distant {
            -d / den
        } else {
            a + d * ((self.origin - a).dot(self.direction) / den) - self.origin
        };
        let x = glam::DVec2::new(x.dot(self.ex), x.dot(self.ey));
        let angles = if x.is_finite() && x.length() < 1e12 * r {
            let (phi, delta) = (x.y.atan2(x.x), (r / x.length()).min(1.0).acos());
            [phi - delta, phi + delta]
        } else {
            // Parallel to the plane: the lines meet it at infinity along d.
            let along = glam::DVec2::new(d.dot(self.ex), d.dot(self.ey));
            let phi = along.y.atan2(along.x);
            [
                phi - 0.5 * std::f64::consts::PI,
                phi + 0.5 * std::f64::consts::PI,
            ]
        };
        angles.map(|t| {
            let k = (t / std::f64::consts::TAU * n as f64).round();
            if k.is_finite() {
                (k as i64).rem_euclid(n as i64) as usize
            } else {
                0
            }
        })
    }
}

/// The EV events of an emitter with many corners (`outline`: a disk, a soft sun, a large
/// polygon): for each occluder edge that `casts`, the swaths from its extremal corners only
/// ([`Outline::extremal`]), the outlines of the penumbra and the umbra; the corners
/// between stand for a smooth outline and cast none. Each
/// corner traces its own edges ([`family_boundaries`]), the corners in parallel; appended
/// in (corner, occluder, edge) order.
#[allow(clippy::too_many_arguments)]
fn outline_events(
    faces: &SceneFaces,
    occluders: &[usize],
    outline: &Outline,
    casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
    light: u32,
    eps: f64,
    all: &mut Vec<Discontinuity>,
    stats: &mut VisibilityStats,
) {
    let n = outline.at.len();
    // Per occluder, its edges bucketed by extremal corner: edge ids, corner k's from
    // starts[k] to starts[k + 1].
    let buckets: Vec<(Vec<u32>, Vec<usize>)> = occluders
        .iter()
        .map(|&i| {
            let mesh = &faces.prepared.instances[i];
            let mut pairs: Vec<(u32, u32)> = (0..mesh.topology.edges.len())
                .into_par_iter()
                .fold(Vec::new, |mut pairs, edge| {
                    let [a, b] = mesh.topology.edges[edge]
                        .v
                        .map(|v| mesh.weld.positions[v as usize]);
                    let Some(d) = (b - a).try_normalize() else {
                        return pairs;
                    };
                    if !casts(a, b) {
                        return pairs;
                    }
                    let mut corners = Vec::new();
                    outline.extremal(a, d, &mut corners);
                    pairs.extend(corners.into_iter().map(|k| (k, edge as u32)));
                    pairs
                })
                .reduce(Vec::new, |mut x, y| {
                    x.extend(y);
                    x
                });
            pairs.par_sort_unstable();
            let mut starts = vec![0; n + 1];
            for &(k, _) in &pairs {
                starts[k as usize + 1] += 1;
            }
            for k in 0..n {
                starts[k + 1] += starts[k];
            }
            (pairs.into_iter().map(|(_, edge)| edge).collect(), starts)
        })
        .collect();
    let per_corner: Vec<(Vec<Discontinuity>, VisibilityStats)> = (0..n)
        .into_par_iter()
        .map(|k| {
            let lists: Vec<&[u32]> = buckets
                .iter()
                .map(|(edges, starts)| &edges[starts[k]..starts[k + 1]])
                .collect();
            let (mut out, mut st) = (Vec::new(), VisibilityStats::default());
            if lists.iter().any(|l| !l.is_empty()) {
                st.emitter_corners += 1;
                family_boundaries(
                    faces,
                    occluders,
                    &outline.family(k),
                    casts,
                    Some(&lists),
                    light,
                    eps,
                    &mut out,
                    &mut st,
                    None,
                );
            }
            (out, st)
        })
        .collect();
    for (out, st) in per_corner {
        all.extend(out);
        *stats += st;
    }
}

/// A distant emitter's corners, for the VE wedges through an occluder vertex, stand this many
/// scene diagonals from it toward each direction (as a parallel family's fat rays start,
/// [`FatRay::from_light`]): beyond the scene, so every occluder between the sun and the
/// vertex lies between the wedge's emitter edge and the vertex.
const DISTANT_CORNER_REACH: f64 = 2.0;

impl Outline {
    /// The offset from `v` toward corner `k`: to a finite emitter's corner, or a distant
    /// one's direction there.
    fn toward(&self, k: usize, v: DVec3) -> DVec3 {
        if self.distant {
            self.at[k]
        } else {
            self.at[k] - v
        }
    }

    /// Corner `k` as the lines through `v` leave it: a finite emitter's corner, or a point
    /// beyond the scene (`reach`: its diagonal) toward a distant one's direction.
    fn corner_for(&self, k: usize, v: DVec3, reach: f64) -> DVec3 {
        if self.distant {
            v + self.at[k] * (DISTANT_CORNER_REACH * reach)
        } else {
            self.at[k]
        }
    }

    /// Whether the plane through `v` of unit normal `m` has corners strictly on both sides,
    /// or one on it (to rounding). A regular polygon is inscribed in its circle, so a plane
    /// clear of the circle is clear of it: decided in O(1).
    fn plane_cuts(&self, v: DVec3, m: DVec3) -> bool {
        if let Some(r) = self.radius {
            let centre = if self.distant {
                -self.direction
            } else {
                self.origin - v
            };
            let extent = r * m.dot(self.ex).hypot(m.dot(self.ey));
            if m.dot(centre).abs() > extent + PLANE_SLACK * (centre.length() + r) {
                return false;
            }
        }
        let (mut above, mut below) = (false, false);
        for k in 0..self.at.len() {
            match corner_side(m, self.toward(k, v)) {
                1 => above = true,
                -1 => below = true,
                _ => return true,
            }
        }
        above && below
    }
}

/// Float slack (relative to the distances involved, not ε) under which a corner lies on a
/// plane through an occluder vertex.
const PLANE_SLACK: f64 = 1e-12;

/// The side of the plane through the vertex of unit normal `m` that the offset `w` points
/// to: 1, −1, or 0 within [`PLANE_SLACK`].
fn corner_side(m: DVec3, w: DVec3) -> i8 {
    let h = m.dot(w);
    if h.abs() <= PLANE_SLACK * w.length() {
        0
    } else if h > 0.0 {
        1
    } else {
        -1
    }
}

/// Which edges of the outline (edge k: corners k, k + 1) some line through occluder vertex
/// `v` (its faces' `wedges`) from a point of them grazes the surface at `v` (the vertex
/// test): `None` when none does. The test changes only where the emitter point crosses the
/// plane of one of `v`'s faces, or on a folded fan the plane through `v` and two of its
/// faces' corners, so the outline is cut at the edges such a plane crosses (a plane meets
/// a convex outline at two edges at most), each arc between them is classified once (at its
/// middle) and each cut edge by [`grazed_from_edge`]. A vertex none of whose planes crosses
/// the emitter (most, for a small one) costs one vertex test.
fn cone_grazed_edges(
    outline: &Outline,
    v: DVec3,
    wedges: &[[DVec3; 2]],
    reach: f64,
    eps: f64,
) -> Option<Vec<bool>> {
    let n = outline.at.len();
    let grazed_at = |w: DVec3| classify_vertex(v, wedges, -w) == VertexRole::Generator;
    // The test projects the faces' wedges along the line: it changes where a wedge flips
    // (the line crosses its face's plane) or where the ends of two wedges pass each other
    // (a folded fan, a saddle: the line crosses the plane through two faces' corners).
    let mut ring: Vec<DVec3> = wedges.iter().flatten().copied().collect();
    ring.sort_by(|x, y| {
        [x.x, x.y, x.z]
            .partial_cmp(&[y.x, y.y, y.z])
            .unwrap_or(Ordering::Equal)
    });
    ring.dedup();
    let planes: Vec<DVec3> = (0..ring.len())
        .flat_map(|i| (i + 1..ring.len()).map(move |j| (i, j)))
        .filter_map(|(i, j)| (ring[i] - v).cross(ring[j] - v).try_normalize())
        .filter(|&m| outline.plane_cuts(v, m))
        .collect();
    if planes.is_empty() {
        return grazed_at(outline.toward(0, v)).then(|| vec![true; n]);
    }
    let sides: Vec<Vec<i8>> = (0..n)
        .map(|k| {
            let w = outline.toward(k, v);
            planes.iter().map(|&m| corner_side(m, w)).collect()
        })
        .collect();
    let cut: Vec<bool> = (0..n)
        .map(|k| {
            let (x, y) = (&sides[k], &sides[(k + 1) % n]);
            x.iter().zip(y).any(|(&p, &q)| p != q || p == 0)
        })
        .collect();
    let Some(first_cut) = cut.iter().position(|&c| c) else {
        return grazed_at(outline.toward(0, v)).then(|| vec![true; n]);
    };
    let mut grazed = vec![false; n];
    // Walk once round from the first cut edge: each run of uncut edges between is one arc.
    let (mut k, mut walked) = (first_cut, 0);
    while walked < n {
        if cut[k] {
            let edge = (
                outline.corner_for(k, v, reach),
                outline.corner_for((k + 1) % n, v, reach),
            );
            grazed[k] = grazed_from_edge(v, wedges, edge, eps);
            (k, walked) = ((k + 1) % n, walked + 1);
            continue;
        }
        let m = (0..n - walked).take_while(|&j| !cut[(k + j) % n]).count();
        // Classified at its middle, away from the planes that end it.
        let w = if m % 2 == 0 {
            outline.toward((k + m / 2) % n, v)
        } else {
            let j = (k + m / 2) % n;
            (outline.toward(j, v) + outline.toward((j + 1) % n, v)) * 0.5
        };
        let g = grazed_at(w);
        for j in 0..m {
            grazed[(k + j) % n] = g;
        }
        (k, walked) = ((k + m) % n, walked + m);
    }
    grazed.iter().any(|&g| g).then_some(grazed)
}

/// The chords (corner `[from, to]`, counter-clockwise) whose VE wedges through occluder
/// vertex `v` trace its cone over the `grazed` edges of the outline: each maximal run of
/// grazed edges (the whole outline from corner 0 if all are) is cut into chords as long as
/// every corner they skip has its line through `v` within ε/2 of the chord's lines over the
/// scene (`reach`, its diagonal: its distance from the chord, scaled by how far the lines
/// run beyond `v`), so a cone whose polygon is finer than ε there costs fewer wedges; a
/// chord spans a quarter of the outline at most. The vertex test along a chord is decided
/// by its own wedge ([`swath::trace_vertex_wedge`]).
fn cone_chords(
    outline: &Outline,
    v: DVec3,
    grazed: &[bool],
    reach: f64,
    eps: f64,
) -> Vec<[usize; 2]> {
    let n = grazed.len();
    let corner = |k: usize| outline.corner_for(k % n, v, reach);
    // Whether the chord from corner `from` over `len` edges keeps every skipped corner's
    // line within ε/2 of its own lines.
    let fits = |from: usize, len: usize| {
        let (a, b) = (corner(from), corner(from + len));
        (1..len).all(|j| {
            let p = corner(from + j);
            let far = reach / (p - v).length().max(eps);
            let scale = if outline.distant { far } else { far.max(1.0) };
            segment_distance(p, a, b) * scale <= 0.5 * eps
        })
    };
    chords_of_runs(grazed, fits)
}

/// The chords (corner `[from, to]`, counter-clockwise) of an outline of `marked.len()`
/// corners over its `marked` edges (edge k: corners k, k + 1): each maximal run of marked
/// edges (the whole outline from corner 0 if all are) cut into the longest chords that
/// `fits(from, len)` (the chord from corner `from` over `len` edges; one edge always fits),
/// a quarter of the outline at most.
fn chords_of_runs(marked: &[bool], fits: impl Fn(usize, usize) -> bool) -> Vec<[usize; 2]> {
    let n = marked.len();
    let max_len = (n / 4).max(1);
    // From just after an edge that is not marked, so that no run wraps past the start.
    let start = marked.iter().position(|&g| !g).map_or(0, |k| k + 1);
    let mut chords = Vec::new();
    let mut j = 0;
    while j < n {
        if !marked[(start + j) % n] {
            j += 1;
            continue;
        }
        let run = (0..n - j)
            .take_while(|&i| marked[(start + j + i) % n])
            .count();
        let mut done = 0;
        while done < run {
            let from = start + j + done;
            let cap = (run - done).min(max_len);
            // Gallop, then bisect, to the longest chord that fits (checked whole).
            let (mut lo, mut hi) = (1, cap + 1);
            let mut len = 2;
            while len <= cap && fits(from, len) {
                lo = len;
                len *= 2;
            }
            hi = hi.min(len);
            while hi - lo > 1 {
                let mid = (lo + hi) / 2;
                if fits(from, mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            chords.push([from % n, (from + lo) % n]);
            done += lo;
        }
        j += run;
    }
    chords
}

/// The VE events of an emitter with many corners (`outline`: a disk, a soft sun, a large
/// polygon): for each occluder vertex beyond the emitter's plane (`beyond`), the cone of
/// lines from the outline through it, beyond it, where the vertex is grazed
/// ([`cone_grazed_edges`]): traced chord by chord ([`cone_chords`]) as VE wedges
/// ([`swath::trace_vertex_wedge`]; a soft sun's chords between points beyond the scene
/// toward its directions). Its trace on a receiver is where the vertex's projection crosses
/// the outline: the rounded corners of the penumbra and umbra, where the outline's EV
/// planes through the vertex's edges end. Appended in (occluder instance, vertex, chord)
/// order, the vertices in parallel.
#[allow(clippy::too_many_arguments)]
fn outline_cones(
    faces: &SceneFaces,
    occluders: &[usize],
    outline: &Outline,
    beyond: &(dyn Fn(DVec3) -> bool + Sync),
    light: u32,
    eps: f64,
    all: &mut Vec<Discontinuity>,
    stats: &mut VisibilityStats,
) {
    let n = outline.at.len();
    let reach = faces.diagonal;
    for &i in occluders {
        let mesh = &faces.prepared.instances[i];
        let around = faces_around(faces, i);
        let (found, found_stats) = (0..mesh.weld.positions.len())
            .into_par_iter()
            .fold(
                || (Vec::new(), VisibilityStats::default()),
                |(mut out, mut st), v| {
                    let pos = mesh.weld.positions[v];
                    let own = &around[v];
                    if own.is_empty() || !beyond(pos) {
                        return (out, st);
                    }
                    let wedges = face_wedges(faces, own, pos);
                    st.vertices_tested += 1;
                    let Some(grazed) = cone_grazed_edges(outline, pos, &wedges, reach, eps) else {
                        return (out, st);
                    };
                    st.ve_cones += 1;
                    st.ve_cone_edges += grazed.iter().filter(|&&g| g).count() as u64;
                    // The cones' VEE lines are not used: no EEE swaths for these emitters.
                    let (mut pieces, mut vee) = (Vec::new(), Vec::new());
                    for [from, to] in cone_chords(outline, pos, &grazed, reach, eps) {
                        st.ve_wedges += 1;
                        swath::trace_vertex_wedge(
                            outline.corner_for(from, pos, reach),
                            outline.corner_for(to % n, pos, reach),
                            (i as u32, v as u32, pos),
                            own,
                            &wedges,
                            faces,
                            eps,
                            &mut st,
                            &mut pieces,
                            &mut vee,
                        );
                    }
                    land_wedge_pieces(faces, pos, pieces, light, &mut st, &mut out);
                    (out, st)
                },
            )
            .reduce(
                || (Vec::new(), VisibilityStats::default()),
                |(mut a, mut sa), (b, sb)| {
                    a.extend(b);
                    sa += sb;
                    (a, sa)
                },
            );
        all.extend(found);
        *stats += found_stats;
    }
}

/// The VE events of emitter edge `edge`: for every occluder vertex beyond the emitter's
/// plane (`beyond`) that some line from the edge through it grazes (the vertex test), the
/// wedge of those lines beyond the vertex, traced as a swath ([`swath::trace_vertex_wedge`])
/// and landing on the first receivers. Appended in (occluder instance, vertex) order.
#[allow(clippy::too_many_arguments)]
fn vertex_wedges(
    faces: &SceneFaces,
    occluders: &[usize],
    edge: (DVec3, DVec3),
    beyond: &(dyn Fn(DVec3) -> bool + Sync),
    light: u32,
    eps: f64,
    all: &mut Vec<Discontinuity>,
    stats: &mut VisibilityStats,
    vee: &mut Vec<[Element; 2]>,
) {
    for &i in occluders {
        let mesh = &faces.prepared.instances[i];
        let around = faces_around(faces, i);
        let (found, found_stats, found_vee) = (0..mesh.weld.positions.len())
            .into_par_iter()
            .fold(
                || (Vec::new(), VisibilityStats::default(), Vec::new()),
                |(mut out, mut st, mut esls), v| {
                    let pos = mesh.weld.positions[v];
                    let own = &around[v];
                    if own.is_empty() || !beyond(pos) {
                        return (out, st, esls);
                    }
                    let wedges = face_wedges(faces, own, pos);
                    st.vertices_tested += 1;
                    if !grazed_from_edge(pos, &wedges, edge, eps) {
                        return (out, st, esls);
                    }
                    st.ve_wedges += 1;
                    let mut pieces = Vec::new();
                    swath::trace_vertex_wedge(
                        edge.0,
                        edge.1,
                        (i as u32, v as u32, pos),
                        own,
                        &wedges,
                        faces,
                        eps,
                        &mut st,
                        &mut pieces,
                        &mut esls,
                    );
                    land_wedge_pieces(faces, pos, pieces, light, &mut st, &mut out);
                    (out, st, esls)
                },
            )
            .reduce(
                || (Vec::new(), VisibilityStats::default(), Vec::new()),
                |(mut a, mut sa, mut va), (b, sb, vb)| {
                    a.extend(b);
                    sa += sb;
                    va.extend(vb);
                    (a, sa, va)
                },
            );
        all.extend(found);
        *stats += found_stats;
        vee.extend(found_vee);
    }
}

/// The faces around each welded vertex of occluder instance `i` (global face ids, in face
/// order).
fn faces_around(faces: &SceneFaces, i: usize) -> Vec<Vec<u32>> {
    let mesh = &faces.prepared.instances[i];
    let mut around: Vec<Vec<u32>> = vec![Vec::new(); mesh.weld.positions.len()];
    for (f, tri) in mesh.triangles.iter().enumerate() {
        let key = FaceRef {
            instance: i as u32,
            face: f as u32,
        };
        let Ok(g) = faces.faces.binary_search(&key) else {
            continue;
        };
        for &v in tri {
            around[v as usize].push(g as u32);
        }
    }
    around
}

/// The other two corners of each face around vertex `pos` (`own`: global face ids), the
/// wedges of the vertex test ([`classify_vertex`]).
fn face_wedges(faces: &SceneFaces, own: &[u32], pos: DVec3) -> Vec<[DVec3; 2]> {
    own.iter()
        .map(|&g| {
            let tri = &faces.tris[g as usize];
            let k = (0..3)
                .min_by(|&x, &y| {
                    (tri[x] - pos)
                        .length_squared()
                        .total_cmp(&(tri[y] - pos).length_squared())
                })
                .unwrap_or(0);
            [tri[(k + 1) % 3], tri[(k + 2) % 3]]
        })
        .collect()
}

/// Appends a VE wedge's pieces through vertex `pos` as discontinuities of `light`.
fn land_wedge_pieces(
    faces: &SceneFaces,
    pos: DVec3,
    pieces: Vec<swath::SwathPiece>,
    light: u32,
    st: &mut VisibilityStats,
    out: &mut Vec<Discontinuity>,
) {
    for p in pieces {
        // A closed surface's face turned from the lines is in its own shadow there: no
        // boundary to draw.
        let r = &faces.prepared.instances[p.receiver.instance as usize];
        let f = p.receiver.face as usize;
        if r.closed[f] && r.face_normals[f].dot(p.a.position() - pos) >= 0.0 {
            continue;
        }
        st.discontinuity_segments += 1;
        st.ve_segments += 1;
        out.push(Discontinuity {
            receiver: p.receiver,
            a: p.a,
            b: p.b,
            light,
        });
    }
}

/// Whether some line from a point of `edge` through vertex `v` grazes the surface there
/// (the vertex test, [`classify_vertex`], finds a gap in the wedges of its faces). The
/// test changes only where the line runs along one of the faces (its plane through the
/// edge's point and `v` holds the direction of one of the face's sides from `v`), so it is
/// decided at the middle of each piece of the edge between those places, and at its ends.
fn grazed_from_edge(v: DVec3, wedges: &[[DVec3; 2]], edge: (DVec3, DVec3), eps: f64) -> bool {
    let (a, b) = edge;
    let Some(normal) = (a - v).cross(b - v).try_normalize() else {
        return false;
    };
    let Some(along) = (b - a).try_normalize() else {
        return false;
    };
    // s of the line through v in the direction d (in the wedge's plane).
    let s_of = |d: DVec3| {
        let across = normal.cross(along);
        let den = d.dot(across);
        if den == 0.0 {
            return None;
        }
        // The line from v along d meets the edge's line where (x − a) · across = 0.
        let t = (a - v).dot(across) / den;
        let x = v + d * t;
        let s = (x - a).dot(b - a) / (b - a).length_squared();
        s.is_finite().then_some(s)
    };
    let mut cuts = vec![0.0, 1.0];
    for [p, q] in wedges {
        let (dp, dq) = (normal.dot(*p - v), normal.dot(*q - v));
        let dir = if dp.abs() <= eps {
            Some(*p - v)
        } else if dq.abs() <= eps {
            Some(*q - v)
        } else if (dp > 0.0) != (dq > 0.0) {
            Some(*p + (*q - *p) * (dp / (dp - dq)) - v)
        } else {
            None
        };
        if let Some(s) = dir.and_then(s_of).filter(|s| *s > 0.0 && *s < 1.0) {
            cuts.push(s);
        }
    }
    cuts.sort_by(f64::total_cmp);
    let at = |s: f64| v - (a + (b - a) * s);
    cuts.windows(2)
        .map(|w| 0.5 * (w[0] + w[1]))
        .chain([0.0, 1.0])
        .any(|s| classify_vertex(v, wedges, at(s)) == VertexRole::Generator)
}

/// The EEE candidates: (emitter edge, E1, E2) with E1 < E2 two occluder edges sharing no
/// vertex, from the VEE lines found along the EV swaths and VE wedges (`vee`: emitter
/// edge, natives). A VE wedge's VEE line names a vertex and an edge: each edge at that
/// vertex is paired with it (the wedge's lines through the vertex are the limits of the
/// EEE swaths of those edges). Sorted, deduplicated.
fn eee_candidates(
    faces: &SceneFaces,
    vee: &[(usize, [Element; 2])],
) -> Vec<(usize, Element, Element)> {
    // The edges at each named vertex, per instance (one pass over the instance's edges).
    let mut vertices: Vec<(u32, u32)> = vee
        .iter()
        .filter_map(|(_, [a, _])| match *a {
            Element::Vertex { instance, vertex } => Some((instance, vertex)),
            Element::Edge { .. } => None,
        })
        .collect();
    vertices.sort_unstable();
    vertices.dedup();
    let mut at_vertex: Vec<((u32, u32), u32)> = Vec::new();
    let mut instances: Vec<u32> = vertices.iter().map(|v| v.0).collect();
    instances.dedup();
    for i in instances {
        let topo = &faces.prepared.instances[i as usize].topology;
        for (e, edge) in topo.edges.iter().enumerate() {
            for v in edge.v {
                if vertices.binary_search(&(i, v)).is_ok() {
                    at_vertex.push(((i, v), e as u32));
                }
            }
        }
    }
    at_vertex.sort_unstable();
    let ends = |e: &Element| match *e {
        Element::Edge { instance, edge } => {
            let v = faces.prepared.instances[instance as usize].topology.edges[edge as usize].v;
            Some((instance, v))
        }
        Element::Vertex { .. } => None,
    };
    let mut out = Vec::new();
    let mut push = |k: usize, a: Element, b: Element| {
        let (Some((ia, va)), Some((ib, vb))) = (ends(&a), ends(&b)) else {
            return;
        };
        // Edges through one vertex: their lines all pass through it (a VE wedge).
        if a == b || (ia == ib && va.iter().any(|v| vb.contains(v))) {
            return;
        }
        out.push((k, a.min(b), a.max(b)));
    };
    for &(k, [a, b]) in vee {
        match a {
            Element::Edge { .. } => push(k, a, b),
            Element::Vertex { instance, vertex } => {
                let from = at_vertex.partition_point(|x| x.0 < (instance, vertex));
                for &(key, edge) in &at_vertex[from..] {
                    if key != (instance, vertex) {
                        break;
                    }
                    push(k, Element::Edge { instance, edge }, b);
                }
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// A point of an emitter as the lines leaving it see it: a finite emitter's point `p`, or
/// for a distant one (`distant`) the direction `p` toward a point of its disk of directions
/// (as [`Outline::at`]: the lines from it travel along −p).
#[derive(Debug, Clone, Copy, PartialEq)]
struct EmitterPoint {
    p: DVec3,
    distant: bool,
}

impl EmitterPoint {
    /// Emitter `e`'s point at `q` in its own axes.
    fn of(e: &Emitter, q: glam::DVec2) -> EmitterPoint {
        // The shading sees corner q of a distant emitter from a receiving point c at
        // c − direction + ex q.x + ey q.y (src/shade/soft.rs).
        let centre = if e.distant { -e.direction } else { e.origin };
        EmitterPoint {
            p: centre + e.ex * q.x + e.ey * q.y,
            distant: e.distant,
        }
    }

    /// Emitter `e`'s corners.
    fn corners(e: &Emitter) -> Vec<EmitterPoint> {
        e.polygon.iter().map(|&q| EmitterPoint::of(e, q)).collect()
    }

    /// Which side of the plane through `q` of normal `n` it lies on (a direction: which
    /// side it points to), unnormalised.
    fn side(self, n: DVec3, q: DVec3) -> f64 {
        if self.distant {
            n.dot(self.p)
        } else {
            n.dot(self.p - q)
        }
    }

    /// The family of lines leaving it.
    fn family(self) -> LineFamily {
        if self.distant {
            LineFamily::Parallel {
                dir: -self.p.normalize(),
            }
        } else {
            LineFamily::Point { pos: self.p }
        }
    }

    /// Points whose hull holds every segment from it to one of `targets` (within the scene,
    /// whose diagonal is `diagonal`): it (finite), or each target moved beyond the scene
    /// toward it (distant).
    fn shaft_points(self, targets: &[DVec3], diagonal: f64, out: &mut Vec<DVec3>) {
        if self.distant {
            // |p| ≥ 1 (its point in the plane at unit distance): at least this far out.
            out.extend(
                targets
                    .iter()
                    .map(|&t| t + self.p * (DISTANT_CORNER_REACH * diagonal)),
            );
        } else {
            out.push(self.p);
        }
    }

    /// The line from it meeting the lines of both `edges` (where the planes through it and
    /// each meet): its start and unit direction (along `away` from a finite point, −p from
    /// a distant one, whose line starts on the first edge's line moved `reach` back toward
    /// it). None where the planes (nearly) coincide.
    fn line_meeting(
        self,
        edges: &[[DVec3; 2]; 2],
        away: DVec3,
        reach: f64,
    ) -> Option<(DVec3, DVec3)> {
        let x = self.p;
        let n = if self.distant {
            edges.map(|[a, b]| (b - a).cross(x))
        } else {
            edges.map(|[a, b]| (a - x).cross(b - x))
        };
        let d = n[0].cross(n[1]);
        // The two planes (nearly) coincide: no single line.
        if !(d.length() > 1e-9 * n[0].length() * n[1].length()) {
            return None;
        }
        if !self.distant {
            let dir = d.normalize();
            return Some((x, if dir.dot(away) < 0.0 { -dir } else { dir }));
        }
        // Both planes hold the direction: the line is the first edge's point in the second
        // plane, along it (that edge is not parallel to the second plane, or they would be).
        let dir = -x.normalize();
        let [a, b] = edges[0];
        let u = n[1].dot(edges[1][0] - a) / n[1].dot(b - a);
        let on_first = a + (b - a) * u;
        on_first
            .is_finite()
            .then(|| (on_first - dir * (reach + (on_first - a).length()), dir))
    }
}

/// An emitter edge from `a` to `b` (as [`EmitterPoint`]s: `distant`, directions).
#[derive(Debug, Clone, Copy, PartialEq)]
struct EmitterEdge {
    a: DVec3,
    b: DVec3,
    distant: bool,
}

impl EmitterEdge {
    /// The edges of a polygon of emitter points (edge k: corners k, k + 1).
    fn around(corners: &[EmitterPoint]) -> Vec<EmitterEdge> {
        let n = corners.len();
        (0..n)
            .map(|k| chord_of(corners, [k, (k + 1) % n]))
            .collect()
    }

    /// Its point at t (0 at a, 1 at b).
    fn at(&self, t: f64) -> EmitterPoint {
        EmitterPoint {
            p: self.a + (self.b - self.a) * t,
            distant: self.distant,
        }
    }

    /// The t strictly inside (0, 1) where it crosses the plane through `q` of normal `n`
    /// ([`EmitterPoint::side`] is affine in t).
    fn plane_root(&self, n: DVec3, q: DVec3) -> Option<f64> {
        let den = n.dot(self.b - self.a);
        if den == 0.0 {
            return None;
        }
        let t = if self.distant {
            -n.dot(self.a) / den
        } else {
            n.dot(q - self.a) / den
        };
        (t > 0.0 && t < 1.0).then_some(t)
    }
}

/// The line of an EEE family at one point of the emitter edge: from `x` along `dir`
/// (unit, away from the emitter), meeting the two occluder edges' lines at distances
/// `lambda` along it and parameters `u` along the edges.
#[derive(Debug, Clone, Copy)]
struct FamilyLine {
    x: DVec3,
    dir: DVec3,
    lambda: [f64; 2],
    u: [f64; 2],
}

/// What the family's line at one t does: outside the swath (an edge missed or not a
/// silhouette), blocked before the farther edge, landing on a receiver face (global id), or
/// on nothing that receives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LineState {
    Off,
    Blocked,
    Lands(u32),
    Unlanded,
}

/// A sample of the family: its t on the emitter edge and what its line does there.
#[derive(Debug, Clone, Copy)]
struct Sample {
    t: f64,
    state: LineState,
}

/// An EEE swath: the lines from the points e(t) of emitter edge `edge` that meet both
/// occluder edges `edges` (the lines of a ruled quadric; of a distant emitter, the lines of
/// directions −e(t)).
struct Eee<'a> {
    faces: &'a SceneFaces<'a>,
    edge: EmitterEdge,
    /// The emitter's direction of travel (its lit side).
    away: DVec3,
    edges: [[DVec3; 2]; 2],
    natives: [Element; 2],
    /// The third corners of each edge's faces (the silhouette test).
    opposite: [Vec<DVec3>; 2],
    eps: f64,
}

/// Initial samples per piece of the emitter edge between structural cuts, where the conic's
/// chords start (narrower features are found by the samples between E4 events).
const EEE_SAMPLES: usize = 16;
/// The same on an edge of a smooth outline's polygon (a disk, soft sun or large polygon):
/// a short piece of the outline, whose conic the chord test bisects as it needs from its
/// ends.
const OUTLINE_EEE_SAMPLES: usize = 1;
/// Fraction of a window (t) within which an E4 event counts as at its end.
const EEE_END_BAND: f64 = 1e-6;
/// Deepest bisection of a sample interval.
const EEE_MAX_DEPTH: u32 = 48;

impl<'a> Eee<'a> {
    /// The swath of emitter edge `emitter` (lit side `away`) and occluder edges `natives`;
    /// None unless both are edges whose lines do not meet.
    fn new(
        faces: &'a SceneFaces<'a>,
        emitter: EmitterEdge,
        away: DVec3,
        natives: [Element; 2],
        eps: f64,
    ) -> Option<Eee<'a>> {
        let edge_of = |e: &Element| -> Option<([DVec3; 2], Vec<DVec3>)> {
            let Element::Edge { instance, edge } = *e else {
                return None;
            };
            Some(faces.prepared.instances[instance as usize].edge_and_opposite_corners(edge))
        };
        let (p, op) = edge_of(&natives[0])?;
        let (q, oq) = edge_of(&natives[1])?;
        // Edges whose lines meet (within ε: at an end, of two instances a duplicated part's
        // corner; where parts touch or cross; coplanar edges, as two boxes' tops in one
        // plane): the family's lines all pass through where they meet, a VE wedge, meeting
        // the edges there within them or not as rounding decides.
        let n = (p[1] - p[0]).cross(q[1] - q[0]);
        let lines_meet = n.length_squared()
            > 1e-24 * (p[1] - p[0]).length_squared() * (q[1] - q[0]).length_squared()
            && (q[0] - p[0]).dot(n).abs() <= eps * n.length();
        if lines_meet || segments_distance(p[0], p[1], q[0], q[1]) <= eps {
            return None;
        }
        Some(Eee {
            faces,
            edge: emitter,
            away,
            edges: [p, q],
            natives,
            opposite: [op, oq],
            eps,
        })
    }

    /// The family's line at t: through e(t), in the planes through e(t) and each edge (a
    /// distant emitter's: started beyond the scene, [`EmitterPoint::line_meeting`]).
    fn line(&self, t: f64) -> Option<FamilyLine> {
        let reach = DISTANT_CORNER_REACH * self.faces.diagonal;
        let (x, dir) = self
            .edge
            .at(t)
            .line_meeting(&self.edges, self.away, reach)?;
        let mut lambda = [0.0; 2];
        let mut u = [0.0; 2];
        for i in 0..2 {
            // They meet (coplanar): at the closest points of the two lines.
            (lambda[i], u[i]) = closest_on_lines(x, dir, self.edges[i])?;
        }
        Some(FamilyLine { x, dir, lambda, u })
    }

    /// Whether the line meets both edges within them, beyond the emitter, and both are
    /// silhouettes seen from its point on the emitter.
    fn in_swath(&self, l: &FamilyLine) -> bool {
        (0..2).all(|i| {
            let [a, b] = self.edges[i];
            (0.0..=1.0).contains(&l.u[i])
                && l.lambda[i] > self.eps
                && classify_silhouette(a, b, &self.opposite[i], &self.family(l), self.eps)
                    == EdgeRole::Generator
        })
    }

    /// The family of lines leaving the line's emitter point (the silhouette test's).
    fn family(&self, l: &FamilyLine) -> LineFamily {
        if self.edge.distant {
            LineFamily::Parallel { dir: l.dir }
        } else {
            LineFamily::Point { pos: l.x }
        }
    }

    /// The line at t if it is in the swath, and its fat-ray cast from the emitter to just
    /// past the farther edge.
    fn cast_at(&self, t: f64) -> Option<(FamilyLine, fatray::Cast)> {
        let l = self.line(t).filter(|l| self.in_swath(l))?;
        let far = l.lambda[0].max(l.lambda[1]);
        let ray = FatRay {
            line: Line::new(l.x, l.dir)?,
            t_min: 0.0,
            t_max: far + 2.0 * self.eps,
            eps: self.eps,
        };
        Some((l, fatray::cast(self.faces, &ray).0))
    }

    fn first_hit_beyond(&self, l: &FamilyLine) -> Option<crate::accel::Hit> {
        let far = l.lambda[0].max(l.lambda[1]);
        self.faces.bvh.closest_hit(
            &Ray::new(l.x, l.dir),
            far + self.eps,
            far + 2.0 * self.faces.diagonal,
        )
    }

    /// What the line at t does.
    fn state(&self, t: f64) -> LineState {
        let Some((l, c)) = self.cast_at(t) else {
            return LineState::Off;
        };
        // Unoccluded from the emitter to the farther edge, meeting both (an ESL's test).
        if !self.natives.iter().all(|n| c.met(n, self.faces)) {
            return LineState::Blocked;
        }
        let Some(hit) = self.first_hit_beyond(&l) else {
            return LineState::Unlanded;
        };
        let g = hit.prim as usize;
        let r = self.faces.faces[g];
        let mesh = &self.faces.prepared.instances[r.instance as usize];
        // A closed surface's face turned from the line is in its own shadow there.
        let away =
            mesh.closed[r.face as usize] && mesh.face_normals[r.face as usize].dot(l.dir) >= 0.0;
        if self.faces.is_receiver[g] && !away {
            LineState::Lands(g as u32)
        } else {
            LineState::Unlanded
        }
    }

    /// Where the line at t meets the plane of face `g` (None: along it).
    fn point_on(&self, t: f64, g: u32) -> Option<DVec3> {
        let l = self.line(t)?;
        let tri = &self.faces.tris[g as usize];
        let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        let den = n.dot(l.dir);
        if den.abs() <= 1e-12 * n.length() || !den.is_finite() {
            return None;
        }
        let p = l.x + l.dir * (n.dot(tri[0] - l.x) / den);
        p.is_finite().then_some(p)
    }

    /// The values of t where the family's structure changes in closed form (each affine in
    /// t): the line through an end of one edge (e(t) in the plane through that end and the
    /// other edge: the VEE lines) and where e(t) crosses the plane of an edge's face (its
    /// silhouette status changes), with 0 and 1, sorted.
    fn cuts(&self) -> Vec<f64> {
        let mut cuts = vec![0.0, 1.0];
        let mut plane = |n: DVec3, p: DVec3| cuts.extend(self.edge.plane_root(n, p));
        for i in 0..2 {
            let [a, b] = self.edges[1 - i];
            for v in self.edges[i] {
                plane((a - v).cross(b - v), v);
            }
            let [p, q] = self.edges[i];
            for &o in &self.opposite[i] {
                plane((q - p).cross(o - p), p);
            }
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        cuts
    }

    /// Samples strictly between `a` and `b`, in order, into `out`: bisected where the state
    /// changes (until the landing points are ε/100 apart), and where a landing's chord is
    /// farther than ε/2 from the conic's point at its middle.
    fn refine(&self, a: Sample, b: Sample, depth: u32, out: &mut Vec<Sample>) {
        if depth >= EEE_MAX_DEPTH || b.t - a.t <= 1e-13 {
            return;
        }
        let tm = 0.5 * (a.t + b.t);
        let landed = match (a.state, b.state) {
            (LineState::Lands(g), _) => Some((g, a.t)),
            (_, LineState::Lands(g)) => Some((g, b.t)),
            _ => None,
        };
        if a.state != b.state {
            let Some((g, _)) = landed else {
                // No piece on either side: where exactly it changes does not matter.
                return;
            };
            if let (Some(pa), Some(pb)) = (self.point_on(a.t, g), self.point_on(b.t, g)) {
                if (pa - pb).length() <= 0.01 * self.eps {
                    return;
                }
            }
        } else {
            let Some((g, _)) = landed else {
                return;
            };
            let pts = [a.t, tm, b.t].map(|t| self.point_on(t, g));
            if let [Some(pa), Some(pm), Some(pb)] = pts {
                if segment_distance(pm, pa, pb) <= 0.5 * self.eps {
                    return;
                }
            }
        }
        let m = Sample {
            t: tm,
            state: self.state(tm),
        };
        self.refine(a, m, depth + 1, out);
        out.push(m);
        self.refine(m, b, depth + 1, out);
    }

    /// The point of face `g` (global id) on its edge nearest `p`, as the canonical edge
    /// point both faces of the edge agree on (Interior if the edge is not a welded one).
    fn edge_point_near(&self, g: u32, p: DVec3) -> (Option<(u32, u32)>, TracePoint) {
        let r = self.faces.faces[g as usize];
        let mesh = &self.faces.prepared.instances[r.instance as usize];
        let w = mesh.triangles[r.face as usize];
        let tri = &self.faces.tris[g as usize];
        let k = (0..3)
            .min_by(|&i, &j| {
                let di = segment_distance(p, tri[i], tri[(i + 1) % 3]);
                let dj = segment_distance(p, tri[j], tri[(j + 1) % 3]);
                di.total_cmp(&dj)
            })
            .unwrap_or(0);
        let (a, b) = (w[k], w[(k + 1) % 3]);
        let (lo, hi) = (a.min(b), a.max(b));
        let (plo, phi) = (
            mesh.weld.positions[lo as usize],
            mesh.weld.positions[hi as usize],
        );
        let e = phi - plo;
        let t = ((p - plo).dot(e) / e.length_squared()).clamp(0.0, 1.0);
        let pos = plo + e * t;
        let edge = mesh.topology.face_edges[r.face as usize][k];
        if edge == NONE || !t.is_finite() {
            return (None, TracePoint::Interior(pos));
        }
        (
            Some((r.instance, edge)),
            TracePoint::Edge {
                instance: r.instance,
                edge,
                t,
                pos,
            },
        )
    }

    /// The exact E4 line near the change from landing (at `t_in`) to blocked or landing on
    /// an occluder (at `t_out`): the t where the family's line meets the line of a third
    /// edge, one the cast at `t_in` met besides the natives or one of the face hit beyond the
    /// farther edge at `t_out`, within the segment. Searched outward from
    /// one step past `t_out` (the hit tests take a face a hair beyond its edges) past `t_in`
    /// (the fat line is blocked only once ε inside, so the exact line is on the landing side)
    /// in doubling steps until one lands 8ε from `t_in`'s point, then bisected; kept if it
    /// lands within 8ε. The nearest such t, if any.
    fn e4_exact(&self, t_in: f64, t_out: f64, g: u32) -> Option<f64> {
        let (_, c) = self.cast_at(t_in)?;
        let mut thirds: Vec<[DVec3; 2]> = Vec::new();
        for (e, _) in &c.stabbed {
            if let Element::Edge { instance, edge } = *e {
                if self.natives.contains(e) {
                    continue;
                }
                let mesh = &self.faces.prepared.instances[instance as usize];
                let v = mesh.topology.edges[edge as usize].v;
                thirds.push(v.map(|w| mesh.weld.positions[w as usize]));
            }
        }
        if let Some(h) = self.line(t_out).and_then(|l| self.first_hit_beyond(&l)) {
            let tri = self.faces.tris[h.prim as usize];
            thirds.extend((0..3).map(|k| [tri[k], tri[(k + 1) % 3]]));
        }
        let p_in = self.point_on(t_in, g)?;
        let meet = |t: f64, [a, b]: [DVec3; 2]| -> Option<f64> {
            let l = self.line(t)?;
            Some(l.dir.cross(b - a).dot(a - l.x))
        };
        let side = (t_in - t_out).signum();
        let h = (t_in - t_out).abs();
        let mut best: Option<f64> = None;
        // The hit tests take a face a hair beyond its edges, so the root may lie just past
        // t_out: the search starts one step beyond it.
        let start = (t_out - side * h).clamp(0.0, 1.0);
        for third in thirds {
            let Some(g_out) = meet(start, third) else {
                continue;
            };
            let (mut near, mut far) = (start, start);
            let mut found = false;
            let within = |t: f64| {
                self.point_on(t, g)
                    .is_some_and(|p| (p - p_in).length() <= 8.0 * self.eps)
            };
            for k in 0..60 {
                let t = start + side * h * 2f64.powi(k);
                if !(0.0..=1.0).contains(&t) {
                    break;
                }
                let Some(gt) = meet(t, third) else {
                    break;
                };
                (near, far) = (far, t);
                if (gt > 0.0) != (g_out > 0.0) {
                    found = true;
                    break;
                }
                // The step that overshoots the 8ε window is still tested: the root may be
                // inside it (checked once bisected).
                if !within(t) {
                    break;
                }
            }
            if !found {
                continue;
            }
            // near: the last t on t_out's side, far: past the root.
            let g_near = meet(near, third).unwrap_or(g_out);
            for _ in 0..60 {
                let m = 0.5 * (near + far);
                match meet(m, third) {
                    Some(gm) if (gm > 0.0) == (g_near > 0.0) => near = m,
                    Some(_) => far = m,
                    None => break,
                }
            }
            let t = 0.5 * (near + far);
            if !within(t) {
                continue;
            }
            // It must meet the edge itself, beyond the emitter.
            let Some(l) = self.line(t) else {
                continue;
            };
            let Some((lambda, u)) = closest_on_lines(l.x, l.dir, third) else {
                continue;
            };
            let slack = self.eps / (third[1] - third[0]).length();
            if lambda > 0.0
                && u >= -slack
                && u <= 1.0 + slack
                && best.is_none_or(|b| (t - t_in).abs() < (b - t_in).abs())
            {
                best = Some(t);
            }
        }
        best
    }

    /// The pieces of the emitter edge (between [`Eee::cuts`]) where the line meets both
    /// edges within them as silhouettes: constant between cuts, so decided at the middle.
    fn windows(&self) -> Vec<(f64, f64)> {
        self.cuts()
            .windows(2)
            .map(|w| (w[0], w[1]))
            .filter(|&(lo, hi)| {
                hi - lo > 1e-12
                    && self
                        .line(0.5 * (lo + hi))
                        .is_some_and(|l| self.in_swath(&l))
            })
            .collect()
    }

    /// The region the family's lines sweep from the emitter edge's piece between lines `l0`
    /// and `l1` until they leave the scene's box (None: the whole scene). The line at t is
    /// e(t) + s (f(t) − e(t)), f(t) its point on the farther edge: e(t) and f(t) move along
    /// segments (f's parameter is a ratio of affine functions of t, monotone in the piece), so
    /// its point at any s lies in the hull of the four points (1 − s) eᵢ + s fⱼ of the piece's
    /// ends. Each of them crosses the plane ⊥ the emitter's direction beyond the scene's box
    /// at some s (every fⱼ is farther along that direction than every eᵢ, or the region is
    /// the whole scene); at the largest such s all four are beyond it, and so is every line.
    ///
    /// A distant emitter's lines are f(t) + s d(t), d(t) the normalised direction between
    /// the ends' d₀ and d₁: s d(t) = τ ((1 − β) d₀ + β d₁), |τ| ≤ |s| / cos of half the
    /// angle between them, and |s| is within the scene's diagonal inside its box, so every
    /// line's part inside it lies in the hull of fⱼ ± 2 diagonals × dᵢ.
    fn swept_region(&self, l0: &FamilyLine, l1: &FamilyLine) -> Option<Hull> {
        let f = usize::from(l0.lambda[1] > l0.lambda[0]);
        let far = |l: &FamilyLine| l.x + l.dir * l.lambda[f];
        if self.edge.distant {
            let reach = DISTANT_CORNER_REACH * self.faces.diagonal;
            let mut pts = Vec::with_capacity(8);
            for p in [far(l0), far(l1)] {
                for d in [l0.dir, l1.dir] {
                    pts.extend([p - d * reach, p + d * reach]);
                }
            }
            return Some(Hull::of(&pts, self.eps));
        }
        let ends = [l0.x, l1.x];
        let box_ = self.faces.bvh.bounds();
        let beyond = self.away.dot(box_.center()) + self.away.abs().dot(box_.extent() * 0.5);
        let mut reach = 1.0f64;
        for p in [far(l0), far(l1)] {
            for x in ends {
                let rise = self.away.dot(p - x);
                if !(rise > 0.0) {
                    return None;
                }
                reach = reach.max((beyond - self.away.dot(x)) / rise);
            }
        }
        if !reach.is_finite() {
            return None;
        }
        let mut pts = ends.to_vec();
        for p in [far(l0), far(l1)] {
            for x in ends {
                pts.push(x + (p - x) * reach);
            }
        }
        Some(Hull::of(&pts, self.eps))
    }

    /// The E4 events of piece `lo`–`hi` in closed form, sorted: the t where the family's line
    /// crosses an edge of a face in the region its lines sweep within the scene
    /// ([`Eee::swept_region`]), before the farther edge (a blocker's) or before the first face
    /// the line meets beyond it (a landing face's, or a blocker's in front of one): a crossing
    /// hidden behind that face changes nothing: the roots of a quadratic
    /// ([`Eee::e4_quadratic`]), kept where the line meets the edge within it (ε slack),
    /// beyond the emitter, and is not hidden by more than ε. Those within [`EEE_END_BAND`] of
    /// the piece's ends, on either side, are kept too (see [`trace_eee`]).
    fn third_edge_events(&self, lo: f64, hi: f64) -> Vec<f64> {
        let nudge = 1e-9 * (hi - lo);
        let (Some(l0), Some(l1)) = (self.line(lo + nudge), self.line(hi - nudge)) else {
            return Vec::new();
        };
        let region = self.swept_region(&l0, &l1);
        let mut thirds: Vec<[DVec3; 2]> = Vec::new();
        self.faces.bvh.query_where(
            |b| region.as_ref().is_none_or(|r| r.overlaps(b)),
            |g| {
                let tri = &self.faces.tris[g as usize];
                thirds.extend((0..3).map(|k| {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    // One order per edge, whichever face it comes from.
                    if (a.x, a.y, a.z) < (b.x, b.y, b.z) {
                        [a, b]
                    } else {
                        [b, a]
                    }
                }));
            },
        );
        thirds.sort_by(|p, q| {
            let key = |e: &[DVec3; 2]| [e[0].x, e[0].y, e[0].z, e[1].x, e[1].y, e[1].z];
            key(p)
                .iter()
                .zip(key(q).iter())
                .map(|(a, b)| a.total_cmp(b))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        thirds.dedup();
        let band = EEE_END_BAND * (hi - lo);
        let mut ts = Vec::new();
        for third in thirds {
            if self
                .edges
                .iter()
                .any(|e| *e == third || *e == [third[1], third[0]])
            {
                continue;
            }
            let [g2, g1, g0] = self.e4_quadratic(third);
            let slack = self.eps / (third[1] - third[0]).length();
            for t in quadratic_roots(g2, g1, g0) {
                if t <= lo - band || t >= hi + band {
                    continue;
                }
                let Some(l) = self.line(t) else {
                    continue;
                };
                let Some((lambda, u)) = closest_on_lines(l.x, l.dir, third) else {
                    continue;
                };
                if !(lambda > 0.0 && u >= -slack && u <= 1.0 + slack) {
                    continue;
                }
                // Beyond the farther edge, a crossing behind the first face the line meets
                // there: that face is met on both sides of t, the state does not change.
                let far = l.lambda[0].max(l.lambda[1]);
                let hidden = lambda > far + 2.0 * self.eps
                    && self.faces.bvh.any_hit(
                        &Ray::new(l.x, l.dir),
                        far + self.eps,
                        lambda - self.eps,
                    );
                if !hidden {
                    ts.push(t);
                }
            }
        }
        ts.sort_by(f64::total_cmp);
        ts.dedup();
        ts
    }

    /// The coefficients (of t², t, 1) of the quadratic whose roots are the t where the
    /// family's line meets the line of `third` too. Finite: the planes through e(t) and each
    /// edge have normals n(t) = (a − e(t)) × (b − e(t)), affine in t; the line (in the first
    /// two) meets the third edge's line where the three are dependent: det[n₁, n₂, n₃] = 0
    /// (the t² parts are all ⊥ the emitter edge, so the t³ term vanishes). Distant: the
    /// line of direction w meeting lines (dᵢ, mᵢ) (Plücker: direction, moment about the
    /// first edge's end) has moment m with dᵢ·m = −w·mᵢ; it is a line (w·m = 0) where
    /// Σᵢ (w·mᵢ)(w·cᵢ) = 0, cᵢ = dⱼ × dₖ (i, j, k cyclic, Cramer's rule), w = e(t) affine.
    fn e4_quadratic(&self, third: [DVec3; 2]) -> [f64; 3] {
        let (a, dx) = (self.edge.a, self.edge.b - self.edge.a);
        let lines = [self.edges[0], self.edges[1], third];
        if self.edge.distant {
            let origin = self.edges[0][0];
            let d = lines.map(|[p, q]| q - p);
            let m = [0, 1, 2].map(|i| (lines[i][0] - origin).cross(d[i]));
            let c = [d[1].cross(d[2]), d[2].cross(d[0]), d[0].cross(d[1])];
            let mut g = [0.0; 3];
            for i in 0..3 {
                let (m0, m1, c0, c1) = (a.dot(m[i]), dx.dot(m[i]), a.dot(c[i]), dx.dot(c[i]));
                g[0] += m1 * c1;
                g[1] += m0 * c1 + m1 * c0;
                g[2] += m0 * c0;
            }
            return g;
        }
        let plane = |[p, q]: [DVec3; 2]| ((p - a).cross(q - a), (q - p).cross(dx));
        let det = |u: DVec3, v: DVec3, w: DVec3| u.dot(v.cross(w));
        let [(c1, m1), (c2, m2), (c3, m3)] = lines.map(plane);
        [
            det(c1, m2, m3) + det(m1, c2, m3) + det(m1, m2, c3),
            det(m1, c2, c3) + det(c1, m2, c3) + det(c1, c2, m3),
            det(c1, c2, c3),
        ]
    }

    /// Whether face `g` has the welded edge `edge` (instance, id).
    fn has_edge(&self, g: u32, edge: (u32, u32)) -> bool {
        let r = self.faces.faces[g as usize];
        r.instance == edge.0
            && self.faces.prepared.instances[r.instance as usize]
                .topology
                .face_edges[r.face as usize]
                .contains(&edge.1)
    }
}

/// The closest points of the line from `x` along unit `dir` and the line of edge `a`–`b`:
/// (distance along the first, parameter along the edge: 0 at `a`, 1 at `b`). None when the
/// lines are (nearly) parallel.
fn closest_on_lines(x: DVec3, dir: DVec3, [a, b]: [DVec3; 2]) -> Option<(f64, f64)> {
    let (e, w) = (b - a, x - a);
    let (bb, cc, dd, ee) = (dir.dot(e), e.dot(e), dir.dot(w), e.dot(w));
    let den = cc - bb * bb;
    if !(den > 1e-12 * cc) {
        return None;
    }
    Some(((bb * ee - cc * dd) / den, (ee - bb * dd) / den))
}

/// An EEE swath to trace: (emitter edge, E1, E2), E1 < E2.
type EeeCandidate = (usize, Element, Element);

/// The EEE candidates of every emitter edge (`edges`, lit side `away`): the complete source
/// ([`complete_eee_candidates`]) with the pairs the VEE lines name (`vee`, see
/// [`eee_candidates`]) that have a piece where both are met as silhouettes. Those are among
/// the first (a test checks) except where a pair's silhouette test is not constant between
/// its faces' planes (an edge along the lines within ε from part of the emitter edge):
/// found anyway, they cost nothing. (emitter edge, E1, E2), sorted, deduplicated.
fn all_eee_candidates(
    faces: &SceneFaces,
    occluders: &[usize],
    edges: &[EmitterEdge],
    away: DVec3,
    casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
    vee: &[(usize, [Element; 2])],
    eps: f64,
) -> Vec<EeeCandidate> {
    let mut out = Vec::new();
    for (k, &edge) in edges.iter().enumerate() {
        let found = complete_eee_candidates(faces, occluders, edge, away, casts, eps);
        out.extend(found.into_iter().map(|(a, b)| (k, a, b)));
    }
    // An edge of an instance that casts no shadow (a receiver's, met by a VEE line beyond
    // the occluders) makes no EEE event.
    let casting = |e: Element| match e {
        Element::Edge { instance, .. } => occluders.contains(&(instance as usize)),
        Element::Vertex { .. } => false,
    };
    out.extend(eee_candidates(faces, vee).into_iter().filter(|&(k, a, b)| {
        casting(a)
            && casting(b)
            && Eee::new(faces, edges[k], away, [a, b], eps).is_some_and(|e| !e.windows().is_empty())
    }));
    out.sort_unstable();
    out.dedup();
    out
}

/// Every pair of occluder edges (E1 < E2, sharing no vertex, both casting: `casts`) with an
/// EEE swath on emitter edge `emitter` (lit side `away`): some piece of it where the family's
/// line meets both within them, beyond the emitter, as silhouettes ([`Eee::windows`]).
/// Found without testing all pairs: the nearer edge of a pair lies on a segment from e(t)
/// to the farther one, so inside the tetrahedron of the emitter edge's part where the
/// farther one is a silhouette ([`silhouette_range`]) and that edge; the BVH gives the faces
/// in it, and their edges are paired with it when their own silhouette range overlaps.
/// Sorted, deduplicated.
fn complete_eee_candidates(
    faces: &SceneFaces,
    occluders: &[usize],
    emitter: EmitterEdge,
    away: DVec3,
    casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
    eps: f64,
) -> Vec<(Element, Element)> {
    let capable = capable_edges(faces, occluders, casts, |ends, opposite| {
        silhouette_range(ends, opposite, emitter, eps)
    });
    let shaft = |ends: [DVec3; 2], &(lo, hi): &(f64, f64)| {
        let mut pts = ends.to_vec();
        for t in [lo, hi] {
            emitter.at(t).shaft_points(&ends, faces.diagonal, &mut pts);
        }
        pts
    };
    let keep = |&(lo, hi): &(f64, f64), &(lo2, hi2): &(f64, f64), natives| {
        lo2 <= hi
            && hi2 >= lo
            && Eee::new(faces, emitter, away, natives, eps).is_some_and(|e| !e.windows().is_empty())
    };
    shaft_pairs(faces, &capable, shaft, keep, eps)
}

/// The hull of the t on emitter edge `emitter` from which edge `ends` (its faces' third
/// corners `opposite`) is a silhouette ([`classify_silhouette`]); None if from none. The test
/// changes only where e(t) crosses one of its faces' planes, so it is decided at the middle
/// of each piece between those.
fn silhouette_range(
    ends: [DVec3; 2],
    opposite: &[DVec3],
    emitter: EmitterEdge,
    eps: f64,
) -> Option<(f64, f64)> {
    let [p, q] = ends;
    let mut cuts = vec![0.0, 1.0];
    for &o in opposite {
        cuts.extend(emitter.plane_root((q - p).cross(o - p), p));
    }
    cuts.sort_by(f64::total_cmp);
    let mut range: Option<(f64, f64)> = None;
    for w in cuts.windows(2) {
        let family = emitter.at(0.5 * (w[0] + w[1])).family();
        if classify_silhouette(p, q, opposite, &family, eps) == EdgeRole::Generator {
            range = Some(range.map_or((w[0], w[1]), |(lo, _)| (lo, w[1])));
        }
    }
    range
}

/// The real roots of a₂t² + a₁t + a₀ (a linear or no equation when the leading terms vanish
/// to rounding against the largest coefficient).
fn quadratic_roots(a2: f64, a1: f64, a0: f64) -> Vec<f64> {
    let scale = a2.abs().max(a1.abs()).max(a0.abs());
    if !(scale > 0.0) || !scale.is_finite() {
        return Vec::new();
    }
    if a2.abs() <= 1e-12 * scale {
        return if a1.abs() > 1e-12 * scale {
            vec![-a0 / a1]
        } else {
            Vec::new()
        };
    }
    let disc = a1 * a1 - 4.0 * a2 * a0;
    if disc < 0.0 {
        return Vec::new();
    }
    // The stable form: no cancellation between a₁ and the root of the discriminant.
    let q = -0.5 * (a1 + a1.signum() * disc.sqrt());
    if q == 0.0 {
        return vec![0.0];
    }
    vec![q / a2, a0 / q]
}

/// A convex region: the hull of a few points, grown by ε, for BVH queries. Its planes are
/// those through three of the points with all the others on one side (brute force: the
/// regions here have at most six points); a flat hull gets its plane both ways.
struct Hull {
    bounds: Aabb,
    /// Unit outward normals and points on the planes.
    planes: Vec<(DVec3, DVec3)>,
    eps: f64,
}

impl Hull {
    fn of(points: &[DVec3], eps: f64) -> Hull {
        let bounds = Aabb::from_points(points);
        let scale = bounds.diagonal();
        let mut planes = Vec::new();
        let n = points.len();
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    let (a, b, c) = (points[i], points[j], points[k]);
                    let normal = (b - a).cross(c - a);
                    if !(normal.length() > 1e-12 * scale * scale) {
                        continue;
                    }
                    let m = normal.normalize();
                    let h: Vec<f64> = points.iter().map(|p| m.dot(*p - a)).collect();
                    let tol = 1e-12 * scale;
                    if h.iter().all(|&h| h <= tol) {
                        planes.push((m, a));
                    }
                    if h.iter().all(|&h| h >= -tol) {
                        planes.push((-m, a));
                    }
                }
            }
        }
        Hull {
            bounds: bounds.inflated(eps),
            planes,
            eps,
        }
    }

    /// Whether box `b` may meet the region (no plane has it wholly outside: conservative).
    fn overlaps(&self, b: &Aabb) -> bool {
        let (lo, hi) = (self.bounds, b);
        if lo.min.cmpgt(hi.max).any() || lo.max.cmplt(hi.min).any() {
            return false;
        }
        let (c, h) = (b.center(), b.extent() * 0.5);
        self.planes
            .iter()
            .all(|(m, p)| m.dot(c - *p) - m.abs().dot(h) <= self.eps)
    }
}

/// Traces the EEE swath of emitter edge `emitter` (lit side `away`) and occluder edges
/// `natives` (E1, E2): the t range of the emitter edge is cut where the family's structure
/// changes in closed form ([`Eee::cuts`]: VEE lines, silhouette changes, the emitter's
/// corners); in each piece where the line meets both edges as silhouettes, the line is
/// sampled on a grid of `steps` steps and once between each two consecutive E4 events of the
/// piece's third
/// edges ([`Eee::third_edge_events`]), and bisected where its fat-ray validity or landing face
/// changes (E4 lines with an occluder's edge, or a receiver's edge); the landing points on
/// each receiver face (a conic arc) are joined by chords within ε/2 of it. Appends the
/// segments.
#[allow(clippy::too_many_arguments)]
fn trace_eee(
    faces: &SceneFaces,
    emitter: EmitterEdge,
    away: DVec3,
    natives: [Element; 2],
    steps: usize,
    light: u32,
    eps: f64,
    stats: &mut VisibilityStats,
    out: &mut Vec<Discontinuity>,
) {
    let Some(eee) = Eee::new(faces, emitter, away, natives, eps) else {
        return;
    };
    stats.eee_candidates += 1;
    let before = out.len();
    for (lo, hi) in eee.windows() {
        // The ends just inside (exactly at a cut the line lies along a face or through an
        // edge's end, where the tests are undecided).
        // An E4 event at a window's end (within the band, either side: a third edge through
        // the edge end its VEE line passes) leaves the line at the end sample as close to
        // that edge as rounding puts it: the end sample keeps its place (its landing point
        // joins the VEE line's) but takes the state from past the band.
        let events = eee.third_edge_events(lo, hi);
        let band = EEE_END_BAND * (hi - lo);
        let at_end = |end: f64| events.iter().any(|&t| (t - end).abs() <= band);
        let nudge = 1e-9 * (hi - lo);
        let (first, last) = (
            if at_end(lo) {
                lo + 2.0 * band
            } else {
                lo + nudge
            },
            if at_end(hi) {
                hi - 2.0 * band
            } else {
                hi - nudge
            },
        );
        let events: Vec<f64> = events
            .into_iter()
            .filter(|&t| t > first && t < last)
            .collect();
        let sample = |t: f64| Sample {
            t: t.clamp(lo + nudge, hi - nudge),
            state: eee.state(t.clamp(first, last)),
        };
        let mut grid: Vec<Sample> = (0..=steps)
            .map(|i| sample(lo + (hi - lo) * i as f64 / steps as f64))
            .collect();
        // The state changes only at E4 events (the line crossing a third edge), so one
        // sample between each two consecutive ones sees every blocker and landing face, however
        // narrow; the bisection then finds the change between samples that differ.
        let bounds: Vec<f64> = [first].into_iter().chain(events).chain([last]).collect();
        grid.extend(bounds.windows(2).map(|w| sample(0.5 * (w[0] + w[1]))));
        grid.sort_by(|a, b| a.t.total_cmp(&b.t));
        grid.dedup_by(|a, b| a.t == b.t);
        let mut samples: Vec<Sample> = Vec::with_capacity(4 * grid.len());
        samples.push(grid[0]);
        for pair in grid.windows(2) {
            eee.refine(pair[0], pair[1], 0, &mut samples);
            samples.push(pair[1]);
        }
        land_runs(&eee, &samples, light, stats, out);
    }
    if out.len() > before {
        stats.eee_swaths += 1;
    }
}

/// The segments of the runs of samples landing on one face: chords between the samples,
/// ended on the face's edge where the next run lands on another face (one canonical edge
/// point, shared when the faces share the edge), at the last landing sample elsewhere (an
/// E4 line when the line is blocked or lands on an occluder beyond it).
fn land_runs(
    eee: &Eee,
    samples: &[Sample],
    light: u32,
    stats: &mut VisibilityStats,
    out: &mut Vec<Discontinuity>,
) {
    let mut carried: Option<(Option<(u32, u32)>, TracePoint)> = None;
    let mut i = 0;
    while i < samples.len() {
        let LineState::Lands(g) = samples[i].state else {
            carried = None;
            i += 1;
            continue;
        };
        let mut j = i;
        while j + 1 < samples.len() && samples[j + 1].state == samples[i].state {
            j += 1;
        }
        let mut pts: Vec<TracePoint> = Vec::new();
        let start_on_edge = match carried.take() {
            Some((Some(edge), tp)) if eee.has_edge(g, edge) => Some(tp),
            Some(_) => eee
                .point_on(samples[i].t, g)
                .map(|p| eee.edge_point_near(g, p).1),
            None => None,
        };
        let mut first = if start_on_edge.is_some() { i + 1 } else { i };
        let mut last = j;
        let is_e4 = |k: usize| matches!(samples[k].state, LineState::Blocked | LineState::Unlanded);
        // The run's ends on E4 lines, exactly where found (the samples beyond dropped).
        let mut start_e4 = None;
        if i > 0 && start_on_edge.is_none() && is_e4(i - 1) {
            start_e4 = eee.e4_exact(samples[i].t, samples[i - 1].t, g);
            stats.e4_lines += u64::from(start_e4.is_some());
            if let Some(te) = start_e4 {
                while first < last && samples[first].t < te {
                    first += 1;
                }
            }
        }
        let mut end_e4 = None;
        if j + 1 < samples.len() && is_e4(j + 1) {
            end_e4 = eee.e4_exact(samples[j].t, samples[j + 1].t, g);
            stats.e4_lines += u64::from(end_e4.is_some());
            if let Some(te) = end_e4 {
                while last > first && samples[last].t > te {
                    last -= 1;
                }
            }
        }
        pts.extend(start_on_edge);
        let exact = |t: Option<f64>| t.and_then(|t| eee.point_on(t, g)).map(TracePoint::Interior);
        pts.extend(exact(start_e4));
        for s in &samples[first..=last] {
            if start_e4.is_some_and(|te| s.t < te) || end_e4.is_some_and(|te| s.t > te) {
                continue;
            }
            if let Some(p) = eee.point_on(s.t, g) {
                pts.push(TracePoint::Interior(p));
            }
        }
        pts.extend(exact(end_e4));
        if let Some(LineState::Lands(_)) = samples.get(j + 1).map(|s| s.state) {
            if let Some(p) = eee.point_on(samples[j].t, g) {
                let (edge, tp) = eee.edge_point_near(g, p);
                // The last sample lies within ε/100 of the edge: the edge point replaces it.
                if pts.len() > 1 {
                    pts.pop();
                }
                pts.push(tp.clone());
                carried = Some((edge, tp));
            }
        }
        for pair in pts.windows(2) {
            if pair[0].position() == pair[1].position() {
                continue;
            }
            stats.discontinuity_segments += 1;
            stats.eee_segments += 1;
            out.push(Discontinuity {
                receiver: eee.faces.faces[g as usize],
                a: pair[0].clone(),
                b: pair[1].clone(),
                light,
            });
        }
        i = j + 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{prepared_exact, Prepared};
    use crate::scene::LightKind;

    const EPS: f64 = 1e-4;

    /// A finite emitter's edge.
    fn finite((a, b): (DVec3, DVec3)) -> EmitterEdge {
        EmitterEdge {
            a,
            b,
            distant: false,
        }
    }

    fn light(kind: LightKind, at: DVec3) -> Light {
        crate::scene::testutil::downward_area_light(kind, at)
    }

    /// A merged emissive polygon of 12 corners at height 2, facing down, not convex.
    fn star_polygon() -> Light {
        Light {
            kind: LightKind::Polygon,
            polygon: (0..12)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / 12.0;
                    let r = if k % 2 == 0 { 0.5 } else { 0.3 };
                    DVec3::new(r * t.cos(), 2.0, -r * t.sin())
                })
                .collect(),
            ..light(LightKind::Polygon, DVec3::new(0.0, 2.0, 0.0))
        }
    }

    /// A seeded xorshift stream of uniform values in [−1, 1): the tests' random cases
    /// (their cases were drawn from this stream; `geom::rng` draws others), the same on
    /// every run.
    fn xorshift(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// A horizontal square [−h, h]² at height y, as two triangles.
    fn square(h: f64, y: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let p = vec![
            DVec3::new(-h, y, -h),
            DVec3::new(h, y, -h),
            DVec3::new(h, y, h),
            DVec3::new(-h, y, h),
        ];
        (p, vec![[0, 1, 2], [0, 2, 3]])
    }

    /// A 4 × 4 ground at y = 0 and a 1 × 1 square occluder at y = 1, all receiving.
    fn scene() -> Prepared {
        prepared_exact(&[square(2.0, 0.0), square(0.5, 1.0)])
    }

    fn events(lights: &[Light]) -> (Vec<Discontinuity>, VisibilityStats) {
        let p = scene();
        let faces = SceneFaces::new(&p, &[0, 1], &[1], 10.0);
        area_boundaries(&faces, &[1], lights, AreaEvents::CornersAndEdges, EPS)
    }

    /// The EV events alone (the corners' swaths).
    fn corner_events(light: &Light) -> (Vec<Discontinuity>, VisibilityStats) {
        let p = scene();
        let faces = SceneFaces::new(&p, &[0, 1], &[1], 10.0);
        let (mut all, mut stats) = (Vec::new(), VisibilityStats::default());
        light_events(
            &faces,
            &[1],
            light,
            0,
            EPS,
            AreaEvents::Corners,
            &mut all,
            &mut stats,
        );
        (all, stats)
    }

    #[test]
    fn rect_light_events_are_the_square_shadows_from_each_corner() {
        // From corner c at height 2, the square's edges at height 1 land on the ground at
        // 2v − c: four squares [−1, 1]² shifted by −c, 16 lines of length 2.
        let rect = light(
            LightKind::Rect {
                width: 0.4,
                height: 0.6,
            },
            DVec3::new(0.0, 2.0, 0.0),
        );
        let (discs, stats) = corner_events(&rect);
        assert_eq!(stats.emitter_corners, 4);
        let mut length = std::collections::BTreeMap::new();
        for d in &discs {
            assert_eq!(d.light, 0);
            assert_eq!(d.receiver.instance, 0, "events land on the ground only");
            let (a, b) = (d.a.position(), d.b.position());
            assert!(a.y.abs() < 1e-12 && b.y.abs() < 1e-12);
            // The line it lies on: x = const or z = const, at ±1 − c.
            let key = if (a.x - b.x).abs() < 1e-9 {
                (0, (a.x * 1e6).round() as i64)
            } else {
                assert!((a.z - b.z).abs() < 1e-9, "{a} {b} is not axis-aligned");
                (1, (a.z * 1e6).round() as i64)
            };
            *length.entry(key).or_insert(0.0) += (a - b).length();
        }
        let mut expected = Vec::new();
        for cx in [-0.2, 0.2] {
            for side in [-1.0, 1.0] {
                expected.push((0, ((side - cx) * 1e6_f64).round() as i64));
            }
        }
        for cz in [-0.3, 0.3] {
            for side in [-1.0, 1.0] {
                expected.push((1, ((side - cz) * 1e6_f64).round() as i64));
            }
        }
        expected.sort();
        let lines: Vec<_> = length.keys().copied().collect();
        assert_eq!(lines, expected);
        // Each line is crossed by two corners' shadows (same x or same z), each of length 2.
        for (k, l) in &length {
            assert!((l - 4.0).abs() < 1e-9, "line {k:?}: total length {l}");
        }
    }

    #[test]
    fn no_events_behind_the_emitter() {
        let below = light(
            LightKind::Rect {
                width: 0.4,
                height: 0.4,
            },
            DVec3::new(0.0, 0.5, 0.0),
        );
        let (discs, stats) = events(&[below]);
        assert_eq!(stats.emitter_corners, 4);
        assert!(discs.is_empty(), "{discs:?}");
        // A disk (an outline emitter) below the plate.
        let disk = light(LightKind::Disk { diameter: 0.4 }, DVec3::new(0.0, 0.5, 0.0));
        let (discs, stats) = events(&[disk]);
        assert_eq!((stats.emitter_corners, stats.edges_tested), (0, 0));
        assert!(discs.is_empty());
    }

    /// The EV events (`corners`) of `light` over a 1 × 1 plate at height ½ above the 4 × 4
    /// ground at y = 0 (the only receiver), and the light's outline.
    fn plate_outline_events(light: &Light) -> (Vec<Discontinuity>, VisibilityStats) {
        let p = prepared_exact(&[square(2.0, 0.0), square(0.5, 0.5)]);
        let faces = SceneFaces::new(&p, &[0], &[1], 10.0);
        area_boundaries(
            &faces,
            &[1],
            std::slice::from_ref(light),
            AreaEvents::Corners,
            EPS,
        )
    }

    /// Checks the segments against the closed-form outlines of a smooth emitter over the
    /// plate of [`plate_outline_events`], all on the ground: seen from the plate's edge at
    /// z = ½ the supporting planes land on the lines z = ½ + `reach`·(±1) (x in
    /// [−½, ½]; likewise the other edges), and seen from its corners the emitter's
    /// outline lands on circles of radius `reach` around `centre`(corner). Every segment
    /// lies within ε of those, and each of the eight lines is covered whole but for `slack`
    /// at its ends (where the polygon's extremal corner is off the circle's tangent point
    /// sideways, the swath ends short of the edge's end).
    fn assert_on_outline(
        segs: &[Discontinuity],
        reach: f64,
        centre: impl Fn(DVec3) -> DVec3,
        half: f64,
        slack: f64,
    ) {
        assert!(!segs.is_empty());
        let corners = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
            .map(|(x, z)| centre(DVec3::new(x, 0.5, z)));
        // The lines: (axis along which it runs, its other coordinate).
        let mut lines = Vec::new();
        for axis in [0, 1] {
            for side in [-1.0, 1.0] {
                for r in [-reach, reach] {
                    lines.push((axis, side * half + r));
                }
            }
        }
        let coord = |p: DVec3, axis: usize| if axis == 0 { p.x } else { p.z };
        let mut covered: Vec<Vec<(f64, f64)>> = vec![Vec::new(); lines.len()];
        for d in segs {
            assert_eq!(d.receiver.instance, 0);
            let (a, b) = (d.a.position(), d.b.position());
            for p in [a, b, (a + b) * 0.5] {
                assert!(p.y.abs() < 1e-12, "{p}");
                let to_line = lines
                    .iter()
                    .map(|&(axis, c)| {
                        let along = coord(p, axis);
                        let off = (coord(p, 1 - axis) - c).abs();
                        off.max((along.abs() - half).max(0.0))
                    })
                    .fold(f64::MAX, f64::min);
                let to_circle = corners
                    .iter()
                    .map(|c| ((p - *c).length() - reach).abs())
                    .fold(f64::MAX, f64::min);
                assert!(
                    to_line.min(to_circle) <= EPS,
                    "{p} is {to_line} from the lines, {to_circle} from the circles"
                );
            }
            for (l, &(axis, c)) in lines.iter().enumerate() {
                if (coord(a, 1 - axis) - c).abs() <= EPS && (coord(b, 1 - axis) - c).abs() <= EPS {
                    let (s, t) = (coord(a, axis), coord(b, axis));
                    covered[l].push((s.min(t), s.max(t)));
                }
            }
        }
        for (l, mut spans) in covered.into_iter().enumerate() {
            spans.sort_by(|x, y| x.0.total_cmp(&y.0));
            let mut reach_to = -half + slack;
            for (s, t) in spans {
                if s <= reach_to {
                    reach_to = reach_to.max(t);
                }
            }
            assert!(
                reach_to >= half - slack,
                "line {:?}: covered to {reach_to}",
                lines[l]
            );
        }
    }

    #[test]
    fn disk_events_are_the_penumbra_and_umbra_outlines() {
        // A disk of radius 0.2 at height 2 over the plate at height ½: from a point c of the
        // disk, the plate's point v lands at (4v − c)/3, so the supporting planes through
        // the edges land r/3 out and in of the edges' shadow 4v/3, and the disk seen from a
        // plate corner lands on a circle of radius r/3.
        let disk = light(LightKind::Disk { diameter: 0.4 }, DVec3::new(0.0, 2.0, 0.0));
        let n = Emitter::of(&disk, EPS).unwrap().polygon.len();
        assert!(n > MAX_EVENT_CORNERS, "{n}");
        let (segs, st) = plate_outline_events(&disk);
        // The 100-gon has corners on the axes: the lines are covered to their ends.
        let centre = |v: DVec3| DVec3::new(v.x, 0.0, v.z) * (4.0 / 3.0);
        assert_on_outline(&segs, 0.2 / 3.0, centre, 2.0 / 3.0, 1e-9);
        // Only the extremal corners traced: two per edge, four for the diagonal (parallel to
        // two of the 100-gon's edges), the 4 × 2 outline corners and no other.
        assert_eq!(st.edges_tested, 4 * 2 + 4, "{st:?}");
        let e = Emitter::of(&disk, EPS).unwrap();
        assert_eq!(st.edges_tested, plate_extremal_pairs(&e));
        assert_eq!(st.emitter_corners, 8, "{st:?}");
        assert_eq!((st.ve_wedges, st.eee_candidates), (0, 0));
    }

    #[test]
    fn soft_sun_events_are_the_outlines_of_its_disk_of_directions() {
        // A 5° sun straight down over the plate at height ½: the supporting planes through
        // the edges are tilted by the half-angle α, landing ½ tan α out and in, and its
        // cone from a plate corner lands on a circle of that radius beneath it.
        let alpha = 2.5f64.to_radians();
        let sun = Light {
            kind: LightKind::SoftSun {
                angular_diameter: 2.0 * alpha,
            },
            ..light(LightKind::Directional, DVec3::ZERO)
        };
        let e = Emitter::of(&sun, EPS).unwrap();
        assert!(e.distant && e.polygon.len() > MAX_EVENT_CORNERS);
        let (segs, st) = plate_outline_events(&sun);
        // Its extremal corners are up to half a side off the tangent points sideways.
        let reach = 0.5 * alpha.tan();
        let slack = reach * (std::f64::consts::PI / e.polygon.len() as f64).sin();
        assert_on_outline(&segs, reach, |v| DVec3::new(v.x, 0.0, v.z), 0.5, slack);
        // Each of the plate's 5 edges tested from its extremal corners alone.
        assert_eq!(st.edges_tested, plate_extremal_pairs(&e), "{st:?}");
        assert!(st.edges_tested <= 5 * 4, "{st:?}");
    }

    /// The (edge, extremal corner) pairs of the plate of [`plate_outline_events`] under
    /// emitter `e`, by brute force.
    fn plate_extremal_pairs(e: &Emitter) -> u64 {
        let p = prepared_exact(&[square(0.5, 0.5)]);
        let mesh = &p.instances[0];
        let outline = Outline::new(e, true);
        mesh.topology
            .edges
            .iter()
            .map(|edge| {
                let [a, b] = edge.v.map(|v| mesh.weld.positions[v as usize]);
                extremal_by_brute_force(&outline, a, (b - a).normalize()).len() as u64
            })
            .sum()
    }

    /// The corners whose plane through the line a + s d has every other corner on one side
    /// (within [`TIE_SINE`]), by comparing every pair.
    fn extremal_by_brute_force(outline: &Outline, a: DVec3, d: DVec3) -> Vec<u32> {
        let w = |k: usize| {
            if outline.distant {
                outline.at[k]
            } else {
                outline.at[k] - a
            }
        };
        let n = outline.at.len();
        (0..n as u32)
            .filter(|&k| {
                let m = d.cross(w(k as usize));
                let s: Vec<(f64, f64)> = (0..n)
                    .map(|j| (m.dot(w(j)), TIE_SINE * m.length() * d.cross(w(j)).length()))
                    .collect();
                m.length() > 0.0
                    && (s.iter().all(|&(v, t)| v <= t) || s.iter().all(|&(v, t)| v >= -t))
                    // Not a plane through the whole emitter.
                    && s.iter().any(|&(v, t)| v.abs() > t)
            })
            .collect()
    }

    #[test]
    fn outline_corners_are_exactly_the_extremal_ones() {
        let disk = Light {
            direction: DVec3::new(0.3, -1.0, 0.2).normalize(),
            ..light(
                LightKind::Disk { diameter: 0.5 },
                DVec3::new(0.1, 2.0, -0.2),
            )
        };
        let sun = Light {
            kind: LightKind::SoftSun {
                angular_diameter: 10f64.to_radians(),
            },
            direction: DVec3::new(0.3, -1.0, 0.2).normalize(),
            ..light(LightKind::Directional, DVec3::ZERO)
        };
        // A merged emissive polygon of 12 corners, not convex (compared corner by corner).
        let star = star_polygon();
        let mut rand = xorshift(0x2545_f491_4f6c_dd1d);
        for (l, regular) in [(&disk, true), (&sun, true), (&star, false)] {
            let e = Emitter::of(l, EPS).unwrap();
            let outline = Outline::new(&e, regular);
            let n = outline.at.len();
            let mut lines: Vec<(DVec3, DVec3)> = (0..400)
                .map(|_| {
                    let a = DVec3::new(rand(), rand() + 1.0, rand());
                    let d = DVec3::new(rand(), rand(), rand()).normalize();
                    (a, d)
                })
                .collect();
            // Parallel to the emitter's plane, and to one of its edges (a tie).
            let p = DVec3::new(0.3, 0.7, 0.1);
            lines.push((p, e.ex));
            lines.push((p, (outline.at[1] - outline.at[0]).normalize()));
            let (mut pierced, mut tied) = (0, 0);
            for (a, d) in lines {
                let mut got = Vec::new();
                outline.extremal(a, d, &mut got);
                let want = extremal_by_brute_force(&outline, a, d);
                assert_eq!(got, want, "{a} {d} (n = {n})");
                pierced += usize::from(want.is_empty());
                tied += usize::from(want.len() > 2);
            }
            assert!(pierced > 0 && pierced < 400, "{pierced}");
            if regular {
                assert!(tied > 0);
            }
        }
    }

    /// A box [−0.3, 0.3] × [0.4, 0.8] × [−0.3, 0.3] (instance 1, occluder only) over the
    /// 6 × 6 ground at y = 0 (instance 0, the only receiver), and its corners (bit 1, 2, 4
    /// of k choosing x, y, z).
    fn box_over_ground() -> (Prepared, Vec<DVec3>) {
        let corners: Vec<DVec3> = (0..8)
            .map(|k| {
                let pick = |bit: u32, lo: f64, hi: f64| if k & bit != 0 { hi } else { lo };
                DVec3::new(pick(1, -0.3, 0.3), pick(2, 0.4, 0.8), pick(4, -0.3, 0.3))
            })
            .collect();
        let p = prepared_exact(&[square(3.0, 0.0), (corners.clone(), cube_triangles())]);
        (p, corners)
    }

    /// The VE events alone ([`outline_cones`]) of `light` over [`box_over_ground`].
    fn box_cone_events(light: &Light) -> (Vec<Discontinuity>, VisibilityStats, Outline) {
        let (p, _) = box_over_ground();
        cone_events_of_the_box(&p, &[1], light)
    }

    /// The cones of the box's corners (instance 1) alone under `light`, every instance but
    /// the ground (instance 0, the receiver) an occluder.
    fn cone_events_of_the_box(
        p: &Prepared,
        occluders: &[usize],
        light: &Light,
    ) -> (Vec<Discontinuity>, VisibilityStats, Outline) {
        let faces = SceneFaces::new(p, &[0], occluders, 10.0);
        let e = Emitter::of(light, EPS).unwrap();
        let outline = Outline::new(&e, true);
        let plane_offset = e.direction.dot(e.origin);
        let beyond = |q: DVec3| e.distant || e.direction.dot(q) - plane_offset > EPS;
        let (mut all, mut st) = (Vec::new(), VisibilityStats::default());
        outline_cones(&faces, &[1], &outline, &beyond, 0, EPS, &mut all, &mut st);
        assert_eq!(st.ve_segments as usize, all.len());
        (all, st, outline)
    }

    /// Where the line from ground point `p` back through `v` meets the outline's plane (a
    /// distant one: its plane at unit distance), in the emitter's frame, and the ground
    /// point `v`'s line from the nearest point of the outline's polygon lands on: the
    /// predicted conic's point nearest `p`'s. None when the line does not run toward the
    /// emitter.
    fn back_to_outline(e: &Emitter, v: DVec3, p: DVec3) -> Option<(glam::DVec2, DVec3)> {
        let (o, n) = (if e.distant { v } else { e.origin }, e.direction);
        let plane = if e.distant { v - n } else { o };
        let back = v - p;
        let t = (plane - v).dot(n) / back.dot(n);
        if !(t > 0.0) {
            return None;
        }
        let x = v + back * t - plane;
        let q = glam::DVec2::new(x.dot(e.ex), x.dot(e.ey));
        let m = e.polygon.len();
        let nearest = (0..m)
            .map(|k| {
                let (a, b) = (e.polygon[k], e.polygon[(k + 1) % m]);
                let s = ((q - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
                a + (b - a) * s
            })
            .min_by(|x, y| (*x - q).length().total_cmp(&(*y - q).length()))?;
        let from = plane + e.ex * nearest.x + e.ey * nearest.y;
        let d = v - from;
        Some((q, v + d * (-v.y / d.y)))
    }

    /// Checks cone events on the ground against the outline of `e` projected through the
    /// box's corners: every segment's ends and middle lie within ε of one corner's conic,
    /// never where the lines through that corner enter the box (the vertex test), and the
    /// top corner (0.3, 0.8, 0.3), whose lines enter the box where they run toward −x and
    /// −z, has its conic covered over the rest of the outline (every grazed polygon
    /// corner's line lands on a segment).
    fn assert_on_cones(e: &Emitter, segs: &[Discontinuity]) {
        assert!(!segs.is_empty());
        let (_, corners) = box_over_ground();
        let top = DVec3::new(0.3, 0.8, 0.3);
        // The lines' direction of travel from emitter point (frame coordinates) q.
        let travel = |v: DVec3, q: glam::DVec2| {
            let x = e.ex * q.x + e.ey * q.y;
            if e.distant {
                e.direction - x
            } else {
                v - (e.origin + x)
            }
        };
        // Blocked: into the box's corner cone (x, y, z toward its inside), or out of it.
        let enters = |v: DVec3, d: DVec3| {
            let inward = DVec3::new(-v.x.signum(), (0.6 - v.y).signum(), -v.z.signum());
            let s = d * inward;
            (s.x > 0.0 && s.y > 0.0 && s.z > 0.0) || (s.x < 0.0 && s.y < 0.0 && s.z < 0.0)
        };
        let angle = |q: glam::DVec2| q.y.atan2(q.x);
        // The outline angles of the top corner's segments' ends.
        let mut top_spans = Vec::new();
        for d in segs {
            assert_eq!(d.receiver.instance, 0);
            let (a, b) = (d.a.position(), d.b.position());
            let mut on_top = Vec::new();
            for p in [a, b, (a + b) * 0.5] {
                assert!(p.y.abs() < 1e-12, "{p}");
                let (v, q, off) = corners
                    .iter()
                    .filter_map(|&v| {
                        let (q, on) = back_to_outline(e, v, p)?;
                        Some((v, q, (on - p).length()))
                    })
                    .min_by(|x, y| x.2.total_cmp(&y.2))
                    .unwrap();
                assert!(off <= EPS, "{p} is {off} from the nearest conic, of {v}");
                // Within ε of the plane where the test changes, either side.
                let d = travel(v, q);
                let slack = EPS * (DVec3::new(1.0, 0.0, 1.0) * d).length();
                let nudged = [-1.0, 1.0].map(|s| enters(v, d + DVec3::new(s, 0.0, s) * slack));
                assert!(
                    !(enters(v, d) && nudged[0] && nudged[1]),
                    "{p}: the line from {q} enters the box at {v}"
                );
                if v == top {
                    on_top.push(angle(q));
                }
            }
            if let [x, y, _] = on_top[..] {
                top_spans.push((x, y));
            }
        }
        // The top corner's segments' angular spans, from the end of its blocked arc.
        let m = e.polygon.len();
        let blocked: Vec<bool> = e
            .polygon
            .iter()
            .map(|&q| enters(top, travel(top, q)))
            .collect();
        let last = (0..m)
            .find(|&k| blocked[k] && !blocked[(k + 1) % m])
            .expect("a blocked arc");
        let from = angle(e.polygon[last]);
        let psi = |phi: f64| (phi - from).rem_euclid(std::f64::consts::TAU);
        let mut spans: Vec<(f64, f64)> = top_spans
            .iter()
            .map(|&(x, y)| (psi(x).min(psi(y)), psi(x).max(psi(y))))
            .collect();
        spans.sort_by(|x, y| x.0.total_cmp(&y.0));
        for k in (0..m).filter(|&k| !blocked[k]) {
            let want = psi(angle(e.polygon[k]));
            assert!(
                spans
                    .iter()
                    .any(|&(s, t)| s - 1e-9 <= want && want <= t + 1e-9),
                "grazed corner {k} (ψ {want}) not covered: {spans:?}"
            );
        }
        // One contiguous arc, none of it over the blocked corners.
        let mut to = spans[0].1;
        for &(s, t) in &spans[1..] {
            assert!(s <= to + 1e-9, "gap at ψ {to} … {s}");
            to = to.max(t);
        }
        let next_blocked = (1..=m).map(|j| (last + j) % m).find(|&k| blocked[k]);
        let first_blocked = psi(angle(e.polygon[next_blocked.unwrap_or(last)]));
        assert!(to <= first_blocked + 1e-9, "{to} > {first_blocked}");
    }

    /// A tilted disk of diameter ½ centred near the box's top corner (0.3, 0.8, 0.3) (off it, so
    /// that no polygon corner lies on its faces' planes x = 0.3, z = 0.3).
    fn tilted_disk() -> Light {
        let d = DVec3::new(0.15, -1.0, 0.1).normalize();
        let ex = d.cross(DVec3::Z).normalize();
        Light {
            direction: d,
            x_axis: ex,
            y_axis: ex.cross(d),
            ..light(
                LightKind::Disk { diameter: 0.5 },
                DVec3::new(0.31, 2.0, 0.32),
            )
        }
    }

    #[test]
    fn disk_cone_events_lie_on_its_outline_projected_through_the_box_corners() {
        let disk = tilted_disk();
        let e = Emitter::of(&disk, EPS).unwrap();
        assert!(e.polygon.len() > MAX_EVENT_CORNERS);
        let (segs, st, _) = box_cone_events(&disk);
        assert_on_cones(&e, &segs);
        // Traced as part of the outline's events from `edges` up, not below.
        let (p, _) = box_over_ground();
        let faces = SceneFaces::new(&p, &[0], &[1], 10.0);
        let lights = std::slice::from_ref(&disk);
        let (_, with) = area_boundaries(&faces, &[1], lights, AreaEvents::CornersAndEdges, EPS);
        let (_, without) = area_boundaries(&faces, &[1], lights, AreaEvents::Corners, EPS);
        assert_eq!(
            (with.ve_wedges, with.ve_segments),
            (st.ve_wedges, st.ve_segments)
        );
        assert_eq!((without.ve_wedges, without.ve_cones), (0, 0));
        assert!(st.ve_cones >= 4, "{st:?}");
    }

    #[test]
    fn soft_sun_cone_events_lie_on_its_disk_of_directions_through_the_box_corners() {
        // A 12° sun nearly overhead: its disk of directions straddles the planes of the
        // top corner's side faces, x = 0.3 and z = 0.3.
        let sun = Light {
            kind: LightKind::SoftSun {
                angular_diameter: 12f64.to_radians(),
            },
            direction: DVec3::new(0.05, -1.0, 0.04).normalize(),
            ..light(LightKind::Directional, DVec3::ZERO)
        };
        let e = Emitter::of(&sun, EPS).unwrap();
        assert!(e.distant && e.polygon.len() > MAX_EVENT_CORNERS);
        let (segs, st, _) = box_cone_events(&sun);
        assert_on_cones(&e, &segs);
        assert!(st.ve_cones >= 4, "{st:?}");

        // A roof at y = 3 over x > 0.3, between the sun and the box: the wedges' emitter
        // edges, two scene diagonals out, put it between them and the corners, so the top
        // corner's lines from under it are blocked; the others land as before.
        let top = DVec3::new(0.3, 0.8, 0.3);
        let under_roof = |p: DVec3| {
            let up = top + (top - p) * ((3.0 - top.y) / (top.y - p.y));
            up.x > 0.3 + EPS
        };
        let of_top = |segs: &[Discontinuity]| -> Vec<DVec3> {
            segs.iter()
                .flat_map(|d| [d.a.position(), d.b.position()])
                .filter(|&p| {
                    back_to_outline(&e, top, p).is_some_and(|(_, on)| (on - p).length() <= EPS)
                })
                .collect()
        };
        let open_sky = of_top(&segs);
        assert!(open_sky.iter().any(|&p| under_roof(p)));
        let roof = (
            vec![
                DVec3::new(0.3, 3.0, -10.0),
                DVec3::new(10.0, 3.0, -10.0),
                DVec3::new(10.0, 3.0, 10.0),
                DVec3::new(0.3, 3.0, 10.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        let (_, corners) = box_over_ground();
        let p = prepared_exact(&[square(3.0, 0.0), (corners, cube_triangles()), roof]);
        let (roofed, _, _) = cone_events_of_the_box(&p, &[1, 2], &sun);
        let roofed: Vec<Discontinuity> = roofed
            .into_iter()
            .filter(|d| d.receiver.instance == 0)
            .collect();
        let covered = of_top(&roofed);
        assert!(!covered.is_empty() && covered.len() < open_sky.len());
        for p in covered {
            assert!(!under_roof(p), "{p} lands from under the roof");
        }
    }

    /// A vertex at `v` with a fan of `k` ≥ 4 faces round it (ring corners at jittered angles,
    /// less than a half-turn apart, random radii and heights, so that its faces are often
    /// steep: their planes cross the emitter; `open`: one face left out).
    fn random_fan(
        v: DVec3,
        k: usize,
        open: bool,
        rand: &mut impl FnMut() -> f64,
    ) -> Vec<[DVec3; 2]> {
        let ring: Vec<DVec3> = (0..k)
            .map(|j| {
                let t = std::f64::consts::TAU * (j as f64 + 0.2 * rand()) / k as f64;
                let r = 0.1 + 0.1 * (rand() + 1.0);
                v + DVec3::new(r * t.cos(), 0.5 * rand(), r * t.sin())
            })
            .collect();
        (0..k - usize::from(open))
            .map(|j| [ring[j], ring[(j + 1) % k]])
            .collect()
    }

    #[test]
    fn cone_arcs_are_the_edges_the_vertex_test_grazes_and_chords_cover_them_once() {
        let sun = |deg: f64| Light {
            kind: LightKind::SoftSun {
                angular_diameter: deg.to_radians(),
            },
            direction: DVec3::new(0.8, -1.0, 0.3).normalize(),
            ..light(LightKind::Directional, DVec3::ZERO)
        };
        // A merged emissive polygon of 12 corners, not convex.
        let star = star_polygon();
        let mut rand = xorshift(0x9e37_79b9_7f4a_7c15);
        let reach = 10.0;
        // (light, regular, whether its cones are often partial, often merged)
        for (l, regular, partial_too, merged_too) in [
            (tilted_disk(), true, true, false),
            (sun(12.0), true, true, false),
            (sun(0.5), true, false, true),
            (star, false, true, false),
        ] {
            let e = Emitter::of(&l, EPS).unwrap();
            let outline = Outline::new(&e, regular);
            let n = outline.at.len();
            let (mut partial, mut merged) = (0, 0);
            for trial in 0..300 {
                let v = DVec3::new(0.4 * rand(), 1.0 + 0.4 * rand(), 0.4 * rand());
                let wedges = random_fan(v, 4 + trial % 5, trial % 3 == 0, &mut rand);
                let brute: Vec<bool> = (0..n)
                    .map(|k| {
                        let edge = (
                            outline.corner_for(k, v, reach),
                            outline.corner_for((k + 1) % n, v, reach),
                        );
                        grazed_from_edge(v, &wedges, edge, EPS)
                    })
                    .collect();
                let got = cone_grazed_edges(&outline, v, &wedges, reach, EPS);
                let grazed = got.clone().unwrap_or_else(|| vec![false; n]);
                assert_eq!(grazed, brute, "{v} {wedges:?} (n = {n})");
                assert_eq!(got.is_none(), !brute.contains(&true));
                let count = brute.iter().filter(|&&g| g).count();
                partial += usize::from(count > 0 && count < n);
                let Some(grazed) = got else {
                    continue;
                };
                // The chords cover the grazed edges exactly once, each within ε/2.
                let chords = cone_chords(&outline, v, &grazed, reach, EPS);
                let mut hits = vec![0; n];
                for &[from, to] in &chords {
                    let len = (to + n - from) % n;
                    let len = if len == 0 { n } else { len };
                    assert!(len <= (n / 4).max(1), "{from} → {to} of {n}");
                    let (a, b) = (
                        outline.corner_for(from, v, reach),
                        outline.corner_for(to, v, reach),
                    );
                    for j in 0..len {
                        hits[(from + j) % n] += 1;
                        let p = outline.corner_for((from + j) % n, v, reach);
                        let far = reach / (p - v).length();
                        let scale = if outline.distant { far } else { far.max(1.0) };
                        assert!(segment_distance(p, a, b) * scale <= 0.5 * EPS);
                    }
                }
                let want: Vec<i32> = grazed.iter().map(|&g| i32::from(g)).collect();
                assert_eq!(hits, want);
                assert!(chords.len() <= count);
                merged += usize::from(chords.len() < count);
            }
            // Partly grazed cones (not from the half-degree sun: its planes seldom cross it),
            // and chords of several edges where the polygon is finer than ε from the vertex
            // (the half-degree sun's 223-gon over 10 units).
            assert!(!partial_too || partial > 30, "{partial} (n = {n})");
            assert!(!merged_too || merged > 30, "{merged} (n = {n})");
        }
    }

    #[test]
    fn box_cones_trace_at_most_their_grazed_arcs_edges() {
        let disk = tilted_disk();
        let (_, st, outline) = box_cone_events(&disk);
        let (_, corners) = box_over_ground();
        let n = outline.at.len() as u64;
        // The grazed edges of each box corner by brute force: the cones' arcs hold them.
        let (p, _) = box_over_ground();
        let faces = SceneFaces::new(&p, &[0], &[1], 10.0);
        let around = faces_around(&faces, 1);
        let mut grazed = 0;
        for (v, own) in around.iter().enumerate() {
            let pos = p.instances[1].weld.positions[v];
            assert!(corners.contains(&pos));
            let wedges = face_wedges(&faces, own, pos);
            grazed += (0..n as usize)
                .filter(|&k| {
                    let edge = (outline.at[k], outline.at[(k + 1) % n as usize]);
                    grazed_from_edge(pos, &wedges, edge, EPS)
                })
                .count() as u64;
        }
        assert_eq!(st.vertices_tested, 8);
        assert_eq!(st.ve_cone_edges, grazed, "{st:?}");
        assert!(st.ve_wedges <= grazed && grazed < 8 * n, "{st:?}");
        assert!(st.ve_cones >= 4 && st.ve_cones < 8, "{st:?}");
    }

    /// The VE wedges of the unit square emitter at height 2 (corners (±½, 2, ±½)), each
    /// emitter edge traced alone over `occluder` (instance 1) above the 20 × 20 ground at
    /// y = 0 (instance 0, the only receiver; large enough that every wedge lands whole):
    /// per emitter edge, the ground segments.
    fn wedge_segments(
        occluder: (Vec<DVec3>, Vec<[u32; 3]>),
    ) -> Vec<((DVec3, DVec3), Vec<Discontinuity>)> {
        let p = prepared_exact(&[square(10.0, 0.0), occluder]);
        let faces = SceneFaces::new(&p, &[0], &[1], 30.0);
        let c = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
            .map(|(x, z)| DVec3::new(x, 2.0, z));
        let beyond = |q: DVec3| 2.0 - q.y > EPS;
        (0..4)
            .map(|k| {
                let edge = (c[k], c[(k + 1) % 4]);
                let (mut out, mut st) = (Vec::new(), VisibilityStats::default());
                vertex_wedges(
                    &faces,
                    &[1],
                    edge,
                    &beyond,
                    0,
                    EPS,
                    &mut out,
                    &mut st,
                    &mut Vec::new(),
                );
                assert_eq!(st.ve_segments as usize, out.len());
                (edge, out)
            })
            .collect()
    }

    /// The s ranges (along `edge`) covered by the segments whose line back through `v`
    /// meets the emitter's line `edge` (within 1e-9: the segment lies in the wedge's
    /// plane), merged where they touch.
    fn covered(edge: (DVec3, DVec3), v: DVec3, segs: &[Discontinuity]) -> Vec<(f64, f64)> {
        let (a, b) = edge;
        let back = |p: DVec3| -> Option<f64> {
            // The line from p through v meets the emitter's plane y = 2 at y*.
            let t = (2.0 - v.y) / (v.y - p.y);
            let y = v + (v - p) * t;
            let s = (y - a).dot(b - a) / (b - a).length_squared();
            ((a + (b - a) * s - y).length() < 1e-9).then_some(s)
        };
        let mut ranges: Vec<(f64, f64)> = segs
            .iter()
            .filter_map(|d| {
                let (sa, sb) = (back(d.a.position())?, back(d.b.position())?);
                Some((sa.min(sb), sa.max(sb)))
            })
            .collect();
        ranges.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut merged: Vec<(f64, f64)> = Vec::new();
        for r in ranges {
            match merged.last_mut() {
                Some(m) if r.0 <= m.1 + 1e-9 => m.1 = m.1.max(r.1),
                _ => merged.push(r),
            }
        }
        merged
    }

    #[test]
    fn ve_wedges_of_a_triangle_are_the_emitter_edges_mirrored_through_its_corners() {
        // A triangle at y = 1, edges parallel to no emitter edge: from any point of the
        // emitter the lines through a corner graze it (a sheet's corner) and nothing blocks
        // them, so each wedge lands whole, on the ground points 2v − y for y on the edge.
        let tri = vec![
            DVec3::new(0.1, 1.0, -0.6),
            DVec3::new(0.7, 1.0, 0.45),
            DVec3::new(-0.65, 1.0, 0.2),
        ];
        let per_edge = wedge_segments((tri.clone(), vec![[0, 1, 2]]));
        for (edge, segs) in &per_edge {
            let mut total = 0.0;
            for d in segs {
                assert_eq!(d.receiver.instance, 0);
                assert!(d.a.position().y.abs() < 1e-12 && d.b.position().y.abs() < 1e-12);
                total += (d.a.position() - d.b.position()).length();
            }
            for &v in &tri {
                // Exactly the predicted segment from 2v − a to 2v − b: s covers [0, 1].
                let got = covered(*edge, v, segs);
                assert!(
                    got.len() == 1 && got[0].0.abs() < 1e-9 && (got[0].1 - 1.0).abs() < 1e-9,
                    "edge {edge:?}, v {v}: {got:?}"
                );
            }
            // Nothing else: three unit-length mirrored edges.
            assert!((total - 3.0).abs() < 1e-9, "edge {edge:?}: total {total}");
        }
    }

    #[test]
    fn ve_wedges_of_a_cube_stop_where_the_lines_enter_it_at_the_corner() {
        // A cube turned about y, between heights 0.8 and 1.4. A line through a corner meets
        // the convex cube only there unless its direction lies in the corner's cone (±):
        // the wedge is an event exactly on the rest of the emitter edge, computed here from
        // the corner's three edge directions (the cone's coordinates are affine in s).
        let (sin, cos) = 0.3f64.sin_cos();
        let mut pos = Vec::new();
        for k in 0..8 {
            let (x, y, z) = (
                if k & 1 == 0 { -0.3 } else { 0.3 },
                if k & 2 == 0 { 0.8 } else { 1.4 },
                if k & 4 == 0 { -0.3 } else { 0.3 },
            );
            pos.push(DVec3::new(cos * x + sin * z, y, -sin * x + cos * z));
        }
        let per_edge = wedge_segments((pos.clone(), cube_triangles()));
        let mut wedges_landing = 0;
        for (edge, segs) in &per_edge {
            let (a, b) = *edge;
            let mut total_s = 0.0;
            for k in 0..8 {
                let v = pos[k];
                let m = glam::DMat3::from_cols(pos[k ^ 1] - v, pos[k ^ 2] - v, pos[k ^ 4] - v);
                let inv = m.inverse();
                // λ(s) = M⁻¹ (v − y(s)): affine; in the cone when all ≥ 0 (or all ≤ 0).
                let lam = |s: f64| inv * (v - (a + (b - a) * s));
                let inside = |sign: f64| -> Option<(f64, f64)> {
                    let (mut lo, mut hi) = (0.0f64, 1.0f64);
                    let (l0, l1) = (lam(0.0) * sign, lam(1.0) * sign);
                    for i in 0..3 {
                        let (p, q) = (l0[i], l1[i]);
                        if p < 0.0 && q < 0.0 {
                            return None;
                        }
                        if p < 0.0 || q < 0.0 {
                            let t = p / (p - q);
                            if p < 0.0 {
                                lo = lo.max(t);
                            } else {
                                hi = hi.min(t);
                            }
                        }
                    }
                    (lo < hi).then_some((lo, hi))
                };
                let mut expected = vec![(0.0, 1.0)];
                for cone in [inside(1.0), inside(-1.0)].into_iter().flatten() {
                    expected = expected
                        .into_iter()
                        .flat_map(|(x, y): (f64, f64)| [(x, y.min(cone.0)), (x.max(cone.1), y)])
                        .filter(|(x, y)| y - x > 1e-12)
                        .collect();
                }
                let got = covered(*edge, v, segs);
                assert_eq!(
                    got.len(),
                    expected.len(),
                    "edge {edge:?}, v {k}: {got:?} vs {expected:?}"
                );
                for (g, e) in got.iter().zip(&expected) {
                    assert!(
                        (g.0 - e.0).abs() < 1e-9 && (g.1 - e.1).abs() < 1e-9,
                        "edge {edge:?}, v {k}: {got:?} vs {expected:?}"
                    );
                    total_s += g.1 - g.0;
                }
                wedges_landing += usize::from(!expected.is_empty());
            }
            assert!(total_s > 0.0);
            // Every segment is accounted for by some corner's wedge.
            for d in segs {
                let on_some =
                    (0..8).any(|k| !covered(*edge, pos[k], std::slice::from_ref(d)).is_empty());
                assert!(on_some, "{d:?}");
            }
        }
        assert!(wedges_landing > 0);
    }

    /// The EEE swath of the emitter edge from (−1.4, 3, −1.4) to (1.4, 3, 1.4) (the emitter faces
    /// down) and two skew border edges of sheets, E1 at height 2 along z and E2 rising from
    /// height 0.6 to 1.6, over the 20 × 20 ground at y = 0 (instance 0, the only receiver),
    /// with `extra` occluders: the segments and counters.
    const E1: [DVec3; 2] = [DVec3::new(0.2, 2.0, -0.8), DVec3::new(0.2, 2.0, 0.8)];
    const E2: [DVec3; 2] = [DVec3::new(-0.8, 0.6, 0.3), DVec3::new(0.8, 1.6, 0.1)];
    const X0: DVec3 = DVec3::new(-1.4, 3.0, -1.4);
    const X1: DVec3 = DVec3::new(1.4, 3.0, 1.4);
    const EEE_EPS: f64 = 1e-3;

    /// The two one-triangle sheets whose borders are the skew edges `E1` and `E2`.
    fn skew_sheets() -> [(Vec<DVec3>, Vec<[u32; 3]>); 2] {
        [
            (
                vec![E1[0], E1[1], DVec3::new(0.7, 2.0, 0.0)],
                vec![[0, 1, 2]],
            ),
            (
                vec![E2[0], E2[1], DVec3::new(0.0, 1.1, 1.0)],
                vec![[0, 1, 2]],
            ),
        ]
    }

    fn eee_trace(extra: &[(Vec<DVec3>, Vec<[u32; 3]>)]) -> (Vec<Discontinuity>, VisibilityStats) {
        eee_trace_from(finite((X0, X1)), EEE_SAMPLES, extra)
    }

    /// The EEE swath of emitter edge `emitter` and the skew sheets' borders `E1`, `E2` over
    /// the ground (a grid of `steps`), with `extra` occluders: the segments and counters.
    fn eee_trace_from(
        emitter: EmitterEdge,
        steps: usize,
        extra: &[(Vec<DVec3>, Vec<[u32; 3]>)],
    ) -> (Vec<Discontinuity>, VisibilityStats) {
        let [sheet1, sheet2] = skew_sheets();
        let mut meshes = vec![square(10.0, 0.0), sheet1, sheet2];
        meshes.extend(extra.iter().cloned());
        let p = prepared_exact(&meshes);
        let occluders: Vec<usize> = (1..meshes.len()).collect();
        let faces = SceneFaces::new(&p, &[0], &occluders, 30.0);
        let edge = |i: usize, ends: [DVec3; 2]| {
            let mesh = &p.instances[i];
            let e = (0..mesh.topology.edges.len())
                .find(|&e| {
                    let v = mesh.topology.edges[e]
                        .v
                        .map(|w| mesh.weld.positions[w as usize]);
                    (v[0] == ends[0] && v[1] == ends[1]) || (v[0] == ends[1] && v[1] == ends[0])
                })
                .expect("the edge");
            Element::Edge {
                instance: i as u32,
                edge: e as u32,
            }
        };
        let (mut st, mut out) = (VisibilityStats::default(), Vec::new());
        let natives = [edge(1, E1), edge(2, E2)];
        trace_eee(
            &faces,
            emitter,
            DVec3::NEG_Y,
            natives,
            steps,
            0,
            EEE_EPS,
            &mut st,
            &mut out,
        );
        assert_eq!(st.eee_segments as usize, out.len());
        (out, st)
    }

    /// The line from e(t) meeting E1 and E2, computed independently of the tracer: E1's
    /// point in the plane through e(t) and E2; its parameters along E1 and E2 and its
    /// point on the ground.
    fn predicted(t: f64) -> (f64, f64, DVec3) {
        let x = X0 + (X1 - X0) * t;
        let m = (E2[0] - x).cross(E2[1] - x);
        let u1 = m.dot(x - E1[0]) / m.dot(E1[1] - E1[0]);
        let q1 = E1[0] + (E1[1] - E1[0]) * u1;
        // Where the line x → q1 crosses E2's line: in the plane through E2 and the
        // direction across both.
        let d = q1 - x;
        let e2 = E2[1] - E2[0];
        let n = e2.cross(d.cross(e2));
        let along = n.dot(E2[0] - x) / n.dot(d);
        let u2 = (x + d * along - E2[0]).dot(e2) / e2.length_squared();
        (u1, u2, x + d * (x.y / (x.y - q1.y)))
    }

    /// The t range where the line meets both edges within them: cut where it passes an
    /// edge's end (e(t) in the plane through that end and the other edge: affine in t).
    fn predicted_range() -> (f64, f64) {
        let mut ts = vec![0.0, 1.0];
        for (ends, other) in [(E1, E2), (E2, E1)] {
            for v in ends {
                let m = (other[0] - v).cross(other[1] - v);
                let t = m.dot(v - X0) / m.dot(X1 - X0);
                if t > 0.0 && t < 1.0 {
                    ts.push(t);
                }
            }
        }
        ts.sort_by(f64::total_cmp);
        let inside = |t: f64| {
            let (u1, u2, _) = predicted(t);
            (0.0..=1.0).contains(&u1) && (0.0..=1.0).contains(&u2)
        };
        let w: Vec<(f64, f64)> = ts
            .windows(2)
            .map(|w| (w[0], w[1]))
            .filter(|w| inside(0.5 * (w.0 + w.1)))
            .collect();
        assert_eq!(w.len(), 1, "{ts:?}");
        w[0]
    }

    /// Distance from `p` to the predicted trace over [t0, t1] (a dense polyline) and the t
    /// of its nearest point.
    fn off_trace(p: DVec3, (t0, t1): (f64, f64)) -> (f64, f64) {
        let n = 20_000;
        let pts: Vec<(f64, DVec3)> = (0..=n)
            .map(|i| {
                let t = t0 + (t1 - t0) * i as f64 / n as f64;
                (t, predicted(t).2)
            })
            .collect();
        pts.windows(2)
            .map(|w| (segment_distance(p, w[0].1, w[1].1), w[0].0))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap()
    }

    #[test]
    fn eee_trace_follows_the_conic_of_the_ruled_surface_over_its_t_range() {
        let range = predicted_range();
        assert!(
            range.0 > 0.0 && range.1 < 1.0,
            "{range:?}: ended by edge ends"
        );
        let (segs, st) = eee_trace(&[]);
        assert_eq!(
            (st.eee_candidates, st.eee_swaths, st.e4_lines),
            (1, 1, 0),
            "{st:?}"
        );
        // The trace is a curve: its ends' chord is far from its middle.
        let (a, m, b) = (
            predicted(range.0).2,
            predicted(0.5 * (range.0 + range.1)).2,
            predicted(range.1).2,
        );
        assert!(segment_distance(m, a, b) > 50.0 * EEE_EPS);
        let (mut length, mut t_min, mut t_max) = (0.0, f64::MAX, f64::MIN);
        for d in &segs {
            assert_eq!(d.receiver.instance, 0);
            let (p, q) = (d.a.position(), d.b.position());
            for x in [p, q, (p + q) * 0.5] {
                assert!(x.y.abs() < 1e-12, "{x}");
                let (off, t) = off_trace(x, range);
                assert!(off <= EEE_EPS, "{x} is {off} off the trace");
                (t_min, t_max) = (t_min.min(t), t_max.max(t));
            }
            length += (q - p).length();
        }
        // It spans the predicted range (the ends are the VEE lines through edge ends) ...
        let ends: Vec<DVec3> = segs
            .iter()
            .flat_map(|d| [d.a.position(), d.b.position()])
            .collect();
        for end in [a, b] {
            let nearest = ends
                .iter()
                .map(|p| (*p - end).length())
                .fold(f64::MAX, f64::min);
            assert!(nearest < 1e-6, "no segment ends at {end}: {nearest}");
        }
        assert!(t_min - range.0 < 1e-3 && range.1 - t_max < 1e-3);
        // ... whole: its chords are as long as the curve (within the chord tolerance).
        let arc: f64 = (0..10_000)
            .map(|i| {
                let t = |k: f64| range.0 + (range.1 - range.0) * k / 10_000.0;
                (predicted(t(i as f64 + 1.0)).2 - predicted(t(i as f64)).2).length()
            })
            .sum();
        assert!(
            length <= arc && length > arc * (1.0 - 1e-3),
            "{length} vs {arc}"
        );
        // The ground's diagonal cuts it: both faces end it at one canonical edge point.
        let on_edge: Vec<&TracePoint> = segs
            .iter()
            .flat_map(|d| [&d.a, &d.b])
            .filter(|p| matches!(p, TracePoint::Edge { .. }))
            .collect();
        assert_eq!(on_edge.len(), 2, "{segs:?}");
        assert_eq!(on_edge[0], on_edge[1]);
        assert_ne!(
            segs.first().unwrap().receiver,
            segs.last().unwrap().receiver
        );
    }

    #[test]
    fn eee_trace_ends_at_the_e4_line_through_a_third_edge() {
        // A sheet at height 2.5 whose border x = 0.1 the family's lines cross there at
        // t = 1/2 exactly (e(t) and E1's point have mean x 1.4 t − 0.6): beyond, it hides both
        // edges from the emitter. The piece ends on the E4 line through e(½), E1, E2 and
        // that border.
        let third = (
            vec![
                DVec3::new(0.1, 2.5, -3.0),
                DVec3::new(0.1, 2.5, 3.0),
                DVec3::new(3.0, 2.5, 0.0),
            ],
            vec![[0, 1, 2]],
        );
        let range = predicted_range();
        assert!(range.0 < 0.5 && 0.5 < range.1, "{range:?}");
        let e4 = predicted(0.5).2;
        let (segs, st) = eee_trace(&[third]);
        assert_eq!((st.eee_swaths, st.e4_lines), (1, 1), "{st:?}");
        let mut nearest_end = f64::MAX;
        for d in &segs {
            for x in [d.a.position(), d.b.position()] {
                let (off, t) = off_trace(x, range);
                // Nothing past the E4 line (to the dense polyline's resolution).
                assert!(off <= EEE_EPS && t <= 0.5 + 1e-4, "{x}: {off}, t {t}");
                nearest_end = nearest_end.min((x - e4).length());
            }
        }
        // The fat line is blocked only once it is ε inside the sheet; the end is then moved
        // to where the family's line meets the sheet's border exactly.
        assert!(nearest_end <= 1e-9, "E4 end {nearest_end} from {e4}");
    }

    #[test]
    fn a_rect_light_over_two_skew_sheets_has_eee_swaths_from_its_vee_lines() {
        // The two sheets of the EEE tests under a 2 × 2 rect light at height 3: the EV
        // swaths and VE wedges find VEE lines through both sheets' borders, which name the
        // pair; `corners` traces none.
        let [sheet1, sheet2] = skew_sheets();
        let p = prepared_exact(&[square(10.0, 0.0), sheet1, sheet2]);
        let faces = SceneFaces::new(&p, &[0], &[1, 2], 30.0);
        let rect = light(
            LightKind::Rect {
                width: 2.0,
                height: 2.0,
            },
            DVec3::new(0.0, 3.0, 0.0),
        );
        let lights = [rect];
        let (all, st) = area_boundaries(&faces, &[1, 2], &lights, AreaEvents::All, EEE_EPS);
        assert!(
            st.eee_candidates > 0 && st.eee_swaths > 0 && st.eee_segments > 0,
            "{st:?}"
        );
        assert!(all.iter().all(|d| d.receiver.instance == 0));
        let (_, corners) = area_boundaries(&faces, &[1, 2], &lights, AreaEvents::Corners, EEE_EPS);
        assert_eq!((corners.eee_candidates, corners.eee_segments), (0, 0));
        // Deterministic: the same segments again.
        let (again, _) = area_boundaries(&faces, &[1, 2], &lights, AreaEvents::All, EEE_EPS);
        assert_eq!(all, again);
    }

    /// The element of the edge of instance `i` with ends `ends` (either order).
    fn edge_element(p: &Prepared, i: usize, ends: [DVec3; 2]) -> Element {
        let mesh = &p.instances[i];
        let e = (0..mesh.topology.edges.len())
            .find(|&e| {
                let v = mesh.topology.edges[e]
                    .v
                    .map(|w| mesh.weld.positions[w as usize]);
                v == ends || v == [ends[1], ends[0]]
            })
            .expect("the edge");
        Element::Edge {
            instance: i as u32,
            edge: e as u32,
        }
    }

    /// Distance from `p` to the curve `f` over [t0, t1] (a dense polyline) and the t of its
    /// nearest point.
    fn off_curve(p: DVec3, f: impl Fn(f64) -> DVec3, (t0, t1): (f64, f64)) -> (f64, f64) {
        let n = 20_000;
        let pts: Vec<(f64, DVec3)> = (0..=n)
            .map(|i| {
                let t = t0 + (t1 - t0) * i as f64 / n as f64;
                (t, f(t))
            })
            .collect();
        pts.windows(2)
            .map(|w| (segment_distance(p, w[0].1, w[1].1), w[0].0))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap()
    }

    /// Two long skew bars (the borders of open strips), BAR1 above BAR2, crossing in
    /// projection, and the slot's x range in a plate at height `SLOT_Y`.
    const BAR1: [DVec3; 2] = [DVec3::new(-1.0, 2.2, -4.0), DVec3::new(1.0, 2.6, 4.0)];
    const BAR2: [DVec3; 2] = [DVec3::new(-4.0, 1.2, 1.0), DVec3::new(4.0, 2.2, -1.0)];
    const SLOT_Y: f64 = 2.75;
    const SLOT_X: [f64; 2] = [-0.15, 0.07];
    /// ε for the bars: their conic curves gently (1.6 mm off its chord between the E4 lines).
    const BARS_EPS: f64 = 1e-4;

    /// A strip whose border is `e`, `w` wide.
    fn strip(e: [DVec3; 2], w: DVec3) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        (
            vec![e[0], e[1], e[1] + w, e[0] + w],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    /// A horizontal plate at height y over x ∈ [−1.2, 1.2], z ∈ [−1.2, 0.4] with a
    /// rectangular slot x ∈ `SLOT_X`, z ∈ [−0.6, −0.2]: the ring between them, 8 triangles.
    fn slotted_plate(y: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let (o, i) = ([-1.2, 1.2, -1.2, 0.4], [SLOT_X[0], SLOT_X[1], -0.6, -0.2]);
        let rect = |r: [f64; 4]| {
            [
                DVec3::new(r[0], y, r[2]),
                DVec3::new(r[1], y, r[2]),
                DVec3::new(r[1], y, r[3]),
                DVec3::new(r[0], y, r[3]),
            ]
        };
        let mut pos = rect(o).to_vec();
        pos.extend(rect(i));
        let mut tris = Vec::new();
        for k in 0..4u32 {
            let (a, b) = (k, (k + 1) % 4);
            tris.push([a, b, b + 4]);
            tris.push([a, b + 4, a + 4]);
        }
        (pos, tris)
    }

    /// The family's line from `x` meeting the lines of `e1` and `e2`, downward (computed
    /// independently of the tracer: the planes through x and each edge meet in it).
    fn family_dir(x: DVec3, e1: [DVec3; 2], e2: [DVec3; 2]) -> DVec3 {
        let n1 = (e1[0] - x).cross(e1[1] - x);
        let n2 = (e2[0] - x).cross(e2[1] - x);
        let d = n1.cross(n2).normalize();
        if d.y > 0.0 {
            -d
        } else {
            d
        }
    }

    fn at_height(x: DVec3, d: DVec3, y: f64) -> DVec3 {
        x + d * ((y - x.y) / d.y)
    }

    /// The bars, the slotted plate and the ground under a 1 × 1 rect light at height 3.
    fn bars_scene() -> (Prepared, Light) {
        let meshes = vec![
            square(10.0, 0.0),
            strip(BAR1, DVec3::new(0.3, 0.0, 0.0)),
            strip(BAR2, DVec3::new(0.0, 0.0, 0.3)),
            slotted_plate(SLOT_Y),
        ];
        let rect = light(
            LightKind::Rect {
                width: 1.0,
                height: 1.0,
            },
            DVec3::new(0.0, 3.0, 0.0),
        );
        (prepared_exact(&meshes), rect)
    }

    /// The 12 triangles of a box whose corner k has bit 1, 2, 4 of k choosing its x, y, z.
    fn cube_triangles() -> Vec<[u32; 3]> {
        let mut tris = Vec::new();
        for axis in [1u32, 2, 4] {
            for side in [0u32, axis] {
                // The four corners of the face with bit `axis` = side.
                let f: Vec<u32> = (0..8u32).filter(|k| k & axis == side).collect();
                tris.push([f[0], f[1], f[3]]);
                tris.push([f[0], f[3], f[2]]);
            }
        }
        tris
    }

    /// Distance from `p` to the nearest end of any of `segments`.
    fn nearest_end(segments: &[Discontinuity], p: DVec3) -> f64 {
        segments
            .iter()
            .flat_map(|d| [d.a.position(), d.b.position()])
            .map(|q| (q - p).length())
            .fold(f64::MAX, f64::min)
    }

    #[test]
    fn eee_swath_no_vee_line_names_is_traced_between_its_e4_lines() {
        // The family of the emitter edge at z = −0.5 and the bars' borders: the plate blocks
        // it from both of the edge's corners (no VEE line through them is valid; the bars'
        // ends are far away, so no VE wedge's VEE line names the pair either), the slot lets
        // it through in the middle, between the E4 lines through the slot's ends.
        let (p, rect) = bars_scene();
        let faces = SceneFaces::new(&p, &[0], &[1, 2, 3], 30.0);
        let e = Emitter::of(&rect, BARS_EPS).unwrap();
        let corners = e.corners();
        let k = (0..4)
            .find(|&k| corners[k].z < -0.4 && corners[(k + 1) % 4].z < -0.4)
            .unwrap();
        let (x0, x1) = (corners[k], corners[(k + 1) % 4]);
        let x = |t: f64| x0 + (x1 - x0) * t;
        let ground = |t: f64| at_height(x(t), family_dir(x(t), BAR1, BAR2), 0.0);
        let at_slot = |t: f64| at_height(x(t), family_dir(x(t), BAR1, BAR2), SLOT_Y);
        // The crossing's x is monotone in t: the E4 lines by bisection.
        let increasing = at_slot(1.0).x > at_slot(0.0).x;
        let root = |xs: f64| {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..100 {
                let m = 0.5 * (lo + hi);
                if (at_slot(m).x < xs) == increasing {
                    lo = m;
                } else {
                    hi = m;
                }
            }
            0.5 * (lo + hi)
        };
        let (ta, tb) = {
            let (a, b) = (root(SLOT_X[0]), root(SLOT_X[1]));
            (a.min(b), a.max(b))
        };
        assert!(0.1 < ta && tb < 0.9, "{ta} {tb}");
        for t in [0.0, 1.0, ta, tb, 0.5 * (ta + tb)] {
            // Both corners' lines on the plate, the middle in the slot, z inside it.
            let z = at_slot(t).z;
            assert!(z > -0.6 && z < -0.2, "{t}: {z}");
        }
        // The trace is a curve: its ends' chord is far from its middle.
        let (a, m, b) = (ground(ta), ground(0.5 * (ta + tb)), ground(tb));
        assert!(segment_distance(m, a, b) > 5.0 * BARS_EPS);

        let lights = [rect];
        let occluders = [1, 2, 3];
        let (edges_only, _) = area_boundaries(
            &faces,
            &occluders,
            &lights,
            AreaEvents::CornersAndEdges,
            BARS_EPS,
        );
        let (all, st) = area_boundaries(&faces, &occluders, &lights, AreaEvents::All, BARS_EPS);
        assert!(st.eee_swaths > 0, "{st:?}");
        assert_eq!(all[..edges_only.len()], edges_only[..]);
        let eee = &all[edges_only.len()..];
        // Every point of the conic between the E4 lines is within ε of an EEE segment ...
        for i in 1..400 {
            let g = ground(ta + (tb - ta) * i as f64 / 400.0);
            let off = eee
                .iter()
                .map(|d| segment_distance(g, d.a.position(), d.b.position()))
                .fold(f64::MAX, f64::min);
            assert!(off <= BARS_EPS, "{g}: {off} from the EEE segments");
        }
        // ... and segments end at the E4 lines, where the family meets the slot's ends.
        for t in [ta, tb] {
            let nearest = nearest_end(eee, ground(t));
            assert!(nearest <= 1e-6, "E4 end at t {t}: {nearest}");
        }
        // The pair is in the complete source, and its own trace lies on the conic over
        // [ta, tb] only, whole.
        let pair = [edge_element(&p, 1, BAR1), edge_element(&p, 2, BAR2)];
        let (e1, e2) = (pair[0].min(pair[1]), pair[0].max(pair[1]));
        let complete = complete_eee_candidates(
            &faces,
            &occluders,
            finite((x0, x1)),
            e.direction,
            &|_, _| true,
            BARS_EPS,
        );
        assert!(complete.contains(&(e1, e2)), "{complete:?}");
        let (mut st, mut segs) = (VisibilityStats::default(), Vec::new());
        trace_eee(
            &faces,
            finite((x0, x1)),
            e.direction,
            [e1, e2],
            EEE_SAMPLES,
            0,
            BARS_EPS,
            &mut st,
            &mut segs,
        );
        assert_eq!(st.e4_lines, 2, "{st:?}");
        for t in [ta, tb] {
            let nearest = nearest_end(&segs, ground(t));
            assert!(nearest <= 1e-9, "E4 end at t {t}: {nearest}");
        }
        let mut length = 0.0;
        for d in &segs {
            let (p, q) = (d.a.position(), d.b.position());
            for y in [p, q, (p + q) * 0.5] {
                let (off, _) = off_curve(y, ground, (ta, tb));
                assert!(off <= BARS_EPS, "{y} is {off} off the trace");
            }
            length += (q - p).length();
        }
        let arc: f64 = (0..10_000)
            .map(|i| {
                let t = |k: f64| ta + (tb - ta) * k / 10_000.0;
                (ground(t(i as f64 + 1.0)) - ground(t(i as f64))).length()
            })
            .sum();
        assert!(
            length <= arc * (1.0 + 1e-9) && length > arc * (1.0 - 1e-3),
            "{length} vs {arc}"
        );
    }

    #[test]
    fn eee_trace_is_cut_by_a_blocker_narrower_than_a_sixteenth_of_its_range() {
        // A strip at height 2.5 (the family's lines cross it at x = 1.4 t − 0.6) that hides
        // the edges over a 200th of the swath's t range, between two samples of a 16-sample
        // grid (which, with its bisection, stepped over it): the trace has a gap there,
        // ended by the two E4 lines.
        let range = predicted_range();
        let w = range.1 - range.0;
        let (ta, tb) = (
            range.0 + w * (8.3 / 16.0),
            range.0 + w * (8.3 / 16.0 + 1.0 / 200.0),
        );
        let (xa, xb) = (1.4 * ta - 0.6, 1.4 * tb - 0.6);
        let blocker = (
            vec![
                DVec3::new(xa, 2.5, -3.0),
                DVec3::new(xb, 2.5, -3.0),
                DVec3::new(xb, 2.5, 3.0),
                DVec3::new(xa, 2.5, 3.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        let (segs, st) = eee_trace(&[blocker]);
        assert_eq!((st.eee_swaths, st.e4_lines), (1, 2), "{st:?}");
        for d in &segs {
            let (p, q) = (d.a.position(), d.b.position());
            for x in [p, q, (p + q) * 0.5] {
                let (off, t) = off_trace(x, range);
                assert!(off <= EEE_EPS, "{x}: {off}");
                // Nothing inside the blocked range (to the dense polyline's resolution).
                assert!(
                    t <= ta + 1e-4 || t >= tb - 1e-4,
                    "{x}: t {t} in ({ta}, {tb})"
                );
            }
        }
        for t in [ta, tb] {
            let e4 = predicted(t).2;
            let nearest = segs
                .iter()
                .flat_map(|d| [d.a.position(), d.b.position()])
                .map(|x| (x - e4).length())
                .fold(f64::MAX, f64::min);
            assert!(nearest <= 1e-9, "E4 end {nearest} from {e4}");
        }
    }

    /// A horizontal rectangle x ∈ [x0, x1], z ∈ [−10, 10] at height y, as two triangles.
    fn x_band(x0: f64, x1: f64, y: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        (
            vec![
                DVec3::new(x0, y, -10.0),
                DVec3::new(x1, y, -10.0),
                DVec3::new(x1, y, 10.0),
                DVec3::new(x0, y, 10.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    /// Where the line from e(t) meeting `E1` and `E2` crosses height y (independent of the
    /// tracer).
    fn skew_crossing(t: f64, y: f64) -> DVec3 {
        let x = X0 + (X1 - X0) * t;
        at_height(x, family_dir(x, E1, E2), y)
    }

    /// The skew sheets' swath over plates at height 0.4 (occluders, not receivers) with a slot
    /// over t ∈ `slot` (fractions of its range), and a strip at height `strip_y` under the slot
    /// over t ∈ `strip`: the trace and the absolute t of the slot's and the strip's ends.
    fn slot_trace(
        slot: [f64; 2],
        strip: [f64; 2],
        strip_y: f64,
    ) -> (Vec<Discontinuity>, VisibilityStats, [f64; 4]) {
        let range = predicted_range();
        let at = |k: f64| range.0 + (range.1 - range.0) * k;
        let (s0, s1, b0, b1) = (at(slot[0]), at(slot[1]), at(strip[0]), at(strip[1]));
        // The lines' crossings move towards −x with t at both heights: the x bands below
        // are the slot and the strip.
        for y in [0.4, strip_y] {
            let x: Vec<f64> = (0..=100)
                .map(|i| skew_crossing(at(i as f64 / 100.0), y).x)
                .collect();
            assert!(x.windows(2).all(|w| w[0] > w[1]), "{y}: {x:?}");
        }
        let x = |t: f64, y: f64| skew_crossing(t, y).x;
        let extra = [
            x_band(x(s0, 0.4), 10.0, 0.4),
            x_band(-10.0, x(s1, 0.4), 0.4),
            x_band(x(b1, strip_y), x(b0, strip_y), strip_y),
        ];
        let (segs, st) = eee_trace(&extra);
        (segs, st, [s0, s1, b0, b1])
    }

    /// The slot's trace: on the conic, only through the slot and not under the strip (t in
    /// [s0, b0] ∪ [b1, s1], to the dense polyline's resolution), ended by the E4 lines at all
    /// four.
    fn assert_slot_trace(segs: &[Discontinuity], st: &VisibilityStats, [s0, s1, b0, b1]: [f64; 4]) {
        let range = predicted_range();
        assert_eq!((st.eee_swaths, st.e4_lines), (1, 4), "{st:?}");
        let tol = 1e-4;
        for d in segs {
            let (p, q) = (d.a.position(), d.b.position());
            for x in [p, q, (p + q) * 0.5] {
                let (off, t) = off_trace(x, range);
                assert!(off <= EEE_EPS, "{x}: {off}");
                assert!(
                    (t >= s0 - tol && t <= b0 + tol) || (t >= b1 - tol && t <= s1 + tol),
                    "{x}: t {t} outside [{s0}, {b0}] ∪ [{b1}, {s1}]"
                );
            }
        }
        for t in [s0, b0, b1, s1] {
            let e4 = predicted(t).2;
            let nearest = nearest_end(segs, e4);
            assert!(nearest <= 1e-9, "E4 end {nearest} from {e4} (t {t})");
        }
    }

    #[test]
    fn eee_trace_is_cut_by_a_narrow_blocker_below_every_sampled_landing() {
        // Only through the slot, between grid samples 5 and 6 of 16, do the lines reach the
        // ground (beyond every grid line's landing on the plates). The strip under it, a
        // sixth of a grid step wide and clear of the samples the slot's ends are bisected
        // with, hides the ground over part of it: the trace through the slot has a gap
        // there, ended by the strip's E4 lines, as well as the slot's.
        let (segs, st, ends) =
            slot_trace([5.2 / 16.0, 5.8 / 16.0], [5.58 / 16.0, 5.67 / 16.0], 0.1);
        assert_slot_trace(&segs, &st, ends);
        // A case the property test found: the ray test hits the plate a hair (4e-9) past the
        // slot's far end, so the last sample on the plate is still short of the E4 line.
        let slot = [3.7246032125172706 / 16.0, 4.257157821325567 / 16.0];
        let at = |k: f64| slot[0] + (slot[1] - slot[0]) * k;
        let (segs, st, ends) =
            slot_trace(slot, [at(0.6931736681001647), at(0.8056640008335071)], 0.02);
        assert_slot_trace(&segs, &st, ends);
    }

    /// A distant emitter edge over the skew sheets: the directions toward the sun from
    /// `W0` to `W1` (their lines travel along −w(t)), every one of whose lines meets both
    /// `E1` and `E2` within them.
    const W0: DVec3 = DVec3::new(0.3, 1.0, -0.3);
    const W1: DVec3 = DVec3::new(-0.3, 1.0, 0.3);

    /// Where the line of direction −w(t) meeting `E1` and `E2` crosses height y, computed
    /// independently of the tracer: E1's point whose line along w meets E2's line (in the
    /// plane through E2 holding w).
    fn distant_crossing(t: f64, y: f64) -> DVec3 {
        let w = W0 + (W1 - W0) * t;
        let n = (E2[1] - E2[0]).cross(w);
        let u1 = n.dot(E2[0] - E1[0]) / n.dot(E1[1] - E1[0]);
        at_height(E1[0] + (E1[1] - E1[0]) * u1, -w, y)
    }

    #[test]
    fn distant_eee_trace_is_cut_by_a_narrow_strip_under_a_narrow_slot() {
        // The lines from a sun's edge of directions through the skew sheets' borders reach
        // the ground only through a slot (plates at height 0.4, occluders) narrower than a
        // grid step, and a strip under it hides part of that: the trace lies on the conic
        // only through the slot and not under the strip, ended exactly by the four E4 lines,
        // from a grid of 16 steps or from the ends alone (an outline's).
        let x = |t: f64, y: f64| distant_crossing(t, y).x;
        for y in [0.0, 0.1, 0.4] {
            let xs: Vec<f64> = (0..=100).map(|i| x(i as f64 / 100.0, y)).collect();
            assert!(xs.windows(2).all(|w| w[0] < w[1]), "{y}: {xs:?}");
        }
        let (s0, s1, b0, b1) = (5.2 / 16.0, 5.8 / 16.0, 5.58 / 16.0, 5.67 / 16.0);
        let extra = [
            x_band(-10.0, x(s0, 0.4), 0.4),
            x_band(x(s1, 0.4), 10.0, 0.4),
            x_band(x(b0, 0.1), x(b1, 0.1), 0.1),
        ];
        let edge = EmitterEdge {
            a: W0,
            b: W1,
            distant: true,
        };
        for steps in [EEE_SAMPLES, OUTLINE_EEE_SAMPLES] {
            let (segs, st) = eee_trace_from(edge, steps, &extra);
            assert_distant_slot_trace(&segs, &st, [s0, s1, b0, b1]);
        }
    }

    /// The distant slot's trace (as [`assert_slot_trace`]).
    fn assert_distant_slot_trace(
        segs: &[Discontinuity],
        st: &VisibilityStats,
        [s0, s1, b0, b1]: [f64; 4],
    ) {
        assert_eq!((st.eee_swaths, st.e4_lines), (1, 4), "{st:?}");
        let ground: Vec<(f64, DVec3)> = (0..=20_000)
            .map(|i| {
                let t = i as f64 / 20_000.0;
                (t, distant_crossing(t, 0.0))
            })
            .collect();
        let tol = 1e-4;
        for d in segs {
            let (p, q) = (d.a.position(), d.b.position());
            for x in [p, q, (p + q) * 0.5] {
                let (off, t) = ground
                    .windows(2)
                    .map(|w| (segment_distance(x, w[0].1, w[1].1), w[0].0))
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .unwrap();
                assert!(off <= EEE_EPS, "{x}: {off}");
                assert!(
                    (t >= s0 - tol && t <= b0 + tol) || (t >= b1 - tol && t <= s1 + tol),
                    "{x}: t {t} outside [{s0}, {b0}] ∪ [{b1}, {s1}]"
                );
            }
        }
        for t in [s0, b0, b1, s1] {
            let e4 = distant_crossing(t, 0.0);
            let nearest = nearest_end(segs, e4);
            assert!(nearest <= 1e-9, "E4 end {nearest} from {e4} (t {t})");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// Wherever the slot (narrower than a grid step) and the strip under it are, and at
        /// whatever height the strip is, the trace is cut by both.
        #[test]
        fn eee_trace_is_cut_by_any_narrow_strip_under_a_narrow_slot(
            start in 0.3f64..15.0,
            width in 0.2f64..0.95,
            strip in (0.05f64..0.75, 0.1f64..0.9),
            strip_y in 0.02f64..0.35,
        ) {
            let slot = [start / 16.0, (start + width) / 16.0];
            // The strip's ends as fractions of the slot, clear of its ends.
            let (a, b) = (strip.0, strip.0 + (0.95 - strip.0) * strip.1);
            let at = |k: f64| slot[0] + (slot[1] - slot[0]) * k;
            let (segs, st, ends) = slot_trace(slot, [at(a), at(b)], strip_y);
            assert_slot_trace(&segs, &st, ends);
        }
    }

    /// The corners (bit 0: +x, bit 1: +y, bit 2: +z) of a 0.6 box, y from 0.8 to 1.4, turned
    /// 0.4 rad about y and centred at x = −0.6.
    fn turned_cube() -> Vec<DVec3> {
        let (sin, cos) = 0.4f64.sin_cos();
        (0..8)
            .map(|k| {
                let (x, y, z) = (
                    if k & 1 == 0 { -0.3 } else { 0.3 },
                    if k & 2 == 0 { 0.8 } else { 1.4 },
                    if k & 4 == 0 { -0.3 } else { 0.3 },
                );
                DVec3::new(cos * x + sin * z - 0.6, y, -sin * x + cos * z)
            })
            .collect()
    }

    #[test]
    fn disk_eee_swaths_are_its_edges_swaths_where_lines_meet_both_edges() {
        // The skew sheets, and a sheet and a turned box, under a disk of diameter 2 (a
        // 100-odd-gon): with `all` its outline's EEE swaths are traced after the outlines'
        // events (none before), and trying each pair on just the edges that reach its region
        // loses nothing: the same segments as every pair the complete source finds on every
        // edge, traced alike.
        let [sheet1, sheet2] = skew_sheets();
        let cube = turned_cube();
        let scenes = [
            prepared_exact(&[square(10.0, 0.0), sheet1.clone(), sheet2]),
            prepared_exact(&[square(10.0, 0.0), sheet1, (cube, cube_triangles())]),
        ];
        let disk = light(LightKind::Disk { diameter: 2.0 }, DVec3::new(0.0, 3.0, 0.0));
        let e = Emitter::of(&disk, EEE_EPS).unwrap();
        let edges = EmitterEdge::around(&EmitterPoint::corners(&e));
        let n = edges.len();
        assert!(n > MAX_EVENT_CORNERS, "{n}");
        let offset = e.direction.dot(e.origin);
        let beyond = |p: DVec3| e.direction.dot(p) - offset > EEE_EPS;
        let casts = |a: DVec3, b: DVec3| beyond(a) || beyond(b);
        let lights = [disk];
        for (s, p) in scenes.iter().enumerate() {
            let occluders = [1, 2];
            let faces = SceneFaces::new(p, &[0], &occluders, 30.0);
            let eee = &outline_eee_segments(&faces, &occluders, &lights);
            // A disk's polygon is within ε of its circle: no chord skips a corner.
            let (chords, edges) =
                assert_outline_eee_is_the_complete_sources(&faces, &occluders, &e, &casts, eee);
            assert_eq!(chords, edges, "scene {s}");
        }
    }

    /// The EEE segments of `lights` (one outline emitter) over the ground (instance 0): with
    /// [`AreaEvents::All`] they come after the events [`AreaEvents::CornersAndEdges`] gives
    /// (unchanged), there are some, all on the ground.
    fn outline_eee_segments(
        faces: &SceneFaces,
        occluders: &[usize],
        lights: &[Light],
    ) -> Vec<Discontinuity> {
        let edges = AreaEvents::CornersAndEdges;
        let (outlines, _) = area_boundaries(faces, occluders, lights, edges, EEE_EPS);
        let (all, st) = area_boundaries(faces, occluders, lights, AreaEvents::All, EEE_EPS);
        assert!(st.eee_swaths > 0 && st.eee_segments > 0, "{st:?}");
        assert_eq!(all[..outlines.len()], outlines[..]);
        let eee = all[outlines.len()..].to_vec();
        assert_eq!(eee.len() as u64, st.eee_segments);
        assert!(eee.iter().all(|d| d.receiver.instance == 0));
        eee
    }

    /// The outline EEE segments `eee` of emitter `e` against the complete source's
    /// candidates on every polygon edge, each traced alone: every pair and edge of those
    /// that lands is covered by one of the outline's chords of that pair, and the two sets of
    /// segments lie within ε of each other (ends and midpoints). The numbers of chords and
    /// of edge candidates.
    fn assert_outline_eee_is_the_complete_sources(
        faces: &SceneFaces,
        occluders: &[usize],
        e: &Emitter,
        casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
        eee: &[Discontinuity],
    ) -> (usize, usize) {
        let edges = EmitterEdge::around(&EmitterPoint::corners(e));
        let n = edges.len();
        let complete =
            all_eee_candidates(faces, occluders, &edges, e.direction, casts, &[], EEE_EPS);
        let chords = outline_eee_candidates(faces, occluders, e, casts, EEE_EPS);
        let mut every = Vec::new();
        for &(k, a, b) in &complete {
            let (mut st, mut out) = (VisibilityStats::default(), Vec::new());
            let natives = [a, b];
            let grid = OUTLINE_EEE_SAMPLES;
            trace_eee(
                faces,
                edges[k],
                e.direction,
                natives,
                grid,
                0,
                EEE_EPS,
                &mut st,
                &mut out,
            );
            if out.is_empty() {
                continue;
            }
            every.extend(out);
            let spans = |&&([from, to], x, y): &&([usize; 2], Element, Element)| {
                (x, y) == (a, b) && (k + n - from) % n < (to + n - from) % n
            };
            assert!(chords.iter().any(|c| spans(&c)), "edge {k} of {a:?} {b:?}");
        }
        let near = |x: DVec3, segs: &[Discontinuity]| {
            segs.iter()
                .map(|d| segment_distance(x, d.a.position(), d.b.position()))
                .fold(f64::MAX, f64::min)
        };
        for (from, to) in [(eee, &every[..]), (&every[..], eee)] {
            for d in from {
                let (p, q) = (d.a.position(), d.b.position());
                for x in [p, q, (p + q) * 0.5] {
                    let off = near(x, to);
                    assert!(off <= EEE_EPS, "{x}: {off}");
                }
            }
        }
        (chords.len(), complete.len())
    }

    #[test]
    fn distant_e4_quadratic_roots_are_the_directions_whose_line_meets_a_third_edge() {
        // Random occluder edges and edges of a sun's directions: every root in (0, 1) is a
        // line of the family meeting the third edge's line too, and every sign change of
        // the family's side of that line along the edge (sampled finely) has a root.
        let p = prepared_exact(&{
            let [a, b] = skew_sheets();
            [square(10.0, 0.0), a, b]
        });
        let faces = SceneFaces::new(&p, &[0], &[1, 2], 30.0);
        let natives = [1, 2].map(|i| Element::Edge {
            instance: i,
            edge: 0,
        });
        let mut rnd = xorshift(0x5eed_00e4);
        let mut point = || DVec3::new(rnd(), rnd() + 1.5, rnd());
        let (mut roots_seen, mut changes_seen) = (0, 0);
        for case in 0..300 {
            let edges = [[point(), point()], [point(), point()]];
            let third = [point(), point()];
            let (w0, w1) = (point() * 0.3, point() * 0.3);
            let edge = EmitterEdge {
                a: DVec3::new(w0.x, 1.0, w0.z),
                b: DVec3::new(w1.x, 1.0, w1.z),
                distant: true,
            };
            let mut eee = Eee::new(&faces, edge, DVec3::NEG_Y, natives, EEE_EPS).unwrap();
            eee.edges = edges;
            let [g2, g1, g0] = eee.e4_quadratic(third);
            let roots: Vec<f64> = quadratic_roots(g2, g1, g0)
                .into_iter()
                .filter(|t| (0.0..=1.0).contains(t))
                .collect();
            let e3 = third[1] - third[0];
            // The signed distance of the line at t from the third edge's line.
            let side = |t: f64| {
                let l = eee.line(t)?;
                let n = l.dir.cross(e3);
                (n.length() > 1e-6).then(|| n.normalize().dot(third[0] - l.x))
            };
            for &t in &roots {
                if let Some(d) = side(t) {
                    assert!(d.abs() < 1e-7, "case {case}: t {t} is {d} off");
                    roots_seen += 1;
                }
            }
            let steps = 2000;
            for k in 0..steps {
                let (ta, tb) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
                let (Some(da), Some(db)) = (side(ta), side(tb)) else {
                    continue;
                };
                // A sign change near the edges, not a jump through a pole (the line running
                // off to infinity as the planes turn parallel).
                let near = |t: f64| {
                    eee.line(t)
                        .is_some_and(|l| l.u.iter().all(|u| u.abs() < 5.0))
                };
                if da * db < 0.0 && near(ta) && near(tb) {
                    changes_seen += 1;
                    let slack = 1e-9;
                    assert!(
                        roots.iter().any(|&t| t >= ta - slack && t <= tb + slack),
                        "case {case}: change in [{ta}, {tb}], roots {roots:?}"
                    );
                }
            }
        }
        assert!(
            roots_seen > 30 && changes_seen > 30,
            "{roots_seen} {changes_seen}"
        );
    }

    #[test]
    fn soft_sun_eee_swaths_lie_on_lines_along_its_outline_meeting_two_edges() {
        // The skew sheets under a 20° and a 2° sun: with `all` the EEE swaths of its outline
        // are traced after the outlines' events (none before); each landing point's line back
        // through both lines of some pair of the sheets' edges meets them within them and
        // arrives from the outline of the sun's disk of directions (to what a chord within
        // ε/2 allows); and the chords on just the edges that reach the pair's region lose
        // nothing against every pair the complete source finds on every edge. The 2° sun's
        // polygon is finer than ε over the scene: its chords skip corners.
        for (degrees, skips) in [(20.0, false), (2.0, true)] {
            soft_sun_eee_over_the_skew_sheets(degrees, skips);
        }
    }

    fn soft_sun_eee_over_the_skew_sheets(degrees: f64, skips: bool) {
        let [sheet1, sheet2] = skew_sheets();
        let p = prepared_exact(&[square(10.0, 0.0), sheet1, sheet2]);
        let sun = Light {
            kind: LightKind::SoftSun {
                angular_diameter: f64::to_radians(degrees),
            },
            ..light(LightKind::Directional, DVec3::ZERO)
        };
        let e = Emitter::of(&sun, EEE_EPS).unwrap();
        assert!(e.distant && e.polygon.len() > MAX_EVENT_CORNERS);
        let occluders = [1, 2];
        let faces = SceneFaces::new(&p, &[0], &occluders, 30.0);
        let eee = &outline_eee_segments(&faces, &occluders, &[sun]);
        let sheet_edges: Vec<[DVec3; 2]> = [1, 2]
            .iter()
            .flat_map(|&i| {
                let mesh = &p.instances[i];
                mesh.topology
                    .edges
                    .iter()
                    .map(|edge| edge.v.map(|w| mesh.weld.positions[w as usize]))
                    .collect::<Vec<_>>()
            })
            .collect();
        // How far the direction toward the sun of the line from x meeting both edges is from
        // the outline (in the tangent plane at unit distance), less what a chord's ε/2 at x
        // allows (turning about the nearer edge), if it meets both within them.
        let off_outline = |x: DVec3, [p, q]: [[DVec3; 2]; 2]| -> Option<f64> {
            let n = [p, q].map(|[a, b]| (a - x).cross(b - x));
            let toward = n[0].cross(n[1]).try_normalize()?;
            let toward = if toward.y < 0.0 { -toward } else { toward };
            let mut nearest = f64::MAX;
            for [a, b] in [p, q] {
                let (lambda, u) = closest_on_lines(x, toward, [a, b])?;
                if !(-1e-3..=1.0 + 1e-3).contains(&u) {
                    return None;
                }
                nearest = nearest.min(lambda.abs());
            }
            let allowed = 0.5 * EEE_EPS / nearest;
            let w = toward / toward.dot(-e.direction) + e.direction;
            let w = glam::DVec2::new(w.dot(e.ex), w.dot(e.ey));
            let n = e.polygon.len();
            (0..n)
                .map(|k| {
                    let (a, b) = (e.polygon[k], e.polygon[(k + 1) % n]);
                    let t = ((w - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
                    (a + (b - a) * t - w).length()
                })
                .reduce(f64::min)
                .map(|off| off - allowed)
        };
        for d in eee {
            for x in [d.a.position(), d.b.position()] {
                let best = (0..sheet_edges.len())
                    .flat_map(|i| (i + 1..sheet_edges.len()).map(move |j| (i, j)))
                    .filter_map(|(i, j)| off_outline(x, [sheet_edges[i], sheet_edges[j]]))
                    .reduce(f64::min);
                assert!(best.is_some_and(|b| b < 1e-4), "{x}: {best:?}");
            }
        }
        let (chords, edges) =
            assert_outline_eee_is_the_complete_sources(&faces, &occluders, &e, &|_, _| true, eee);
        assert_eq!(
            chords < edges,
            skips,
            "{degrees}°: {chords} chords, {edges} edges"
        );
    }

    /// The candidates the VEE lines of the EV swaths and VE wedges name, as
    /// [`light_events`] gathers them, those of occluder edges with a piece in the swath.
    fn named_candidates(
        faces: &SceneFaces,
        occluders: &[usize],
        light: &Light,
        eps: f64,
    ) -> (Vec<(DVec3, DVec3)>, Vec<EeeCandidate>) {
        let e = Emitter::of(light, eps).unwrap();
        let offset = e.direction.dot(e.origin);
        let beyond = |p: DVec3| e.direction.dot(p) - offset > eps;
        let casts = |a: DVec3, b: DVec3| beyond(a) || beyond(b);
        let corners = e.corners();
        let n = corners.len();
        let (mut all, mut stats) = (Vec::new(), VisibilityStats::default());
        let mut vee = Vec::new();
        for (k, &corner) in corners.iter().enumerate() {
            let mut found = Vec::new();
            let family = LineFamily::Point { pos: corner };
            family_boundaries(
                faces,
                occluders,
                &family,
                &casts,
                None,
                0,
                eps,
                &mut all,
                &mut stats,
                Some(&mut found),
            );
            for pair in found {
                vee.push(((k + n - 1) % n, pair));
                vee.push((k, pair));
            }
        }
        let edges: Vec<(DVec3, DVec3)> =
            (0..n).map(|k| (corners[k], corners[(k + 1) % n])).collect();
        for (k, &edge) in edges.iter().enumerate() {
            let mut found = Vec::new();
            vertex_wedges(
                faces, occluders, edge, &beyond, 0, eps, &mut all, &mut stats, &mut found,
            );
            vee.extend(found.into_iter().map(|pair| (k, pair)));
        }
        let casting = |e: Element| match e {
            Element::Edge { instance, .. } => occluders.contains(&(instance as usize)),
            Element::Vertex { .. } => false,
        };
        let named = eee_candidates(faces, &vee)
            .into_iter()
            .filter(|&(k, a, b)| {
                casting(a)
                    && casting(b)
                    && Eee::new(faces, finite(edges[k]), e.direction, [a, b], eps)
                        .is_some_and(|s| !s.windows().is_empty())
            })
            .collect();
        (edges, named)
    }

    #[test]
    fn complete_eee_candidates_hold_every_pair_a_vee_line_names() {
        let [sheet1, sheet2] = skew_sheets();
        let cube = turned_cube();
        let cube_tris = cube_triangles();
        let rect = |w: f64| {
            light(
                LightKind::Rect {
                    width: w,
                    height: w,
                },
                DVec3::new(0.0, 3.0, 0.0),
            )
        };
        let (bars, bars_light) = bars_scene();
        let scenes = [
            (
                prepared_exact(&[square(10.0, 0.0), sheet1.clone(), sheet2]),
                rect(2.0),
            ),
            (
                prepared_exact(&[square(10.0, 0.0), sheet1, (cube, cube_tris)]),
                rect(2.0),
            ),
            (bars, bars_light),
        ];
        let mut named_total = 0;
        for (s, (p, l)) in scenes.iter().enumerate() {
            let occluders: Vec<usize> = (1..p.instances.len()).collect();
            let faces = SceneFaces::new(p, &[0], &occluders, 30.0);
            let (edges, named) = named_candidates(&faces, &occluders, l, EEE_EPS);
            let e = Emitter::of(l, EEE_EPS).unwrap();
            let offset = e.direction.dot(e.origin);
            let beyond = |p: DVec3| e.direction.dot(p) - offset > EEE_EPS;
            let complete: Vec<Vec<(Element, Element)>> = edges
                .iter()
                .map(|&edge| {
                    complete_eee_candidates(
                        &faces,
                        &occluders,
                        finite(edge),
                        e.direction,
                        &|a, b| beyond(a) || beyond(b),
                        EEE_EPS,
                    )
                })
                .collect();
            for &(k, a, b) in &named {
                assert!(
                    complete[k].binary_search(&(a, b)).is_ok(),
                    "scene {s}: ({k}, {a:?}, {b:?}) not in {:?}",
                    complete[k]
                );
            }
            named_total += named.len();
            let all: usize = complete.iter().map(Vec::len).sum();
            assert!(all >= named.len());
        }
        assert!(named_total > 0);
    }
}
