//! Stage 4, visibility: the shadow boundaries of hard lights as discontinuity segments on the
//! receiving faces (robust ε visibility, Duguet & Drettakis 2002).
//!
//! For each hard light, every occluder edge is classified against the light's lines
//! ([`silhouette`]); each silhouette edge's swath is cut by its ESLs and validated piece by
//! piece ([`swath`]); the validated pieces land on receiver faces as segments whose ends on
//! a face's edges are computed once per shared edge (so both faces split that edge at the
//! same point).

pub mod area;
pub mod family;
pub mod fatray;
pub mod intersect;
pub mod predicates;
pub mod silhouette;
pub mod swath;

use std::ops::AddAssign;

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::accel::Bvh;
use crate::geom::Aabb;
use crate::mesh::Prepared;
use crate::scene::{Light, LightKind};
pub use family::LineFamily;
pub use silhouette::{classify_edge, classify_silhouette, EdgeRole};

/// A face of one instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct FaceRef {
    pub instance: u32,
    pub face: u32,
}

/// Where a boundary endpoint lies on its receiver face. Edge points carry their parameter
/// along the canonical (welded, low id → high id) edge, so both faces of the edge agree.
#[derive(Debug, Clone, PartialEq)]
pub enum TracePoint {
    Vertex {
        instance: u32,
        vertex: u32,
        pos: DVec3,
    },
    Edge {
        instance: u32,
        edge: u32,
        t: f64,
        pos: DVec3,
    },
    Interior(DVec3),
}

impl TracePoint {
    pub fn position(&self) -> DVec3 {
        match self {
            TracePoint::Vertex { pos, .. } | TracePoint::Edge { pos, .. } => *pos,
            TracePoint::Interior(p) => *p,
        }
    }
}

/// A shadow boundary on one receiver face, from one light.
#[derive(Debug, Clone, PartialEq)]
pub struct Discontinuity {
    pub receiver: FaceRef,
    pub a: TracePoint,
    pub b: TracePoint,
    /// The light, in report order.
    pub light: u32,
}

/// The paper's Table 1 columns and more; summed over workers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct VisibilityStats {
    pub edges_tested: u64,
    pub silhouette_edges: u64,
    pub edges_along_lines: u64,
    /// Valid generic ESLs cutting swaths: the fat-ray cast met their native generators and
    /// nothing else before a blocker (counted per swath, so a V line shared by two
    /// silhouette edges counts twice).
    pub esls: u64,
    /// Valid ESLs whose cast met more generators than their natives: several events within
    /// ε on one line.
    pub degenerate_esls: u64,
    /// Candidate ESLs (an edge and a vertex or edge met by the swath plane).
    pub esl_candidates: u64,
    /// Candidates eliminated as redundant: their natives were met by a kept ESL within ε
    /// (the combinatorial and the topological criterion).
    pub esls_redundant: u64,
    /// Candidates whose cast was blocked before meeting all their natives (including those
    /// found hidden in the swath plane without casting).
    pub esls_invalid: u64,
    /// Invalid candidates decided in the swath plane: an occluder's face crosses the line
    /// through its interior before the natives.
    pub esls_hidden_in_plane: u64,
    /// Places along swaths where only invalid ESLs fell: the swath is not cut there.
    pub esl_cuts_dropped: u64,
    /// Fat rays cast to validate ESLs.
    pub fat_rays_cast: u64,
    /// Multi-face structures built by fat rays (faces smaller than ε, slivers).
    pub multi_faces: u64,
    /// Fat rays stopped by a multi-face.
    pub multi_face_blocks: u64,
    /// Fat rays stopped by a blocker fan (unconnected faces in contact).
    pub blocker_fans: u64,
    /// Events from intersection lines of interpenetrating faces.
    pub intersection_events: u64,
    /// Swath pieces validated by their midline.
    pub midlines_cast: u64,
    /// Midlines validated by a fat-ray cast from the light to the edge.
    pub midline_fat_rays: u64,
    /// Midlines whose cast was stopped by a multi-face before the edge.
    pub midlines_blocked_multi_face: u64,
    /// Midlines whose cast was stopped by a blocker fan before the edge.
    pub midlines_blocked_fan: u64,
    /// Midlines blocked by the cast though no occluder's face crosses the swath plane more
    /// than ε before the edge there (a face within ε of the plane, a multi-face, a fan).
    pub midlines_blocked_off_plane: u64,
    /// Midlines that pass though an occluder's face crosses the swath plane more than ε
    /// before the edge there (the fat line does not fully stab it: within ε of its border,
    /// at a generator edge or vertex).
    pub midlines_passed_crossed: u64,
    pub swaths: u64,
    pub swaths_blocked: u64,
    pub swaths_unlanded: u64,
    /// Silhouette edges whose whole swath is hidden from the light by faces on the light's
    /// side of the edge: decided before the far side is queried, so no ESL is counted.
    pub swaths_hidden: u64,
    pub swath_candidate_faces: u64,
    pub coplanar_faces: u64,
    /// Faces touching a swath plane along an edge or at a vertex only (grazing).
    pub touching_faces: u64,
    pub discontinuity_segments: u64,
    /// Swath pieces joined to the previous piece on the same face (collinear, end to end),
    /// so that a straight boundary is one segment.
    pub collinear_pieces_merged: u64,
    /// Segments where another component's face pierces a receiver.
    pub intersection_segments: u64,
    /// Emitter corners of area lights whose EV events were traced ([`area`]).
    pub emitter_corners: u64,
    /// Emitter edges of area lights whose VE events were traced ([`area`]).
    pub emitter_edges: u64,
    /// Occluder vertices tested against emitter edges for VE wedges.
    pub vertices_tested: u64,
    /// VE wedges traced: an occluder vertex that some line from an emitter edge grazes.
    pub ve_wedges: u64,
    /// Discontinuity segments from VE wedges (also in `discontinuity_segments`).
    pub ve_segments: u64,
    /// Occluder vertices whose cone of lines from a smooth outline (a disk's, a soft sun's,
    /// a large polygon's) is traced: grazed from some arc of it ([`area`]).
    pub ve_cones: u64,
    /// The outline's edges on those grazed arcs, which the cones' VE wedges (in
    /// `ve_wedges`, chords of several edges where they are within ε/2) stand for.
    pub ve_cone_edges: u64,
    /// EEE candidates traced: an emitter edge and a pair of occluder edges named by a VEE
    /// line of the EV swaths or VE wedges ([`area`]).
    pub eee_candidates: u64,
    /// EEE candidates with at least one piece landing on a receiver.
    pub eee_swaths: u64,
    /// Discontinuity segments from EEE swaths, chords of their conic traces (also in
    /// `discontinuity_segments`).
    pub eee_segments: u64,
    /// E4 lines ending EEE pieces: where the family's line meets a third, occluder edge
    /// beyond which it is blocked or lands on that occluder (found by bisection on the
    /// emitter edge, then solved exactly).
    pub e4_lines: u64,
}

impl AddAssign for VisibilityStats {
    fn add_assign(&mut self, o: Self) {
        self.edges_tested += o.edges_tested;
        self.silhouette_edges += o.silhouette_edges;
        self.edges_along_lines += o.edges_along_lines;
        self.esls += o.esls;
        self.degenerate_esls += o.degenerate_esls;
        self.esl_candidates += o.esl_candidates;
        self.esls_redundant += o.esls_redundant;
        self.esls_invalid += o.esls_invalid;
        self.esls_hidden_in_plane += o.esls_hidden_in_plane;
        self.esl_cuts_dropped += o.esl_cuts_dropped;
        self.fat_rays_cast += o.fat_rays_cast;
        self.multi_faces += o.multi_faces;
        self.multi_face_blocks += o.multi_face_blocks;
        self.blocker_fans += o.blocker_fans;
        self.intersection_events += o.intersection_events;
        self.midlines_cast += o.midlines_cast;
        self.midline_fat_rays += o.midline_fat_rays;
        self.midlines_blocked_multi_face += o.midlines_blocked_multi_face;
        self.midlines_blocked_fan += o.midlines_blocked_fan;
        self.midlines_blocked_off_plane += o.midlines_blocked_off_plane;
        self.midlines_passed_crossed += o.midlines_passed_crossed;
        self.swaths += o.swaths;
        self.swaths_blocked += o.swaths_blocked;
        self.swaths_unlanded += o.swaths_unlanded;
        self.swaths_hidden += o.swaths_hidden;
        self.swath_candidate_faces += o.swath_candidate_faces;
        self.coplanar_faces += o.coplanar_faces;
        self.touching_faces += o.touching_faces;
        self.discontinuity_segments += o.discontinuity_segments;
        self.collinear_pieces_merged += o.collinear_pieces_merged;
        self.intersection_segments += o.intersection_segments;
        self.emitter_corners += o.emitter_corners;
        self.emitter_edges += o.emitter_edges;
        self.vertices_tested += o.vertices_tested;
        self.ve_wedges += o.ve_wedges;
        self.ve_cones += o.ve_cones;
        self.ve_cone_edges += o.ve_cone_edges;
        self.ve_segments += o.ve_segments;
        self.eee_candidates += o.eee_candidates;
        self.eee_swaths += o.eee_swaths;
        self.eee_segments += o.eee_segments;
        self.e4_lines += o.e4_lines;
    }
}

/// Every non-degenerate face of the instances that cast or receive, in one BVH.
pub struct SceneFaces<'a> {
    pub prepared: &'a Prepared,
    pub faces: Vec<FaceRef>,
    /// Welded positions (world, origin-relative).
    pub tris: Vec<[DVec3; 3]>,
    pub is_occluder: Vec<bool>,
    pub is_receiver: Vec<bool>,
    pub bvh: Bvh,
    pub diagonal: f64,
}

impl<'a> SceneFaces<'a> {
    pub fn new(
        prepared: &'a Prepared,
        receivers: &[usize],
        occluders: &[usize],
        diagonal: f64,
    ) -> Self {
        let mut instances: Vec<usize> = receivers.iter().chain(occluders).copied().collect();
        instances.sort_unstable();
        instances.dedup();
        let (mut faces, mut tris, mut is_occluder, mut is_receiver) =
            (vec![], vec![], vec![], vec![]);
        for &i in &instances {
            let mesh = &prepared.instances[i];
            let (rec, occ) = (receivers.contains(&i), occluders.contains(&i));
            for f in 0..mesh.triangles.len() {
                if mesh.topology.is_zero_area(f as u32) {
                    continue;
                }
                faces.push(FaceRef {
                    instance: i as u32,
                    face: f as u32,
                });
                tris.push(mesh.face_positions(f));
                is_occluder.push(occ);
                is_receiver.push(rec);
            }
        }
        let bvh = Bvh::build(&tris);
        SceneFaces {
            prepared,
            faces,
            tris,
            is_occluder,
            is_receiver,
            bvh,
            diagonal,
        }
    }

    fn welded(&self, f: u32) -> (u32, [u32; 3]) {
        let r = self.faces[f as usize];
        (
            r.instance,
            self.prepared.instances[r.instance as usize].triangles[r.face as usize],
        )
    }

    pub(crate) fn vertex_point(&self, f: u32, k: usize) -> TracePoint {
        let (instance, w) = self.welded(f);
        TracePoint::Vertex {
            instance,
            vertex: w[k],
            pos: self.tris[f as usize][k],
        }
    }

    /// The point where face `f`'s edge k (corner k → k+1) crosses a plane at which the
    /// corners have signed distances `dk`, `dj`: computed from the canonical edge order.
    pub(crate) fn edge_point(&self, f: u32, k: usize, dk: f64, dj: f64) -> TracePoint {
        let (instance, w) = self.welded(f);
        let mesh = &self.prepared.instances[instance as usize];
        let (a, b) = (w[k], w[(k + 1) % 3]);
        let (lo, hi, dlo, dhi) = if a < b {
            (a, b, dk, dj)
        } else {
            (b, a, dj, dk)
        };
        let t = dlo / (dlo - dhi);
        let (plo, phi) = (
            mesh.weld.positions[lo as usize],
            mesh.weld.positions[hi as usize],
        );
        let pos = plo + (phi - plo) * t;
        let r = self.faces[f as usize];
        match Some(mesh.topology.face_edges[r.face as usize][k]).filter(|&e| e != crate::mesh::NONE)
        {
            Some(edge) => TracePoint::Edge {
                instance,
                edge,
                t,
                pos,
            },
            None => TracePoint::Interior(pos),
        }
    }

    /// The region a swath's lines sweep: the plane (thickened by ε) between the lines through
    /// the edge's ends.
    pub(crate) fn swath_region(
        &self,
        a: DVec3,
        b: DVec3,
        family: &LineFamily,
        normal: &DVec3,
        origin: &DVec3,
        eps: f64,
    ) -> SwathRegion {
        let (side_a, side_b) = match *family {
            LineFamily::Parallel { dir } => {
                let m = normal.cross(dir);
                let m = if m.dot(b - a) >= 0.0 { m } else { -m };
                ((m, a), (-m, b))
            }
            LineFamily::Point { pos } => {
                let ma = normal.cross(a - pos);
                let ma = if ma.dot(b - pos) >= 0.0 { ma } else { -ma };
                let mb = normal.cross(b - pos);
                let mb = if mb.dot(a - pos) >= 0.0 { mb } else { -mb };
                ((ma, pos), (mb, pos))
            }
        };
        let reach = self.diagonal;
        let corners = match *family {
            LineFamily::Parallel { dir } => {
                vec![
                    a - dir * reach,
                    a + dir * reach,
                    b - dir * reach,
                    b + dir * reach,
                ]
            }
            LineFamily::Point { pos } => {
                let far = |x: DVec3| pos + (x - pos) * (1.0 + reach / (x - pos).length().max(eps));
                vec![pos, a, b, far(a), far(b)]
            }
        };
        SwathRegion {
            bounds: Aabb::from_points(&corners).inflated(eps),
            plane: (*normal, *origin),
            half_spaces: [
                (side_a.0.normalize_or_zero(), side_a.1),
                (side_b.0.normalize_or_zero(), side_b.1),
            ],
            side: None,
            eps,
        }
    }
}

/// A plane slab of half-width ε cut by two half-spaces (unit normals, points on them).
#[derive(Debug, Clone, Copy)]
pub struct SwathRegion {
    /// A box around the region, for the BVH query.
    pub bounds: Aabb,
    plane: (DVec3, DVec3),
    half_spaces: [(DVec3, DVec3); 2],
    /// An optional third half-space (see [`SwathRegion::side`]).
    side: Option<(DVec3, DVec3)>,
    eps: f64,
}

impl SwathRegion {
    pub fn overlaps(&self, b: &Aabb) -> bool {
        let c = b.center();
        let h = b.extent() * 0.5;
        let radius = |n: DVec3| n.x.abs() * h.x + n.y.abs() * h.y + n.z.abs() * h.z;
        let (n, o) = self.plane;
        if (n.dot(c - o)).abs() > radius(n) + self.eps {
            return false;
        }
        let inside = |(m, p): &(DVec3, DVec3)| m.dot(c - *p) + radius(*m) >= -self.eps;
        inside(&self.half_spaces[0])
            && inside(&self.half_spaces[1])
            && self.side.as_ref().is_none_or(inside)
    }

    /// The part of the region on the side `m · (x − p) ≥ 0` (within ε) of a plane (`m`
    /// unit). A box that passes the region passes `side(m, p)` or `side(−m, p)` (the two
    /// tests are exact negations), so the queries of the two parts together find exactly the
    /// faces the whole region's query finds.
    pub fn side(&self, m: DVec3, p: DVec3) -> SwathRegion {
        SwathRegion {
            side: Some((m, p)),
            ..*self
        }
    }
}

/// The discontinuity segments of every hard light on every receiver face, in a
/// deterministic order (light, occluder instance, edge).
pub fn hard_boundaries(
    faces: &SceneFaces,
    occluders: &[usize],
    lights: &[Light],
    eps: f64,
) -> (Vec<Discontinuity>, VisibilityStats) {
    let mut all = Vec::new();
    let mut stats = VisibilityStats::default();
    for (l, light) in lights.iter().enumerate() {
        let Some(family) = LineFamily::of(light) else {
            continue;
        };
        let in_cone = |a: DVec3, b: DVec3| in_light_cone(light, a, b);
        family_boundaries(
            faces, occluders, &family, &in_cone, None, l as u32, eps, &mut all, &mut stats, None,
        );
    }
    (all, stats)
}

/// The boundaries of the lines of `family` (a hard light, or one corner of an area
/// light's emitter: [`area`]) on every receiver face, tagged `light`, appended in a
/// deterministic order (occluder instance, edge). Occluder edges for which `casts(a, b)`
/// is false are skipped (outside a spot's cone, behind an emitter). With `only`, just the
/// edges it lists (sorted ids, one list per entry of `occluders`) are tested (a smooth
/// emitter's corner traces only the edges it is extremal for). With `esls`, the
/// natives of the valid VEE lines of the swaths are appended to it (in no particular order).
#[allow(clippy::too_many_arguments)]
pub(crate) fn family_boundaries(
    faces: &SceneFaces,
    occluders: &[usize],
    family: &LineFamily,
    casts: &(dyn Fn(DVec3, DVec3) -> bool + Sync),
    only: Option<&[&[u32]]>,
    light: u32,
    eps: f64,
    all: &mut Vec<Discontinuity>,
    stats: &mut VisibilityStats,
    mut esls: Option<&mut Vec<[fatray::Element; 2]>>,
) {
    let want_esls = esls.is_some();
    for (o, &i) in occluders.iter().enumerate() {
        let mesh = &faces.prepared.instances[i];
        let topo = &mesh.topology;
        let listed = only.map(|lists| lists[o]);
        let global_of = |f: u32| -> Option<u32> {
            let key = FaceRef {
                instance: i as u32,
                face: f,
            };
            faces.faces.binary_search(&key).ok().map(|g| g as u32)
        };
        // Folded per worker range and concatenated in edge order (integer counters only,
        // so the result does not depend on the split): a result per edge held until the
        // end was the bake's memory peak (224 bytes × every edge of the scene).
        let (found, found_stats, found_esls) = (0..listed.map_or(topo.edges.len(), <[u32]>::len))
            .into_par_iter()
            .fold(no_boundaries, |(mut out, mut st, mut vee), k| {
                let e = listed.map_or(k, |l| l[k] as usize);
                let edge = &topo.edges[e];
                let (a, b) = (
                    mesh.weld.positions[edge.v[0] as usize],
                    mesh.weld.positions[edge.v[1] as usize],
                );
                if !casts(a, b) {
                    return (out, st, vee);
                }
                let (_, opposite) = mesh.edge_and_opposite_corners(e as u32);
                let own: Vec<u32> = topo
                    .faces_of_edge(e as u32)
                    .iter()
                    .filter_map(|&f| global_of(f))
                    .collect();
                st.edges_tested += 1;
                // An edge within ε of the lines' direction over its length still casts its
                // swath if it is a silhouette (narrower than ε across the lines: one piece,
                // `swath::trace`); only one within the refacet merge tolerance (ε/100) of
                // it lands as a point and makes none.
                let role = match classify_silhouette(a, b, &opposite, family, eps) {
                    EdgeRole::AlongLines => {
                        classify_silhouette(a, b, &opposite, family, NARROW_SWATH * eps)
                    }
                    role => role,
                };
                match role {
                    EdgeRole::Generator => {
                        st.silhouette_edges += 1;
                        let mut pieces = Vec::new();
                        let kept = vee.len();
                        swath::trace_swath(
                            a,
                            b,
                            (i as u32, e as u32),
                            &own,
                            family,
                            faces,
                            eps,
                            &mut st,
                            &mut pieces,
                            &mut vee,
                        );
                        if !want_esls {
                            vee.truncate(kept);
                        }
                        for p in pieces {
                            if faces_away_closed(faces, p.receiver, family, &p.a) {
                                continue;
                            }
                            st.discontinuity_segments += 1;
                            out.push(Discontinuity {
                                receiver: p.receiver,
                                a: p.a,
                                b: p.b,
                                light,
                            });
                        }
                    }
                    EdgeRole::AlongLines => st.edges_along_lines += 1,
                    EdgeRole::Blocker => {}
                }
                (out, st, vee)
            })
            .reduce(no_boundaries, |(mut a, mut sa, mut va), (b, sb, vb)| {
                a.extend(b);
                sa += sb;
                va.extend(vb);
                (a, sa, va)
            });
        all.extend(found);
        *stats += found_stats;
        if let Some(esls) = esls.as_deref_mut() {
            esls.extend(found_esls);
        }
    }
}

/// Edges narrower than this fraction of ε across the lines make no swath ([`family_boundaries`]):
/// the refacet merge tolerance, under which their swath would land as a point.
const NARROW_SWATH: f64 = 0.01;

type Found = (
    Vec<Discontinuity>,
    VisibilityStats,
    Vec<[fatray::Element; 2]>,
);

fn no_boundaries() -> Found {
    (Vec::new(), VisibilityStats::default(), Vec::new())
}

/// Intersection lines of interpenetrating parts on every receiver face (light tag
/// `INTERSECTION`), in face order.
pub fn intersection_boundaries(
    faces: &SceneFaces,
    eps: f64,
) -> (Vec<Discontinuity>, VisibilityStats) {
    let per_face: Vec<Vec<Discontinuity>> = (0..faces.faces.len() as u32)
        .into_par_iter()
        .filter(|&g| faces.is_receiver[g as usize])
        .map(|g| {
            intersect::intersection_segments(faces, g, eps)
                .into_iter()
                .map(|(a, b)| Discontinuity {
                    receiver: faces.faces[g as usize],
                    a,
                    b,
                    light: INTERSECTION,
                })
                .collect()
        })
        .collect();
    let all: Vec<Discontinuity> = per_face.into_iter().flatten().collect();
    let stats = VisibilityStats {
        intersection_segments: all.len() as u64,
        ..Default::default()
    };
    (all, stats)
}

/// The `light` tag of intersection-line segments.
pub const INTERSECTION: u32 = u32::MAX;

/// Spot lights only shadow what their cone reaches: an edge wholly outside it casts nothing.
fn in_light_cone(light: &Light, a: DVec3, b: DVec3) -> bool {
    let LightKind::Spot { outer_cone, .. } = light.kind else {
        return true;
    };
    let cos = outer_cone.cos();
    // The edge is outside when both ends and its middle are outside the cone (small edges;
    // a long edge crossing the cone's axis keeps its middle inside).
    [a, b, (a + b) * 0.5].iter().any(|p| {
        let d = (*p - light.position).normalize_or_zero();
        d.dot(light.direction) >= cos - 1e-6
    })
}

/// A face of a closed, outward-oriented component turned away from the light is in its own
/// shadow whole: no boundary needs drawing on it.
fn faces_away_closed(faces: &SceneFaces, r: FaceRef, family: &LineFamily, at: &TracePoint) -> bool {
    let mesh = &faces.prepared.instances[r.instance as usize];
    let f = r.face as usize;
    mesh.closed[f] && mesh.face_normals[f].dot(family.dir_at(at.position())) >= 0.0
}
