//! Swaths of a hard light: the plane of the family's lines through a silhouette edge, cut by
//! its extremal stabbing lines into pieces of constant visibility, each validated by its
//! midline (the paper's sections 4.2–4.3, for a light with one line per point).
//!
//! Inside the swath plane the problem is 2-D: every face crossing the plane leaves a segment
//! there, the family's lines through the edge are a pencil (parallel, or through the light),
//! and the ESLs along the edge are the lines through the segments' endpoints (an edge of that
//! face crossing the plane: an EE line; a vertex in the plane: a V line) and through their
//! crossings (intersection lines of interpenetrating faces). Between two consecutive ESLs
//! nothing changes, so one midline decides the whole piece: it is cast as an ESL is, a fat
//! ray from the light ([`fatray::cast`]), and must meet the edge before a blocker — the
//! faces crossing the plane do not decide this, since faces within ε of the plane, clusters
//! of faces smaller than ε (multi-faces) and unconnected pieces in ε-contact (blocker fans)
//! leave no segment there — and then lands on the first faces beyond it (found in the
//! plane).
//!
//! The same tracer takes an area light's VE wedge ([`trace_vertex_wedge`]): the lines from
//! the points of an emitter edge through an occluder vertex are a pencil through the vertex
//! in one plane, parameterised along the emitter edge, with the roles swapped — the source
//! varies along the segment and the generator is fixed. In the frame both are lines with
//! their source at τ = −1 and their generator at τ = 0 ([`SwathLines`]), so the segments,
//! ESL clustering, fat-ray validation and midlines are shared; the wedge's own part is the
//! vertex test of its midlines, and its plane segments on both sides of the vertex.

use glam::{DVec2, DVec3};

use super::family::LineFamily;
use super::fatray::{self, Element, FatRay};
use super::silhouette::{classify_vertex, VertexRole};
use super::{FaceRef, SceneFaces, SwathRegion, TracePoint, VisibilityStats};
use crate::geom::Aabb;

/// A segment of a face inside the swath plane.
struct PlaneSegment {
    face: u32,
    q: [DVec2; 2],
    end: [TracePoint; 2],
    /// The segment's range of line parameters s (sorted).
    s_range: [f64; 2],
    /// The face lies within ε of the plane where it meets it (see [`plane_segment`]): the
    /// lines land on it but graze it, so it stops none of them.
    grazing: bool,
}

/// The lines of a swath besides the points of the segment `a`–`b` that parameterise them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SwathLines {
    /// A hard light's family (or an emitter corner's, [`super::area`]) through the points of
    /// an occluder edge: the lines leave the light, meet the edge and land beyond it (EV).
    Light(LineFamily),
    /// The lines from the points of an emitter edge through an occluder vertex: they leave
    /// the emitter, meet the vertex and land beyond it (VE, [`super::area`]).
    ThroughVertex(DVec3),
}

/// How the lines of a swath run in its 2-D frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Pencil {
    /// Parallel lines of this 2-D direction, from their point on the edge.
    Parallel(DVec2),
    /// Lines from the origin (a point light) through the edge's points.
    FromOrigin,
    /// Lines from the edge's points through the origin (a vertex).
    ThroughOrigin,
}

/// The swath's frame: 2-D coordinates in the plane through the edge and the lines.
struct SwathFrame {
    origin: DVec3,
    normal: DVec3,
    u: DVec3,
    w: DVec3,
    a2: DVec2,
    b2: DVec2,
    pencil: Pencil,
}

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

impl SwathFrame {
    fn new(a: DVec3, b: DVec3, lines: &SwathLines) -> Option<SwathFrame> {
        let (origin, normal) = match *lines {
            SwathLines::Light(LineFamily::Parallel { dir }) => (a, (b - a).cross(dir)),
            SwathLines::Light(LineFamily::Point { pos }) | SwathLines::ThroughVertex(pos) => {
                (pos, (a - pos).cross(b - pos))
            }
        };
        let normal = normal.try_normalize()?;
        let u = (b - a).try_normalize()?;
        let w = normal.cross(u);
        let to2 = |x: DVec3| DVec2::new((x - origin).dot(u), (x - origin).dot(w));
        let pencil = match *lines {
            SwathLines::Light(LineFamily::Parallel { dir }) => {
                Pencil::Parallel(DVec2::new(dir.dot(u), dir.dot(w)))
            }
            SwathLines::Light(LineFamily::Point { .. }) => Pencil::FromOrigin,
            SwathLines::ThroughVertex(_) => Pencil::ThroughOrigin,
        };
        Some(SwathFrame {
            origin,
            normal,
            u,
            w,
            a2: to2(a),
            b2: to2(b),
            pencil,
        })
    }

    fn parallel_dir(&self) -> Option<DVec2> {
        match self.pencil {
            Pencil::Parallel(d) => Some(d),
            Pencil::FromOrigin | Pencil::ThroughOrigin => None,
        }
    }

    fn to_2d(&self, x: DVec3) -> DVec2 {
        DVec2::new((x - self.origin).dot(self.u), (x - self.origin).dot(self.w))
    }

    fn to_3d(&self, d: DVec2) -> DVec3 {
        self.u * d.x + self.w * d.y
    }

    fn dist(&self, x: DVec3) -> f64 {
        self.normal.dot(x - self.origin)
    }

    /// The point of line(s) at τ = 0 (on the edge, or the vertex) and its direction of
    /// travel, scaled so that the lines' source (the light, or the edge) is at τ = −1.
    fn line(&self, s: f64) -> (DVec2, DVec2) {
        let e = self.a2 + (self.b2 - self.a2) * s;
        match self.pencil {
            Pencil::Parallel(d) => (e, d),
            Pencil::FromOrigin => (e, e),
            Pencil::ThroughOrigin => (DVec2::ZERO, -e),
        }
    }

    /// The line parameter s of the family's line through `x` (None if undefined).
    fn s_of(&self, x: DVec2) -> Option<f64> {
        // Through the origin either way: the line through x and the origin.
        let dir = self.parallel_dir().unwrap_or(x);
        let den = cross(self.b2 - self.a2, dir);
        if den == 0.0 || !den.is_finite() {
            return None;
        }
        Some(cross(x - self.a2, dir) / den)
    }

    /// World distance along the line per unit of τ at s.
    fn tau_scale(&self, s: f64) -> f64 {
        self.line(s).1.length()
    }
}

/// Where line(s) meets the segment's supporting line: (τ, μ), τ = 0 at the edge, growing
/// along the direction of travel; μ ∈ [0, 1] along the segment.
fn hit(frame: &SwathFrame, seg: &PlaneSegment, s: f64) -> Option<(f64, f64)> {
    let (e, d) = frame.line(s);
    let sv = seg.q[1] - seg.q[0];
    let den = cross(d, sv);
    if den == 0.0 {
        return None;
    }
    let tau = cross(seg.q[0] - e, sv) / den;
    let mu = cross(e - seg.q[0], d) / cross(sv, d);
    Some((tau, mu.clamp(0.0, 1.0)))
}

/// One validated piece of a swath landing on a receiver face.
pub struct SwathPiece {
    pub receiver: FaceRef,
    pub a: TracePoint,
    pub b: TracePoint,
}

/// A candidate ESL of a swath: the line at parameter `s` along the edge, with its native
/// generator besides the edge (`None`: an intersection event, always kept).
struct Event {
    s: f64,
    native: Option<Element>,
    /// The event ends a segment of a receiver face: it cuts the swath whatever its cast
    /// says, so that boundaries end exactly at the receiver's edges (receiver edges are
    /// generators of the boundary on that face).
    receiver_border: bool,
    /// The native's point in the swath frame (a segment endpoint), if not on the edge.
    at: Option<DVec2>,
}

/// The element a segment endpoint lies on (a welded vertex, or an edge crossing the plane).
fn element_of(p: &TracePoint) -> Option<Element> {
    match *p {
        TracePoint::Vertex {
            instance, vertex, ..
        } => Some(Element::Vertex { instance, vertex }),
        TracePoint::Edge { instance, edge, .. } => Some(Element::Edge { instance, edge }),
        TracePoint::Interior(_) => None,
    }
}

/// Processes the swath of silhouette edge `a`–`b` (world, origin-relative; `edge` = its
/// instance and edge id, `a` at the edge's first vertex), whose own faces are `own` (global
/// face ids, excluded). Pushes the validated pieces, and to `esls` the natives (this edge,
/// then the other edge) of every valid VEE line found along the swath (an ESL through a
/// second edge): for an emitter corner's swath, the pairs of occluder edges whose EEE
/// swaths end there ([`super::area`]).
#[allow(clippy::too_many_arguments)]
pub fn trace_swath(
    a: DVec3,
    b: DVec3,
    edge: (u32, u32),
    own: &[u32],
    family: &LineFamily,
    faces: &SceneFaces,
    eps: f64,
    stats: &mut VisibilityStats,
    out: &mut Vec<SwathPiece>,
    esls: &mut Vec<[Element; 2]>,
) {
    let (instance, edge_id) = edge;
    let ends = faces.prepared.instances[instance as usize].topology.edges[edge_id as usize].v;
    let generator = Generator {
        a,
        b,
        lines: SwathLines::Light(*family),
        native: Element::Edge {
            instance,
            edge: edge_id,
        },
        end_natives: ends.map(|vertex| Some(Element::Vertex { instance, vertex })),
        own,
        vertex_wedges: &[],
    };
    trace(&generator, faces, eps, stats, out, esls);
}

/// Processes the VE wedge of emitter edge `a`–`b` and occluder vertex `vertex` (its
/// instance, welded id and position): the lines from the edge's points through the vertex,
/// beyond it. `own` are the vertex's faces (global ids, excluded from the plane's
/// segments) and `wedges` their other two corners each: a line along which they close a
/// full turn around the vertex enters the surface there and bounds nothing (the vertex
/// test). The lines through the edge's ends (VV lines) bound the wedge; inside, it is cut
/// by the lines through the vertex and an occluder edge crossing its plane (VEE) and where
/// the vertex test changes (the lines along the vertex's own faces). Pushes the validated
/// pieces, and to `esls` the natives (the vertex, the edge) of the valid VEE lines.
#[allow(clippy::too_many_arguments)]
pub fn trace_vertex_wedge(
    a: DVec3,
    b: DVec3,
    vertex: (u32, u32, DVec3),
    own: &[u32],
    wedges: &[[DVec3; 2]],
    faces: &SceneFaces,
    eps: f64,
    stats: &mut VisibilityStats,
    out: &mut Vec<SwathPiece>,
    esls: &mut Vec<[Element; 2]>,
) {
    let (instance, v, pos) = vertex;
    let generator = Generator {
        a,
        b,
        lines: SwathLines::ThroughVertex(pos),
        native: Element::Vertex {
            instance,
            vertex: v,
        },
        // The emitter's corners are not scene elements: the wedge's ends are its bounds.
        end_natives: [None, None],
        own,
        vertex_wedges: wedges,
    };
    trace(&generator, faces, eps, stats, out, esls);
}

/// A swath's generator: the segment `a`–`b` its lines are parameterised along (s = 0 at
/// `a`), how they run ([`SwathLines`]), the scene element all of them meet (`native`: the
/// occluder edge of an EV swath, the vertex of a VE wedge), the native generators of the
/// lines through `a` and `b` besides it (`None`: no scene element, always a bound), the
/// faces excluded from the plane's segments, and for a wedge the vertex's face corners.
struct Generator<'a> {
    a: DVec3,
    b: DVec3,
    lines: SwathLines,
    native: Element,
    end_natives: [Option<Element>; 2],
    own: &'a [u32],
    vertex_wedges: &'a [[DVec3; 2]],
}

impl Generator<'_> {
    /// The fat ray of the line at the point `p` of the segment, from the lines' source.
    fn ray(&self, p: DVec3, reach: f64, eps: f64) -> Option<FatRay> {
        match self.lines {
            SwathLines::Light(family) => FatRay::from_light(&family, p, reach, eps),
            SwathLines::ThroughVertex(v) => {
                FatRay::from_light(&LineFamily::Point { pos: p }, v, reach, eps)
            }
        }
    }
}

/// The query regions of a swath, in order: the part between the lines' source and the
/// generator (which may hide the whole generator from the source), then the part beyond it.
/// Together they hold every face the swath's lines can meet.
fn query_parts(
    gen: &Generator,
    frame: &SwathFrame,
    faces: &SceneFaces,
    eps: f64,
) -> [SwathRegion; 2] {
    let (a, b) = (gen.a, gen.b);
    match gen.lines {
        SwathLines::Light(family) => {
            let region = faces.swath_region(a, b, &family, &frame.normal, &frame.origin, eps);
            let travel = frame.w * frame.w.dot(family.dir_at((a + b) * 0.5)).signum();
            [region.side(-travel, a), region.side(travel, a)]
        }
        SwathLines::ThroughVertex(v) => {
            // The triangle from the edge to the vertex, and its mirror cone beyond the
            // vertex: the two wedges of the lines through v between the rays to a and b.
            let family = LineFamily::Point { pos: v };
            let region = faces.swath_region(a, b, &family, &frame.normal, &frame.origin, eps);
            let near = SwathRegion {
                bounds: Aabb::from_points(&[v, a, b]).inflated(eps),
                ..region
            };
            let far_of = |x: DVec3| v + (v - x) * (faces.diagonal / (v - x).length().max(eps));
            let [(ma, pa), (mb, pb)] = region.half_spaces;
            let far = SwathRegion {
                bounds: Aabb::from_points(&[v, far_of(a), far_of(b)]).inflated(eps),
                half_spaces: [(-ma, pa), (-mb, pb)],
                ..region
            };
            [near, far]
        }
    }
}

/// Traces the swath of `gen`: the faces crossing its plane, its candidate ESLs cast and
/// clustered, each piece between two kept ESLs validated by its midline. The natives of
/// the valid ESLs through an edge besides the generator (VEE lines) go to `esls`.
fn trace(
    gen: &Generator,
    faces: &SceneFaces,
    eps: f64,
    stats: &mut VisibilityStats,
    out: &mut Vec<SwathPiece>,
    esls: &mut Vec<[Element; 2]>,
) {
    let own = gen.own;
    // The swath runs from the segment's lexicographically smaller end, so its events
    // cluster (greedily, by s) and cut alike whichever end has the lower vertex id (soup and
    // indexed twins number their vertices differently).
    let lex = |p: DVec3| [p.x, p.y, p.z];
    let mut end_natives = gen.end_natives;
    let (a, b) = if lex(gen.b) < lex(gen.a) {
        end_natives.swap(0, 1);
        (gen.b, gen.a)
    } else {
        (gen.a, gen.b)
    };
    let gen = &Generator { a, b, ..*gen };
    let Some(frame) = SwathFrame::new(a, b, &gen.lines) else {
        return;
    };
    // 1. Faces crossing the swath plane within the pencil of lines: first those between
    // the source and the generator, which may hide the whole generator from the source
    // (then nothing lands and the far side need not be looked at: `hidden_from_light`, a
    // shortcut decided in the plane, not by fat rays), then the far side.
    let parts = query_parts(gen, &frame, faces, eps);
    let mut seen: Vec<u32> = Vec::new();
    let mut segments: Vec<PlaneSegment> = Vec::new();
    for (p, part) in parts.iter().enumerate() {
        let mut found: Vec<u32> = Vec::new();
        faces.bvh.query_where(
            |bounds| part.overlaps(bounds),
            |f| {
                if !own.contains(&f) && seen.binary_search(&f).is_err() {
                    found.push(f);
                }
            },
        );
        found.sort_unstable();
        for &f in &found {
            plane_segments(&frame, faces, f, eps, stats, &mut segments);
        }
        if p + 1 == parts.len() {
            break;
        }
        seen.extend(found);
        seen.sort_unstable();
        if hidden_from_light(&frame, &segments, faces, eps) {
            stats.swaths_hidden += 1;
            stats.swath_candidate_faces += segments.len() as u64;
            return;
        }
    }
    segments.sort_by_key(|s| s.face);
    stats.swath_candidate_faces += segments.len() as u64;

    // 2. Candidate ESLs along the edge: the lines through its ends, through segment
    // endpoints (native generators: the edge and the endpoint's vertex or edge) and through
    // crossings (intersection lines).
    let edge_el = gen.native;
    let mut events: Vec<Event> = end_natives
        .iter()
        .zip([0.0, 1.0])
        .map(|(&native, s)| Event {
            s,
            native,
            receiver_border: false,
            at: None,
        })
        .collect();
    let edge_2d = PlaneSegment {
        face: u32::MAX,
        q: [frame.a2, frame.b2],
        end: [TracePoint::Interior(a), TracePoint::Interior(b)],
        s_range: [0.0, 1.0],
        grazing: false,
    };
    // A wedge: where a line runs along one of the vertex's own faces, the vertex test may
    // change (the line grazes the surface on one side, enters it on the other): a cut.
    for [p, q] in gen.vertex_wedges {
        let (dp, dq) = (frame.dist(*p), frame.dist(*q));
        let along = if dp.abs() <= eps {
            Some(*p)
        } else if dq.abs() <= eps {
            Some(*q)
        } else if (dp > 0.0) != (dq > 0.0) {
            Some(*p + (*q - *p) * (dp / (dp - dq)))
        } else {
            None
        };
        if let Some(s) = along
            .and_then(|x| frame.s_of(frame.to_2d(x)))
            .filter(|s| *s > 0.0 && *s < 1.0)
        {
            events.push(Event {
                s,
                native: None,
                receiver_border: false,
                at: None,
            });
        }
    }
    for seg in &segments {
        for e in 0..2 {
            let s = seg.s_of_end(e, &frame);
            if s > 0.0 && s < 1.0 {
                events.push(Event {
                    s,
                    native: element_of(&seg.end[e]),
                    receiver_border: faces.is_receiver[seg.face as usize],
                    at: Some(seg.q[e]),
                });
            }
        }
        // A face piercing the edge itself (interpenetrating parts): on one side of the
        // crossing it is beyond the edge, on the other it hides it.
        // (A wedge's generator is a vertex, whose own faces are excluded.)
        let pierces_edge = matches!(gen.lines, SwathLines::Light(_))
            .then(|| proper_crossing(seg, &edge_2d, eps))
            .flatten();
        if let Some(x) = pierces_edge {
            if let Some(s) = frame.s_of(x).filter(|s| *s > 0.0 && *s < 1.0) {
                events.push(Event {
                    s,
                    native: None,
                    receiver_border: false,
                    at: None,
                });
                stats.intersection_events += 1;
            }
        }
    }
    // Pairs whose s-ranges overlap (the only ones `proper_crossing` can accept), by a sweep
    // over the segments sorted by where their range starts; each pair is still tested as
    // (lower face index, higher), so the crossing points are the all-pairs loop's exactly.
    let mut by_start: Vec<u32> = (0..segments.len() as u32).collect();
    by_start.sort_by(|&i, &j| {
        let (si, sj) = (&segments[i as usize], &segments[j as usize]);
        si.s_range[0].total_cmp(&sj.s_range[0]).then(i.cmp(&j))
    });
    for (n, &i) in by_start.iter().enumerate() {
        let end = segments[i as usize].s_range[1];
        for &j in &by_start[n + 1..] {
            if segments[j as usize].s_range[0] > end {
                break;
            }
            let (lo, hi) = (i.min(j) as usize, i.max(j) as usize);
            if let Some(x) = proper_crossing(&segments[lo], &segments[hi], eps) {
                if let Some(s) = frame.s_of(x).filter(|s| *s > 0.0 && *s < 1.0) {
                    events.push(Event {
                        s,
                        native: None,
                        receiver_border: false,
                        at: None,
                    });
                    stats.intersection_events += 1;
                }
            }
        }
    }
    events.sort_by(|x, y| x.s.total_cmp(&y.s).then(x.native.cmp(&y.native)));
    // Lines closer than ε over the shaft are one line (the topological criterion): along the
    // edge, ε across the lines is this much s.
    let across = match frame.parallel_dir() {
        Some(d) => cross(frame.b2 - frame.a2, d).abs(),
        None => {
            let far = faces.diagonal / frame.a2.length().min(frame.b2.length()).max(eps);
            cross(frame.b2 - frame.a2, frame.a2.normalize_or_zero()).abs() * (1.0 + far)
        }
    };
    let s_tol = if across > 0.0 { eps / across } else { 1.0 };
    let mut clusters: Vec<Vec<&Event>> = Vec::new();
    for ev in &events {
        match clusters.last_mut() {
            Some(c) if ev.s - c[0].s <= s_tol => c.push(ev),
            _ => clusters.push(vec![ev]),
        }
    }
    // Each cluster's candidates are cast with the fat ray (the combinatorial criterion): a
    // candidate whose natives a kept ESL of the cluster already met is redundant; the others
    // are valid when the cast meets all their natives before a blocker. A cluster with no
    // valid ESL does not cut the swath (nothing changes there) unless it holds an
    // intersection event or the end of a receiver face's segment. The swath's ends always
    // bound it.
    let edge_point = |s: f64| a + (b - a) * s;
    // The edge's ends exactly (not a + (b − a)·1), so the swaths of two edges sharing a
    // vertex cast the same line through it.
    let edge_point_at = |s: f64| {
        if s <= 0.0 {
            a
        } else if s >= 1.0 {
            b
        } else {
            edge_point(s)
        }
    };
    // A swath narrower than ε across its lines (an edge within ε of the lines' direction over
    // its length) is one cluster, its end lines one ESL by the topological criterion. Its
    // lines still bound the shadow of that edge alone, a boundary no neighbouring swath casts
    // (a curved rim of such edges casts its whole shadow outline so), and on a receiver
    // slanted to the lines it lands several ε long: it is one piece between its end lines,
    // decided by its midline (its one cluster always bounds it, so it is not cast).
    let narrow = s_tol >= 1.0 && matches!(gen.lines, SwathLines::Light(_));
    let n_clusters = clusters.len();
    let mut lines: Vec<(f64, usize)> = Vec::new(); // (s, events)
    let cast = if narrow {
        &clusters[..0]
    } else {
        &clusters[..]
    };
    for (ci, cluster) in cast.iter().enumerate() {
        let mut kept: Vec<fatray::Cast> = Vec::new();
        let mut unconditional = false;
        for ev in cluster {
            unconditional |= ev.receiver_border;
            let Some(x) = ev.native else {
                unconditional = true;
                continue;
            };
            let natives = [edge_el, x];
            stats.esl_candidates += 1;
            if kept.iter().any(|c| natives.iter().all(|n| c.met(n, faces))) {
                stats.esls_redundant += 1;
                // Within ε of a kept line that met both: a VEE line too.
                if matches!(x, Element::Edge { .. }) {
                    esls.push(natives);
                }
                continue;
            }
            if hidden_in_plane(&frame, &segments, faces, ev, s_tol, eps) {
                stats.esls_invalid += 1;
                stats.esls_hidden_in_plane += 1;
                continue;
            }
            let Some(ray) = gen.ray(edge_point(ev.s), faces.diagonal, eps) else {
                // No line (the edge point is at a point light): kept as it is.
                stats.esls += 1;
                unconditional = true;
                continue;
            };
            let (c, k) = fatray::cast(faces, &ray);
            stats.fat_rays_cast += 1;
            stats.multi_faces += k.multi_faces as u64;
            stats.multi_face_blocks += k.multi_face_blocks as u64;
            stats.blocker_fans += k.blocker_fans as u64;
            if natives.iter().all(|n| c.met(n, faces)) {
                if degenerate(&c, &natives, faces) {
                    stats.degenerate_esls += 1;
                } else {
                    stats.esls += 1;
                }
                if matches!(x, Element::Edge { .. }) {
                    esls.push(natives);
                }
                kept.push(c);
            } else {
                stats.esls_invalid += 1;
            }
        }
        if unconditional || !kept.is_empty() || ci == 0 || ci + 1 == n_clusters {
            lines.push((cluster[0].s, cluster.len()));
        } else {
            stats.esl_cuts_dropped += 1;
        }
    }
    if narrow {
        lines = vec![(0.0, events.len()), (1.0, 0)];
    } else if let Some(last) = lines.last_mut() {
        last.0 = 1.0;
    }

    // 3. Validate each piece by its midline: the fat ray from the source along the line at
    // the piece's middle s must meet the generator before a blocker (the ESL criterion with
    // the generator as the only native, [`midline_blocked`]); the faces crossing the swath
    // plane then say where the piece lands. The midlines come in increasing s: the
    // segments whose range meets the current piece are kept in `active` (entered by range
    // start, left once their range ends). Hits are sorted with the segment index as
    // tie-break, so the order they are found in is moot.
    let (mut next, mut active) = (0usize, Vec::<u32>::new());
    // Where the first receiver beyond the edge may change: the ends of receiver segments.
    // The ε-merge of step 2 decides visibility once per piece, but it must not decide where
    // the piece lands: a piece ε wide across the shaft can cross several receiver faces
    // (a pipe's facets seen nearly edge-on), and a single midline would land it on one of
    // them only, leaving the others' long faces unsplit and wrongly shaded.
    let receiver_ends: Vec<f64> = events
        .iter()
        .filter(|ev| ev.receiver_border)
        .map(|ev| ev.s)
        .collect();
    let mut next_end = 0usize;
    // Landing cuts closer than this are one (the refacet merge tolerance, ε/100, across the
    // shaft): pieces narrower would be merged away there anyway.
    let cut_tol = 0.01 * s_tol;
    // Per receiver face, its latest piece in `out`: consecutive pieces on one face are
    // collinear (the swath plane meets the face in one line) and share their end exactly
    // (both computed from the same segment at the same s), so they are one segment. The cut
    // between them is an ESL for other faces; on this one it would only be a vertex in the
    // middle of a straight boundary (two more output triangles each).
    let mut latest: Vec<(FaceRef, usize)> = Vec::new();
    let (first_piece, counted) = (out.len(), (stats.swaths, stats.collinear_pieces_merged));
    for pair in lines.windows(2) {
        let (s0, s1) = (pair[0].0, pair[1].0);
        if s1 - s0 <= s_tol && !narrow {
            continue;
        }
        let sm = 0.5 * (s0 + s1);
        while next < by_start.len() && segments[by_start[next] as usize].s_range[0] <= s1 {
            active.push(by_start[next]);
            next += 1;
        }
        active.retain(|&k| segments[k as usize].s_range[1] >= s0);
        let holds = |k: usize, s: f64| {
            let r = segments[k].s_range;
            r[0] <= s && s <= r[1]
        };
        // Where line(s) meets segment k, as a distance along the line from the edge (None:
        // no meeting, or behind a point light: not between it and anything).
        let along_at = |k: usize, s: f64| -> Option<f64> {
            let (tau, _) = hit(&frame, &segments[k], s)?;
            if frame.parallel_dir().is_none() && tau <= -1.0 {
                return None;
            }
            Some(tau * frame.tau_scale(s))
        };
        // Whether an occluder's segment crosses the midline more than ε before the
        // generator, only counted against the cast's decision: the faces crossing the plane
        // see no face lying within ε of it, no cluster of faces smaller than ε, no fan of
        // unconnected pieces, and not whether the line passes within ε of that face's
        // generator edge.
        let crossed_before = active.iter().any(|&k| {
            let k = k as usize;
            holds(k, sm)
                && segments[k].occludes(faces)
                && along_at(k, sm).is_some_and(|along| along < -eps)
        });
        stats.midlines_cast += 1;
        let mut blocked = midline_blocked(gen, edge_point(sm), faces, eps, stats);
        match (crossed_before, blocked) {
            (true, false) => stats.midlines_passed_crossed += 1,
            (false, true) => stats.midlines_blocked_off_plane += 1,
            _ => {}
        }
        if let SwathLines::ThroughVertex(v) = gen.lines {
            // The midline enters the surface at the vertex: no event along this piece.
            let dir = frame.to_3d(frame.line(sm).1);
            blocked |= classify_vertex(v, gen.vertex_wedges, dir) == VertexRole::Blocker;
        }
        if blocked {
            stats.swaths_blocked += 1;
            continue;
        }
        // The piece is seen from the light; it lands, between consecutive receiver ends,
        // on the first faces beyond the edge.
        while next_end < receiver_ends.len() && receiver_ends[next_end] <= s0 + cut_tol {
            next_end += 1;
        }
        let mut cuts = vec![s0];
        while next_end < receiver_ends.len() && receiver_ends[next_end] < s1 - cut_tol {
            let t = receiver_ends[next_end];
            if t - cuts[cuts.len() - 1] > cut_tol {
                cuts.push(t);
            }
            next_end += 1;
        }
        cuts.push(s1);
        let mut landed = false;
        for sub in cuts.windows(2) {
            let (t0, t1) = (sub[0], sub[1]);
            let tm = 0.5 * (t0 + t1);
            let mut hits: Vec<(f64, usize)> = active
                .iter()
                .map(|&k| k as usize)
                .filter(|&k| holds(k, tm))
                .filter_map(|k| along_at(k, tm).map(|along| (along, k)))
                .filter(|(along, _)| *along >= -eps)
                .collect();
            hits.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            // The first occluder stops the lines, but faces within ε beyond it are touched,
            // not hidden (the same surface: a double-sided sheet's coincident twin, a face
            // in contact): they receive the piece too.
            let mut stop_at: Option<f64> = None;
            for (along, k) in hits {
                if stop_at.is_some_and(|stop| along > stop) {
                    break;
                }
                let seg = &segments[k];
                let f = seg.face as usize;
                if faces.is_receiver[f] {
                    // The piece's ends on this segment: at the piece's own ends (ESLs, merged
                    // within s_tol) an endpoint of the segment within s_tol is used exactly;
                    // at a landing cut (another receiver's end) only one within `cut_tol`.
                    let end = |s: f64| -> Option<TracePoint> {
                        // A narrow swath's ends are its edge's end lines, not merged ESLs.
                        let snap = if (s == s0 || s == s1) && !narrow {
                            s_tol
                        } else {
                            cut_tol
                        };
                        // Of two ends (a segment shorter than the tolerance), the nearer,
                        // whatever the face's corner order made first (ties: the
                        // lexicographically smaller point).
                        let lex = |p: DVec3| [p.x, p.y, p.z];
                        let near = (0..2)
                            .map(|e| ((seg.s_of_end(e, &frame) - s).abs(), e))
                            .filter(|(d, _)| *d <= snap)
                            .min_by(|x, y| {
                                x.0.total_cmp(&y.0).then_with(|| {
                                    let (px, py) =
                                        (seg.end[x.1].position(), seg.end[y.1].position());
                                    lex(px)
                                        .partial_cmp(&lex(py))
                                        .unwrap_or(std::cmp::Ordering::Equal)
                                })
                            });
                        if let Some((_, e)) = near {
                            return Some(seg.end[e].clone());
                        }
                        let (_, mu) = hit(&frame, seg, s)?;
                        let p0 = seg.end[0].position();
                        let p1 = seg.end[1].position();
                        let along_segment = p0 + (p1 - p0) * mu;
                        Some(TracePoint::Interior(
                            line_meets_face(
                                frame.to_3d(frame.line(s).1),
                                &faces.tris[f],
                                edge_point_at(s),
                            )
                            .filter(|x| (*x - along_segment).length() <= eps)
                            .unwrap_or(along_segment),
                        ))
                    };
                    if let (Some(pa), Some(pb)) = (end(t0), end(t1)) {
                        if pa != pb {
                            push_piece(out, &mut latest, faces.faces[f], pa, pb, stats);
                            landed = true;
                        }
                    }
                }
                if seg.occludes(faces) && stop_at.is_none() {
                    stop_at = Some(along + eps);
                }
            }
        }
        if !landed {
            stats.swaths_unlanded += 1;
        }
    }
    // A narrow swath landing shorter than ε in all is a shadow feature under ε on its
    // receivers too (an edge shorter than ε, a part smaller than ε): merged away, as
    // ε-visibility merges small features. Only a receiver slanted to the lines (or a
    // chain of such edges along the light) draws it out to a boundary worth drawing.
    if narrow {
        let landed: f64 = out[first_piece..]
            .iter()
            .map(|p| (p.b.position() - p.a.position()).length())
            .sum();
        if landed < eps {
            (stats.swaths, stats.collinear_pieces_merged) = counted;
            out.truncate(first_piece);
        }
    }
}

/// Appends the piece `pa`–`pb` on `receiver`, or extends the face's latest piece when it
/// ends where this one starts (see step 3 of [`trace_swath`]).
fn push_piece(
    out: &mut Vec<SwathPiece>,
    latest: &mut Vec<(FaceRef, usize)>,
    receiver: FaceRef,
    pa: TracePoint,
    pb: TracePoint,
    stats: &mut VisibilityStats,
) {
    stats.swaths += 1;
    match latest.iter_mut().find(|(r, _)| *r == receiver) {
        Some((_, i)) if matches!(out[*i].b, TracePoint::Interior(_)) && out[*i].b == pa => {
            out[*i].b = pb;
            stats.collinear_pieces_merged += 1;
        }
        Some((_, i)) => {
            *i = out.len();
            out.push(SwathPiece {
                receiver,
                a: pa,
                b: pb,
            });
        }
        None => {
            latest.push((receiver, out.len()));
            out.push(SwathPiece {
                receiver,
                a: pa,
                b: pb,
            });
        }
    }
}

/// Where the line through `x` along `dir` (the swath's line there) meets the plane of the triangle `tri` (None when the
/// line runs along the plane). A piece of a swath lands where its end lines meet the
/// receiver exactly: its segment in the swath plane took the receiver's corners within ε of
/// the plane as on it, and the piece's ends interpolated along that segment would miss, by
/// up to ε, the same line's point on the same face where the neighbouring edge's swath ends
/// (an extra vertex and a sliver on each side, more of them as ε grows).
fn line_meets_face(dir: DVec3, tri: &[DVec3; 3], x: DVec3) -> Option<DVec3> {
    let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    let den = n.dot(dir);
    // Along the plane (to rounding): no single point.
    if den.abs() <= 1e-12 * n.length() * dir.length() || !den.is_finite() {
        return None;
    }
    let p = x + dir * (n.dot(tri[0] - x) / den);
    p.is_finite().then_some(p)
}

/// Whether the midline through `p` (a point of the generator segment, s = `s`) is blocked
/// before the generator: the fat ray from the source along the line there (radius ε) is
/// cast as an ESL's is, and the midline passes when the cast meets the generator (the
/// silhouette edge, or the wedge's vertex) before its blocker, or at the blocker's depth
/// within ε (the edge is then in contact with it, as an edge resting on the ground). Any
/// blocker of the cast counts: a full stab, an edge or vertex blocker, a multi-face, a
/// blocker fan. The cast ends 2ε past the generator (nothing farther changes whether it
/// was met).
fn midline_blocked(
    gen: &Generator,
    p: DVec3,
    faces: &SceneFaces,
    eps: f64,
    stats: &mut VisibilityStats,
) -> bool {
    let Some(mut ray) = gen.ray(p, faces.diagonal, eps) else {
        // The generator point is at the source: nothing lies between them.
        return false;
    };
    let target = match gen.lines {
        SwathLines::Light(_) => p,
        SwathLines::ThroughVertex(v) => v,
    };
    ray.t_max = ray.t_max.min(ray.line.param(target) + 2.0 * eps);
    let (c, _) = fatray::cast(faces, &ray);
    stats.midline_fat_rays += 1;
    if c.met(&gen.native, faces) {
        return false;
    }
    match c.blocker.as_ref().map(|b| b.kind) {
        Some(fatray::BlockerKind::MultiFace) => stats.midlines_blocked_multi_face += 1,
        Some(fatray::BlockerKind::BlockerFan) => stats.midlines_blocked_fan += 1,
        _ => {}
    }
    true
}

/// Is every line of the swath (every s in [0, 1]) stopped by an occluder segment before it
/// reaches the edge? Then the swath casts nothing, and no ESL or midline is cast for it.
/// This is the one in-plane decision left: a midline's fat ray through such a face's
/// interior is blocked unless it passes within ε of a generator edge or vertex of that face
/// (a fold grazing the lines near a terminator), which this does not see. Measured with the
/// swaths cast instead (bench sun, `--ground-plane`): bunny 5,145 → 5,231 pieces landed
/// (78,496 → 78,698 output triangles) for 6,446 → 18,201 midline casts; 2CylinderEngine
/// 18,440 → 18,470 pieces for 26,896 → 138,706 casts. Decided per segment in closed form,
/// with a margin: the set of s where it is more than 2ε before the edge (and, for a point
/// light, not behind the light) is an interval, since τ is affine (parallel lines) or a
/// ratio of affine functions of s (lines through the light) over the segment's range; the
/// intervals must cover [0, 1]. Segments nearly parallel to the lines are not used.
fn hidden_from_light(
    frame: &SwathFrame,
    segments: &[PlaneSegment],
    faces: &SceneFaces,
    eps: f64,
) -> bool {
    // |sin| between a segment and the lines below this: its τ is too ill-conditioned to use.
    const MIN_SIN: f64 = 1e-3;
    let edge = frame.b2 - frame.a2;
    // Point light: world distance along a line per unit τ is |e(s)| ≥ the light's distance
    // to the edge's line.
    let scale_min = match frame.parallel_dir() {
        Some(d) => d.length(),
        None => cross(edge, frame.a2).abs() / edge.length(),
    };
    if !(scale_min > 0.0) {
        return false;
    }
    let tau_max = -2.0 * eps / scale_min;
    // Behind a point light (τ ≤ −1) a segment blocks nothing.
    let tau_min = -1.0 + 1e-9;
    let mut covered: Vec<(f64, f64)> = Vec::new();
    for seg in segments {
        if !seg.occludes(faces) {
            continue;
        }
        let (mut lo, mut hi) = (seg.s_range[0].max(0.0), seg.s_range[1].min(1.0));
        if !(lo <= hi) {
            continue;
        }
        let sv = seg.q[1] - seg.q[0];
        // τ(s) = N(s) / D(s), N and D affine in s.
        let n_at = |s: f64| cross(seg.q[0] - frame.line(s).0, sv);
        let d_at = |s: f64| cross(frame.line(s).1, sv);
        let (d_lo, d_hi) = (d_at(lo), d_at(hi));
        let well_posed =
            |s: f64, d: f64| d.abs() > MIN_SIN * frame.line(s).1.length() * sv.length();
        if !(well_posed(lo, d_lo) && well_posed(hi, d_hi)) || d_lo.signum() != d_hi.signum() {
            continue;
        }
        // τ(s) < c ⟺ sign(D) · (N(s) − c D(s)) < 0: keep the s in [lo, hi] where the affine
        // g(s) = sign(D) · (N(s) − c D(s)) has sign `want`.
        let sd = d_lo.signum();
        let mut keep = |c: f64, want: f64| {
            let g = |s: f64| sd * (n_at(s) - c * d_at(s)) * want;
            let (g0, g1) = (g(lo), g(hi));
            match (g0 < 0.0, g1 < 0.0) {
                (true, true) => true,
                (false, false) => false,
                (true, false) => {
                    hi = lo + (hi - lo) * g0 / (g0 - g1);
                    true
                }
                (false, true) => {
                    lo = lo + (hi - lo) * g0 / (g0 - g1);
                    true
                }
            }
        };
        if !keep(tau_max, 1.0) {
            continue;
        }
        if frame.parallel_dir().is_none() && !keep(tau_min, -1.0) {
            continue;
        }
        if lo <= hi {
            covered.push((lo, hi));
        }
    }
    covered.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut reach = 0.0;
    for (lo, hi) in covered {
        if lo > reach {
            return false;
        }
        reach = f64::max(reach, hi);
        if reach >= 1.0 {
            return true;
        }
    }
    false
}

/// Whether the candidate ESL at `ev` is certainly invalid by the faces crossing the swath
/// plane: an occluder's segment crosses its line more than ε (along the line) before the
/// farther of the edge and the native point (which the fat ray then cannot reach), away
/// from the segment's ends (by the topological tolerance
/// `s_tol`, ε across the shaft), so the line passes through that face's interior. Such a
/// candidate's fat ray would be stopped there; it is counted invalid without casting.
fn hidden_in_plane(
    frame: &SwathFrame,
    segments: &[PlaneSegment],
    faces: &SceneFaces,
    ev: &Event,
    s_tol: f64,
    eps: f64,
) -> bool {
    let (e, d) = frame.line(ev.s);
    let scale = frame.tau_scale(ev.s);
    let tau_native = ev
        .at
        .map(|q| (q - e).dot(d) / d.length_squared())
        .unwrap_or(0.0)
        .max(0.0);
    segments.iter().any(|seg| {
        if !seg.occludes(faces) || ev.s < seg.s_range[0] + s_tol || ev.s > seg.s_range[1] - s_tol {
            return false;
        }
        let Some((tau, _)) = hit(frame, seg, ev.s) else {
            return false;
        };
        // Behind a point light: not between it and anything.
        if frame.parallel_dir().is_none() && tau <= -1.0 {
            return false;
        }
        (tau - tau_native) * scale < -eps
    })
}

/// A valid ESL is degenerate when its cast met generators beyond its natives (and the
/// natives' own vertices): several events within ε on one line.
fn degenerate(c: &fatray::Cast, natives: &[Element], faces: &SceneFaces) -> bool {
    let own = |e: &Element| {
        natives.iter().any(|n| {
            n == e
                || match (*n, *e) {
                    (
                        Element::Edge { instance, edge },
                        Element::Vertex {
                            instance: vi,
                            vertex,
                        },
                    ) => {
                        instance == vi
                            && faces.prepared.instances[instance as usize].topology.edges
                                [edge as usize]
                                .v
                                .contains(&vertex)
                    }
                    _ => false,
                }
        })
    };
    c.stabbed.iter().any(|(e, _)| !own(e))
}

impl PlaneSegment {
    /// Whether the face stops the lines that meet it (an occluder not grazing the plane).
    fn occludes(&self, faces: &SceneFaces) -> bool {
        !self.grazing && faces.is_occluder[self.face as usize]
    }

    fn s_of_end(&self, e: usize, frame: &SwathFrame) -> f64 {
        frame.s_of(self.q[e]).unwrap_or(f64::NAN)
    }
}

/// The crossing of two segments' interiors (not at an endpoint), if they properly cross.
/// Segments whose ends all lie within `eps` of the other's line (a face lying along a
/// silhouette edge, as a ground under a box resting on it) are in contact, not crossing:
/// where rounding makes their lines cross is not geometry.
fn proper_crossing(a: &PlaneSegment, b: &PlaneSegment, eps: f64) -> Option<DVec2> {
    if a.s_range[1] < b.s_range[0] || b.s_range[1] < a.s_range[0] {
        return None;
    }
    let (p, r) = (a.q[0], a.q[1] - a.q[0]);
    let (q, s) = (b.q[0], b.q[1] - b.q[0]);
    let den = cross(r, s);
    if den == 0.0 {
        return None;
    }
    let near_line = |x: &PlaneSegment, o: DVec2, dir: DVec2| {
        x.q.iter()
            .all(|&e| cross(dir, e - o).abs() <= eps * dir.length())
    };
    if near_line(a, q, s) && near_line(b, p, r) {
        return None;
    }
    let t = cross(q - p, s) / den;
    let u = cross(q - p, r) / den;
    // Strictly inside both: shared endpoints of neighbouring faces are not crossings.
    const INTERIOR: f64 = 1e-9;
    if t > INTERIOR && t < 1.0 - INTERIOR && u > INTERIOR && u < 1.0 - INTERIOR {
        Some(p + r * t)
    } else {
        None
    }
}

/// The segment face `f` leaves in the swath plane. Vertices within `eps` of the plane are
/// on it (so neighbouring faces decide alike); a face entirely within ε of the plane is
/// edge-on to the light and blocks nothing, and one touching it along an edge or at a vertex
/// grazes the lines there. But the snap moves where the plane crosses a face by up to
/// ε / sin θ on the face (θ the angle between them): a face nearly parallel to the plane (a
/// sliver near edge-on to the light, [`GRAZING_SIN`]) that the plane crosses exactly (its
/// corners on the plane only to rounding) keeps that exact segment, grazing: the lines land
/// there and it stops none (the spider soup's faces 176 and 277, each in the shadow of its
/// neighbour folded over it, lost that boundary so and took one value).
fn plane_segment(
    frame: &SwathFrame,
    faces: &SceneFaces,
    f: u32,
    eps: f64,
    stats: &mut VisibilityStats,
) -> Option<PlaneSegment> {
    let tri = &faces.tris[f as usize];
    let d = tri.map(|p| frame.dist(p));
    let (ends, grazing) = match segment_ends(faces, f, &d, eps) {
        Crossing::Apart => return None,
        Crossing::Crosses(ends) => (ends, false),
        snapped => {
            if matches!(snapped, Crossing::Coplanar) {
                stats.coplanar_faces += 1;
            } else {
                stats.touching_faces += 1;
            }
            let normal = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
            if normal.cross(frame.normal).length() >= GRAZING_SIN {
                return None;
            }
            let slack = 1e-9
                * tri
                    .iter()
                    .map(|p| (*p - frame.origin).length())
                    .fold(0.0, f64::max);
            let Crossing::Crosses(ends) = segment_ends(faces, f, &d, slack) else {
                return None;
            };
            // Shorter than ε, it is within ε of the snap's contact anyway.
            if (ends[1].position() - ends[0].position()).length() <= eps {
                return None;
            }
            (ends, true)
        }
    };
    let q = [
        frame.to_2d(ends[0].position()),
        frame.to_2d(ends[1].position()),
    ];
    if q[0] == q[1] {
        return None;
    }
    let [e0, e1] = ends;
    Some(PlaneSegment {
        face: f,
        q,
        end: [e0, e1],
        s_range: [f64::NAN; 2],
        grazing,
    })
}

/// Below this sine of its angle to the swath plane a face the ε-snap leaves touching or
/// coplanar keeps its exact segment ([`plane_segment`]): the snap would move the boundary on
/// it by more than 4ε. Steeper faces keep the snap: every such face kept made the
/// dandelion's output 2.8× (71,273 → 202,438 triangles at ε_rel 1e-4), and 0.5 made the
/// bunny's grow with ε (82,074 → 84,677 from 1e-4 to 1e-3); 0.25 costs 2–6% more triangles.
const GRAZING_SIN: f64 = 0.25;

/// How a face with corner distances `d` meets a plane, corners within `tol` on it.
enum Crossing {
    /// Every corner on the plane.
    Coplanar,
    /// Corners on the plane, the others on one side: the face touches it along an edge or
    /// at a vertex.
    Touching,
    /// No corner on the plane, all on one side.
    Apart,
    /// The plane crosses the face between these points.
    Crosses([TracePoint; 2]),
}

fn segment_ends(faces: &SceneFaces, f: u32, d: &[f64; 3], tol: f64) -> Crossing {
    let on = d.map(|x| x.abs() <= tol);
    let n_on = on.iter().filter(|o| **o).count();
    if n_on == 3 {
        return Crossing::Coplanar;
    }
    // A face touching the plane along an edge (third vertex off it) or at one vertex only
    // grazes the lines there: neither a blocker nor a place they land.
    let above = d.iter().zip(&on).any(|(x, o)| !o && *x > 0.0);
    let below = d.iter().zip(&on).any(|(x, o)| !o && *x < 0.0);
    if !(above && below) {
        return if n_on > 0 {
            Crossing::Touching
        } else {
            Crossing::Apart
        };
    }
    let mut ends: Vec<TracePoint> = Vec::with_capacity(2);
    for (k, _) in on.iter().enumerate().filter(|(_, o)| **o) {
        ends.push(faces.vertex_point(f, k));
    }
    for k in 0..3 {
        let j = (k + 1) % 3;
        if !on[k] && !on[j] && (d[k] > 0.0) != (d[j] > 0.0) {
            ends.push(faces.edge_point(f, k, d[k], d[j]));
        }
    }
    match <[TracePoint; 2]>::try_from(ends) {
        Ok(ends) => Crossing::Crosses(ends),
        Err(_) => Crossing::Apart,
    }
}

/// The segments face `f` leaves in the swath plane where the swath's lines run (see
/// [`plane_segment`]), with their ranges of s, appended to `out`. Lines through a point
/// (the light, or a wedge's vertex) have a parameter s that jumps through infinity across
/// the line through that point parallel to the edge: a point light's lines lie beyond it
/// (the part behind is dropped), a wedge's lines on both sides (the part between the
/// emitter edge and the vertex, which may block, and the part beyond the vertex, where they
/// land), so a face crossing it leaves one segment on each side.
fn plane_segments(
    frame: &SwathFrame,
    faces: &SceneFaces,
    f: u32,
    eps: f64,
    stats: &mut VisibilityStats,
    out: &mut Vec<PlaneSegment>,
) {
    let Some(seg) = plane_segment(frame, faces, f, eps, stats) else {
        return;
    };
    let sides: &[f64] = match frame.pencil {
        Pencil::Parallel(_) => {
            push_with_range(frame, seg, out);
            return;
        }
        Pencil::FromOrigin => &[1.0],
        Pencil::ThroughOrigin => &[1.0, -1.0],
    };
    let e = frame.b2 - frame.a2;
    let sigma = cross(e, frame.a2).signum() / e.length();
    let min_front = eps.max(1e-12 * (frame.a2.length() + frame.b2.length()));
    for &side in sides {
        // Positive on the edge's side of the line through the origin (side 1), on the
        // other for side −1.
        let front = |x: DVec2| side * sigma * cross(e, x);
        let (mut q, mut ends) = (seg.q, seg.end.clone());
        let (f0, f1) = (front(q[0]), front(q[1]));
        if f0 <= min_front && f1 <= min_front {
            continue;
        }
        if f0 <= min_front || f1 <= min_front {
            let (behind, ahead) = if f0 <= min_front { (0, 1) } else { (1, 0) };
            let t = (front(q[ahead]) - min_front) / (front(q[ahead]) - front(q[behind]));
            let p3 =
                ends[ahead].position() + (ends[behind].position() - ends[ahead].position()) * t;
            q[behind] = q[ahead] + (q[behind] - q[ahead]) * t;
            ends[behind] = TracePoint::Interior(p3);
        }
        push_with_range(
            frame,
            PlaneSegment {
                face: f,
                q,
                end: ends,
                s_range: [f64::NAN; 2],
                grazing: seg.grazing,
            },
            out,
        );
    }
}

/// Appends `seg` with its range of s, if that meets [0, 1].
fn push_with_range(frame: &SwathFrame, mut seg: PlaneSegment, out: &mut Vec<PlaneSegment>) {
    let (Some(s0), Some(s1)) = (frame.s_of(seg.q[0]), frame.s_of(seg.q[1])) else {
        return;
    };
    if !(s0.is_finite() && s1.is_finite()) {
        return;
    }
    seg.s_range = [s0.min(s1), s0.max(s1)];
    if seg.s_range[1] < 0.0 || seg.s_range[0] > 1.0 {
        return;
    }
    out.push(seg);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{prepare_instance, prepared_exact, Prepared};

    /// The pieces of the swath of the occluder edge from (0, 1, 0) to (1, 1, 0) under a sun
    /// straight down, over receivers that put events 0.6 s-tolerances apart along it (so
    /// greedy clustering from either end cuts at different places); the occluder's vertices
    /// listed forwards or backwards (which end has the lower id). Piece ends by position.
    fn pieces_along_the_edge(backwards: bool) -> Vec<[[i64; 3]; 2]> {
        let eps = 0.01;
        let mut quad = vec![
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(0.0, 1.0, 1.0),
        ];
        let mut quad_tris = vec![[0, 1, 2], [0, 2, 3]];
        if backwards {
            quad.reverse();
            quad_tris = vec![[3, 2, 1], [3, 1, 0]];
        }
        let (mut ground, mut ground_tris) = (Vec::new(), Vec::new());
        for i in 0..4 {
            let x = 0.3 + 0.006 * i as f64;
            let n = ground.len() as u32;
            ground.extend([
                DVec3::new(x, 0.0, -0.5),
                DVec3::new(x, 0.0, 0.5),
                DVec3::new(x - 0.5, 0.0, 0.0),
            ]);
            ground_tris.push([n, n + 1, n + 2]);
        }
        let prepared = Prepared {
            instances: vec![
                prepare_instance(&quad, &quad_tris, 0.0),
                prepare_instance(&ground, &ground_tris, 0.0),
            ],
            ..Default::default()
        };
        let faces = SceneFaces::new(&prepared, &[1], &[0], 10.0);
        let mesh = &prepared.instances[0];
        let e = (0..mesh.topology.edges.len() as u32)
            .find(|&e| {
                let v = mesh.topology.edges[e as usize].v;
                let p = v.map(|v| mesh.weld.positions[v as usize]);
                p[0].z == 0.0 && p[1].z == 0.0
            })
            .expect("the edge along z = 0");
        let v = mesh.topology.edges[e as usize].v;
        let own: Vec<u32> = mesh
            .topology
            .faces_of_edge(e)
            .iter()
            .filter_map(|&f| {
                faces
                    .faces
                    .binary_search(&FaceRef {
                        instance: 0,
                        face: f,
                    })
                    .ok()
            })
            .map(|g| g as u32)
            .collect();
        let family = LineFamily::Parallel {
            dir: DVec3::new(0.0, -1.0, 0.0),
        };
        let (mut stats, mut out) = (VisibilityStats::default(), Vec::new());
        trace_swath(
            mesh.weld.positions[v[0] as usize],
            mesh.weld.positions[v[1] as usize],
            (0, e),
            &own,
            &family,
            &faces,
            eps,
            &mut stats,
            &mut out,
            &mut Vec::new(),
        );
        let key = |p: &TracePoint| p.position().to_array().map(|x| (x * 1e9).round() as i64);
        let mut ends: Vec<[[i64; 3]; 2]> = out
            .iter()
            .map(|p| {
                let mut e = [key(&p.a), key(&p.b)];
                e.sort();
                e
            })
            .collect();
        ends.sort();
        ends
    }

    #[test]
    fn a_swath_does_not_depend_on_which_end_has_the_lower_vertex_id() {
        let forwards = pieces_along_the_edge(false);
        assert!(!forwards.is_empty());
        assert_eq!(forwards, pieces_along_the_edge(true));
    }

    fn seg(p: [f64; 2], q: [f64; 2]) -> PlaneSegment {
        let (p, q) = (DVec2::from(p), DVec2::from(q));
        PlaneSegment {
            face: 0,
            q: [p, q],
            end: [
                TracePoint::Interior(p.extend(0.0)),
                TracePoint::Interior(q.extend(0.0)),
            ],
            s_range: [p.x.min(q.x), p.x.max(q.x)],
            grazing: false,
        }
    }

    /// A segment along a silhouette edge (a ground under a box resting on it): rounding
    /// tilts it by an ulp, and its line crosses the edge's anywhere; that is contact, at
    /// every scale, not an intersection event.
    #[test]
    fn segments_within_eps_of_each_other_do_not_cross() {
        for k in [1e-6, 1.0, 1e6] {
            let eps = 1e-3 * k;
            let edge = seg([0.0, 0.0], [k, 0.0]);
            let along = seg([-0.25 * k, -2e-16 * k], [0.75 * k, 2e-16 * k]);
            assert!(proper_crossing(&along, &edge, eps).is_none(), "scale {k}");
            assert!(proper_crossing(&edge, &along, eps).is_none(), "scale {k}");
            // A face really piercing the edge still makes one, at the crossing.
            let across = seg([0.25 * k, -0.5 * k], [0.75 * k, 0.5 * k]);
            let x = proper_crossing(&across, &edge, eps).expect("crossing");
            assert!(
                (x - DVec2::new(0.5 * k, 0.0)).length() <= 1e-12 * k,
                "scale {k}"
            );
            // So does one ending within ε of the edge's line, beyond it.
            let grazing = seg([0.25 * k, -0.5e-3 * k], [0.75 * k, 0.5 * k]);
            assert!(proper_crossing(&grazing, &edge, eps).is_some(), "scale {k}");
        }
    }

    const EPS: f64 = 0.01;

    type Mesh = (Vec<DVec3>, Vec<[u32; 3]>);

    /// The swath of the edge x = 1 (z from 0 to 1) of a unit quad at y = 1 (instance 0)
    /// under a sun straight down, over `others` (instances 1, 2, …), with the given receiver
    /// and occluder instances: its pieces and the counters.
    fn quad_edge_swath(
        others: &[Mesh],
        receivers: &[usize],
        occluders: &[usize],
    ) -> (Vec<SwathPiece>, VisibilityStats) {
        let v = DVec3::new;
        let occluder = [v(0., 1., 0.), v(1., 1., 0.), v(1., 1., 1.), v(0., 1., 1.)];
        let mut meshes = vec![(occluder.to_vec(), vec![[0, 1, 2], [0, 2, 3]])];
        meshes.extend(others.iter().cloned());
        let prepared = prepared_exact(&meshes);
        let faces = SceneFaces::new(&prepared, receivers, occluders, 10.0);
        let mesh = &prepared.instances[0];
        let at = |w: u32| mesh.weld.positions[w as usize];
        let e = (0..mesh.topology.edges.len() as u32)
            .find(|&e| {
                mesh.topology.edges[e as usize]
                    .v
                    .map(at)
                    .iter()
                    .all(|p| p.x == 1.0)
            })
            .expect("the edge x = 1");
        let [p, q] = mesh.topology.edges[e as usize].v.map(at);
        let own: Vec<u32> = (0..faces.faces.len() as u32)
            .filter(|&g| {
                let r = faces.faces[g as usize];
                r.instance == 0 && mesh.topology.faces_of_edge(e).contains(&r.face)
            })
            .collect();
        let (mut stats, mut pieces) = (VisibilityStats::default(), Vec::new());
        let down = LineFamily::Parallel { dir: DVec3::NEG_Y };
        trace_swath(
            p,
            q,
            (0, e),
            &own,
            &down,
            &faces,
            EPS,
            &mut stats,
            &mut pieces,
            &mut Vec::new(),
        );
        (pieces, stats)
    }

    /// A unit quad at y = 1 over a sheet at y = 0 drawn twice, once per side (as Kenney's
    /// grass blades are), sun straight down: the swath of the quad's edge x = 1 lands on
    /// both coincident faces below it, not only on the first one the lines reach.
    #[test]
    fn a_swath_lands_on_both_faces_of_a_double_sided_sheet() {
        let v = DVec3::new;
        let sheet = vec![
            v(-1., 0., -1.),
            v(2., 0., -1.),
            v(2., 0., 2.),
            v(-1., 0., 2.),
        ];
        let two_sided = vec![[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]];
        let (pieces, stats) = quad_edge_swath(&[(sheet, two_sided)], &[0, 1], &[0, 1]);
        let mut receivers: Vec<FaceRef> = pieces.iter().map(|s| s.receiver).collect();
        receivers.sort_unstable();
        receivers.dedup();
        let sheet_face = |face| FaceRef { instance: 1, face };
        assert_eq!(receivers, vec![sheet_face(0), sheet_face(2)], "{stats:?}");
    }

    /// A unit quad at y = 1 over a ground of strips at y = 0, each long in x and 0.3ε wide in
    /// z (a pipe's facets seen nearly edge-on look like this from the light), sun straight
    /// down: the swath of the quad's edge x = 1 crosses ten strips within about 3ε of s, so
    /// its ε-merged pieces cover several strips each. Every strip's two faces must receive
    /// their part of the boundary, not only the faces the pieces' midlines hit.
    #[test]
    fn a_piece_lands_on_every_receiver_face_it_crosses() {
        let v = DVec3::new;
        let (width, strips) = (0.3 * EPS, 10);
        let (mut ground, mut ground_tris) = (Vec::new(), Vec::new());
        for i in 0..strips {
            let z = 0.2 + width * i as f64;
            let n = ground.len() as u32;
            ground.extend([
                v(-1., 0., z),
                v(2., 0., z),
                v(2., 0., z + width),
                v(-1., 0., z + width),
            ]);
            ground_tris.extend([[n, n + 2, n + 1], [n, n + 3, n + 2]]);
        }
        let (pieces, stats) = quad_edge_swath(&[(ground, ground_tris)], &[1], &[0]);
        let mut receivers: Vec<u32> = pieces.iter().map(|s| s.receiver.face).collect();
        receivers.sort_unstable();
        receivers.dedup();
        assert_eq!(
            receivers,
            (0..2 * strips).collect::<Vec<u32>>(),
            "{stats:?}"
        );
        let mut covered = 0.0;
        for piece in &pieces {
            let (pa, pb) = (piece.a.position(), piece.b.position());
            assert!(
                (pa.x - 1.0).abs() < 1e-12 && (pb.x - 1.0).abs() < 1e-12,
                "{pa} {pb}"
            );
            covered += (pb - pa).length();
        }
        assert!(
            (covered - width * strips as f64).abs() < 1e-12,
            "covered {covered}"
        );
    }

    /// A unit quad at y = 1 under a sun straight down, over a sliver near edge-on to the
    /// light, nearly parallel to the swath plane x = 1 of the quad's edge x = 1 (at sin θ =
    /// 0.008) and crossing it exactly along a diagonal line L, with its corners 0.4ε off the
    /// plane on one side and 0.4kε on the other: every corner is within ε of the plane (k =
    /// 2) or two are (k = 4), so the ε-snap makes the face coplanar with the plane or touch
    /// it along an edge, though on the face the shadow line runs from one end to the other,
    /// many ε from that edge (the spider soup's faces 176 and 277, in the shadow of their
    /// folded neighbours). The swath must land on it, along L.
    #[test]
    fn a_swath_lands_on_a_sliver_nearly_parallel_to_its_plane() {
        let v = DVec3::new;
        // L(t) = (1, −t, 0.2 + 0.6t); m: the face's direction across L, tilted off x = 1.
        let along = |t: f64| v(1., -t, 0.2 + 0.6 * t);
        let (h, sin) = (0.5, 0.8 * EPS);
        let across = v(0., 0.6, 1.).normalize() * (1.0 - sin * sin).sqrt();
        let m = v(sin, across.y, across.z);
        for k in [2.0, 4.0] {
            let sliver = vec![
                along(-0.5) + m * h,
                along(1.5) + m * h,
                along(0.5) - m * (k * h),
            ];
            let (pieces, stats) = quad_edge_swath(&[(sliver, vec![[0, 1, 2]])], &[1], &[0, 1]);
            let on_sliver: Vec<&SwathPiece> =
                pieces.iter().filter(|p| p.receiver.instance == 1).collect();
            assert!(!on_sliver.is_empty(), "k {k}: {stats:?}");
            let mut z = Vec::new();
            for piece in on_sliver {
                for end in [piece.a.position(), piece.b.position()] {
                    // On L: in the plane x = 1, and y = −(z − 0.2) / 0.6.
                    assert!((end.x - 1.0).abs() < 1e-12, "k {k}: {end}");
                    assert!((end.y + (end.z - 0.2) / 0.6).abs() < 1e-9, "k {k}: {end}");
                    z.push(end.z);
                }
            }
            let (lo, hi) = z
                .iter()
                .fold((1.0f64, 0.0f64), |(l, h), x| (l.min(*x), h.max(*x)));
            assert!(
                lo < 0.15 && hi > 0.85,
                "k {k}: the pieces cover z {lo}..{hi}"
            );
        }
    }

    /// An open triangle at y = 1 over one ground triangle, sun straight down; one ground
    /// corner lies ε/2 off the swath plane of the edge A–V, so that swath's segment on the
    /// ground runs through the corner (taken as on the plane), tilted. The pieces of the
    /// swaths of A–V and V–B both end on the shadow of their common vertex V, and must end
    /// at the same point, V's exact shadow: else refacet gets two vertices ~ε/5 apart and
    /// slivers between them (the dense grass's output grew with ε by this).
    #[test]
    fn swaths_through_a_common_vertex_end_at_its_exact_shadow() {
        let v = DVec3::new;
        let (a, vv, b) = (v(0., 1., 0.), v(0.5, 1., 1.), v(1., 1., 0.3));
        // The ground line of A–V is z = 2x; off it (in the ground) along (2, −1)/√5.
        let off = v(2., 0., -1.) * (0.5 * EPS / 5f64.sqrt());
        let ground = [v(-1., 0., -2.) + off, v(4., 0., -2.), v(0., 0., 5.)];
        let prepared = Prepared {
            instances: vec![
                prepare_instance(&[a, vv, b], &[[0, 1, 2]], 0.0),
                prepare_instance(&ground, &[[0, 2, 1]], 0.0),
            ],
            ..Default::default()
        };
        let faces = SceneFaces::new(&prepared, &[1], &[0], 10.0);
        let mesh = &prepared.instances[0];
        let down = LineFamily::Parallel { dir: DVec3::NEG_Y };
        let at = |w: u32| mesh.weld.positions[w as usize];
        let shadow = v(0.5, 0., 1.);
        let mut ends_at_v = Vec::new();
        for (p, q) in [(a, vv), (vv, b)] {
            let e = (0..mesh.topology.edges.len() as u32)
                .find(|&e| {
                    let [x, y] = mesh.topology.edges[e as usize].v.map(at);
                    (x, y) == (p, q) || (x, y) == (q, p)
                })
                .expect("the edge");
            let [x, y] = mesh.topology.edges[e as usize].v.map(at);
            let (mut stats, mut pieces) = (VisibilityStats::default(), Vec::new());
            trace_swath(
                x,
                y,
                (0, e),
                &[0],
                &down,
                &faces,
                EPS,
                &mut stats,
                &mut pieces,
                &mut Vec::new(),
            );
            assert_eq!(pieces.len(), 1, "{stats:?}");
            let end = [&pieces[0].a, &pieces[0].b]
                .map(|t| t.position())
                .into_iter()
                .min_by(|m, n| (*m - shadow).length().total_cmp(&(*n - shadow).length()))
                .expect("two ends");
            ends_at_v.push(end);
        }
        assert_eq!(ends_at_v[0], ends_at_v[1]);
        assert!((ends_at_v[0] - shadow).length() <= 1e-12, "{ends_at_v:?}");
    }

    /// An n × m grid of quads over [x0, x1] × [z0, z1] at height y.
    fn sheet(n: u32, m: u32, x: [f64; 2], z: [f64; 2], y: f64) -> Mesh {
        let mut p = Vec::new();
        for j in 0..=m {
            for i in 0..=n {
                p.push(DVec3::new(
                    x[0] + (x[1] - x[0]) * i as f64 / n as f64,
                    y,
                    z[0] + (z[1] - z[0]) * j as f64 / m as f64,
                ));
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let mut t = Vec::new();
        for j in 0..m {
            for i in 0..n {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        (p, t)
    }

    /// The swath of the edge x = 1 (z from 0 to 1) of a unit quad at y = 1 under a sun
    /// straight down, over a receiving ground at y = 0, with `above` (occluders only) between
    /// the quad and the light: its pieces (receiver faces) and the counters.
    fn swath_under(above: &[Mesh]) -> (Vec<FaceRef>, VisibilityStats) {
        let mut others = vec![sheet(1, 1, [-1.0, 3.0], [-3.0, 1.5], 0.0)];
        others.extend(above.iter().cloned());
        let occluders: Vec<usize> = [0].into_iter().chain(2..2 + above.len()).collect();
        let (pieces, stats) = quad_edge_swath(&others, &[1], &occluders);
        (pieces.iter().map(|s| s.receiver).collect(), stats)
    }

    /// A sheet of slivers (each ε/4 wide across the swath plane) over the whole edge: the
    /// faces near the plane lie within ε of it, so none leaves a segment there, but their
    /// multi-face blocks the midline (the sheet's contour is far from it), and the edge's
    /// swath lands nowhere.
    #[test]
    fn a_multi_face_of_slivers_within_eps_of_the_swath_plane_blocks_its_midline() {
        let (open, _) = swath_under(&[]);
        assert_eq!(
            open.len(),
            1,
            "without the sheet the swath lands on the ground"
        );
        let slivers = sheet(40, 14, [0.951, 1.051], [-0.23, 1.17], 2.0);
        let (pieces, stats) = swath_under(&[slivers]);
        assert!(pieces.is_empty(), "{stats:?}");
        assert_eq!(
            (
                stats.midlines_blocked_multi_face,
                stats.midlines_blocked_off_plane
            ),
            (1, 1),
            "{stats:?}"
        );
    }

    /// Two sheets (unconnected) over the edge, with a crack of 0.6ε straddling the swath
    /// plane: each touches the plane only along its border edge, so neither leaves a
    /// segment, but the blocker fan of their borders closes the crack to the fat midline.
    #[test]
    fn a_blocker_fan_across_the_swath_plane_blocks_its_midline() {
        let left = sheet(1, 1, [0.0, 0.997], [-0.5, 1.5], 2.0);
        let right = sheet(1, 1, [1.003, 2.0], [-0.5, 1.5], 2.0);
        let (pieces, stats) = swath_under(&[left.clone(), right]);
        assert!(pieces.is_empty(), "{stats:?}");
        assert_eq!(
            (stats.midlines_blocked_fan, stats.midlines_blocked_off_plane),
            (1, 1),
            "{stats:?}"
        );
        // A crack wider than 2ε lets the lines through: the swath lands.
        let far_right = sheet(1, 1, [1.03, 2.0], [-0.5, 1.5], 2.0);
        let (pieces, stats) = swath_under(&[left, far_right]);
        assert_eq!(pieces.len(), 1, "{stats:?}");
    }

    /// A sun at 16° to the plane x = 0 and an open sheet in it (a fan from C) whose rim,
    /// three edges 3ε long along y at z = 0, is 0.84ε across the light each and 2.5ε in
    /// all: the rim and its boundaries on `receiver` (one quad, instance 1).
    fn narrow_rim_over(receiver: [DVec3; 4]) -> (Vec<DVec3>, Vec<super::super::Discontinuity>) {
        let v = DVec3::new;
        let rim: Vec<DVec3> = (0..4)
            .map(|k| v(0., 1.0 + 3.0 * EPS * k as f64, 0.))
            .collect();
        let mut sheet = rim.clone();
        sheet.push(v(0., 1.045, 0.2));
        let fan = (0..3).map(|k| [4, k, k + 1]).collect();
        let quad = (receiver.to_vec(), vec![[0, 1, 2], [0, 2, 3]]);
        let prepared = prepared_exact(&[(sheet, fan), quad]);
        let faces = SceneFaces::new(&prepared, &[1], &[0], 10.0);
        let (mut all, mut stats) = (Vec::new(), VisibilityStats::default());
        super::super::family_boundaries(
            &faces,
            &[0],
            &LineFamily::Parallel { dir: RIM_SUN },
            &|_, _| true,
            None,
            0,
            EPS,
            &mut all,
            &mut stats,
            None,
        );
        (rim, all)
    }

    const RIM_SUN: DVec3 = DVec3::new(0.28, -0.96, 0.0);

    /// The length of the boundaries with both ends on the rim's swath plane z = 0.
    fn along_the_rim(all: &[super::super::Discontinuity], check: impl Fn(DVec3)) -> f64 {
        let mut covered = 0.0;
        for d in all {
            let (a, b) = (d.a.position(), d.b.position());
            if [a, b].iter().all(|p| p.z.abs() < 1e-12) {
                check(a);
                check(b);
                covered += (b - a).length();
            }
        }
        covered
    }

    /// 2CylinderEngine at ε_rel 1e-3 in four faces: a plate's rim runs nearly along the
    /// light, so each of its edges is narrower than ε across the lines, and the receiver
    /// behind it is parallel to the plate, so the rim's shadow is as long as the rim. Here
    /// the receiver is the plane x = 5ε: the rim's shadow on it, 9ε long from R0's shadow to
    /// R3's, must be a boundary: it bounds the sheet's shadow there, and no other swath
    /// casts it (the engine's receiver face took one value over a lit part 4ε wide).
    #[test]
    fn a_rim_of_edges_narrower_than_eps_across_the_light_casts_its_shadow() {
        let v = DVec3::new;
        let x = 5.0 * EPS;
        let (rim, all) = narrow_rim_over([
            v(x, 0.5, -0.3),
            v(x, 1.5, -0.3),
            v(x, 1.5, 0.5),
            v(x, 0.5, 0.5),
        ]);
        let shadow = |p: DVec3| p + RIM_SUN * ((x - p.x) / RIM_SUN.x);
        let (lo, hi) = (shadow(rim[0]).y, shadow(rim[3]).y);
        let covered = along_the_rim(&all, |p| {
            assert!((p.x - x).abs() < 1e-12, "{p}");
            assert!(p.y >= lo - 1e-12 && p.y <= hi + 1e-12, "{p}");
        });
        assert!((covered - 9.0 * EPS).abs() < 1e-12, "covered {covered}");
    }

    /// The same rim over a receiver facing the light: each rim edge's shadow there is 0.84ε
    /// long, a feature under ε on the receiver too, merged away (the sheet's other edges
    /// still cast their boundaries).
    #[test]
    fn a_narrow_swath_landing_shorter_than_eps_is_merged_away() {
        let v = DVec3::new;
        let (q, u, w) = (v(0.056, 0.808, 0.), v(0.96, 0.28, 0.), v(0., 0., 1.));
        let (rim, all) = narrow_rim_over([
            q - u * 0.5 - w * 0.5,
            q + u * 0.5 - w * 0.5,
            q + u * 0.5 + w * 0.5,
            q - u * 0.5 + w * 0.5,
        ]);
        assert_eq!(rim.len(), 4);
        assert_eq!(along_the_rim(&all, |_| {}), 0.0);
        assert!(!all.is_empty(), "the sheet's other edges land");
    }
}
