//! Re-facetization: splits one receiving triangle along its shadow-boundary segments with a
//! constrained Delaunay triangulation (spade).
//!
//! # Contract
//!
//! The caller works in the face's own 2-D frame ([`FaceFrame`]: centred on the face, corners
//! counter-clockwise) and gives, per edge, the split parameters where boundaries cross that
//! edge ([`FaceInput::edge_splits`]). Those are computed once per *shared* edge, so both faces
//! of the edge split it at the same points; [`refacet_face`] never adds a vertex on an edge
//! that is not one of them (that would be a T-junction in the neighbour). Hence:
//!
//! * segments are clipped to the triangle grown by `merge_tol / 2` (they may run outside
//!   by up to `merge_tol`; along an edge, float positions often fall just outside);
//! * an endpoint of a (clipped) segment within `merge_tol` of an edge's line *meets* that
//!   edge: it snaps to the nearest corner or split of that edge within `merge_tol`; failing
//!   that, to the nearest within `4·merge_tol` (counted in
//!   [`RefacetStats::endpoints_snapped_far`]); failing that, the call returns
//!   [`RefacetError::MissingSplit`] naming the segment, the edge and the point;
//! * a crossing of two segments within `merge_tol` of an edge snaps to a corner or split of
//!   that edge within `merge_tol`, otherwise stays an interior point if it is strictly inside
//!   the face, otherwise follows the endpoint rule;
//! * a segment running along an edge follows that edge's corners and splits.
//!
//! Inside the face, all crossings are computed here: exact orientation signs from
//! [`orient2d`], intersection points in f64, a uniform-grid broad phase (not all pairs).
//! Points closer than `merge_tol` are merged (union-find; a cluster becomes its member
//! nearest the coordinate-wise median, so a dense fan is not pulled off-centre). Each segment
//! becomes a chain of nodes, split at every crossing and at every node within `merge_tol` of
//! both the chain edge and the segment itself (the second condition keeps a chain from
//! drifting, node by node, onto a nearly parallel neighbour). Moving points can make chain
//! edges cross again, so this repeats — testing only what changed — until no two chain edges
//! cross (a few rounds; capped at [`MAX_ROUNDS`]). Chain edges shorter than `merge_tol` are
//! dropped. Only then is spade used: insert every point, constrain the boundary polygon, then
//! each chain edge with `try_add_constraint`, and keep the triangles inside the polygon (a
//! flood fill, so float positions of splits a hair off the edge line leave no slivers). spade
//! never sees crossing constraints: a refusal would be counted in
//! [`RefacetStats::constraints_refused`], never a panic. (spade's own
//! `add_constraint_and_split` panics on fans of boundaries through one point.) Where the
//! Delaunay criterion ties (a free edge whose quad is cocircular to 1e-9 rad), the diagonal
//! through the quad's smallest node index is kept, not the one rounding favours.
//!
//! `merge_tol` is a length in face-frame units; values below `1e-12 ×` the longest edge are
//! raised to that floor (float rounding). Scaling the face and `merge_tol` together gives the
//! same topology (and, cocircular quads included, the same triangles).
//!
//! The output is deterministic: same input, same output (nothing depends on hash order).
//! Edge points carry barycentrics exactly `(1−t, t, 0)` (permuted) and corners exactly `e_k`;
//! to share vertices with the neighbour, key edge points by (shared edge, split index).

mod arrange;
mod cdt;
mod predicates;

#[cfg(test)]
mod tests;

use std::ops::AddAssign;

use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::baked::VertexRecipe;

pub use predicates::orient2d;

/// Refinement rounds (crossings → merge → split) before giving up on a face; a face that
/// needs more is counted in [`RefacetStats::rounds_capped`] and triangulated as it stands.
pub const MAX_ROUNDS: usize = 32;

/// A receiving triangle's own 2-D frame: origin at its centroid, `u` along its longest edge,
/// `v = n × u` (so the corners are counter-clockwise seen from the normal side).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaceFrame {
    pub origin: DVec3,
    pub u: DVec3,
    pub v: DVec3,
    pub normal: DVec3,
}

impl FaceFrame {
    /// `None` if the triangle is degenerate (non-finite, or its area is at rounding level
    /// relative to its longest edge).
    pub fn new(tri: [DVec3; 3]) -> Option<FaceFrame> {
        if !tri.iter().all(|p| p.is_finite()) {
            return None;
        }
        let edges = [tri[1] - tri[0], tri[2] - tri[1], tri[0] - tri[2]];
        let k = (0..3)
            .max_by(|&a, &b| {
                edges[a]
                    .length_squared()
                    .total_cmp(&edges[b].length_squared())
            })
            .unwrap_or(0);
        let longest2 = edges[k].length_squared();
        let cross = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        let c2 = cross.length_squared();
        // |cross| ≤ 8 ε · longest² is area at rounding level.
        let bound = 8.0 * f64::EPSILON * longest2;
        if !(longest2 > 0.0 && c2.is_finite() && c2 > bound * bound) {
            return None;
        }
        let normal = cross / c2.sqrt();
        let u0 = edges[k];
        let u = (u0 - normal * normal.dot(u0)).normalize();
        let v = normal.cross(u);
        let origin = (tri[0] + tri[1] + tri[2]) / 3.0;
        Some(FaceFrame {
            origin,
            u,
            v,
            normal,
        })
    }

    pub fn to_2d(&self, p: DVec3) -> DVec2 {
        let d = p - self.origin;
        DVec2::new(d.dot(self.u), d.dot(self.v))
    }

    pub fn to_3d(&self, q: DVec2) -> DVec3 {
        self.origin + self.u * q.x + self.v * q.y
    }

    /// The triangle's corners in this frame (counter-clockwise for the triangle the frame
    /// was made from).
    pub fn corners_2d(&self, tri: [DVec3; 3]) -> [DVec2; 3] {
        tri.map(|p| self.to_2d(p))
    }
}

/// A shadow-boundary segment on the face, in the face frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment2 {
    pub a: DVec2,
    pub b: DVec2,
    /// The event that made it (kept on the output edges that lie on it).
    pub tag: u32,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaceInput {
    /// Counter-clockwise, in the face frame (centred: [`FaceFrame`] does this).
    pub corners: [DVec2; 3],
    /// Split parameters t ∈ (0,1) on edge k (corner k → corner (k+1)%3), strictly increasing:
    /// where boundaries cross that edge. Computed once per shared edge by the caller so that
    /// both faces of the edge split it at the same points (no cracks, no T-junctions).
    pub edge_splits: [Vec<f64>; 3],
    pub segments: Vec<Segment2>,
}

/// An output vertex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FacePoint {
    /// Barycentric coordinates w.r.t. the input corners: exactly `e_k` for corner k, exactly
    /// `(1−t, t, 0)` (permuted onto corners k, k+1) for a split of edge k.
    pub bary: [f64; 3],
    /// Edge k and parameter t for edge splits; `None` for corners and interior points.
    pub on_edge: Option<(u8, f64)>,
    /// The position in the face frame that was triangulated.
    pub pos: DVec2,
}

impl FacePoint {
    /// The recipe over the face's original vertices (`corners[k]` is corner k's vertex).
    pub fn recipe(&self, corners: [u32; 3]) -> VertexRecipe {
        if let Some((k, t)) = self.on_edge {
            let k = k as usize;
            return VertexRecipe {
                src: [corners[k], corners[(k + 1) % 3], corners[k]],
                weight: [1.0 - t, t, 0.0],
            };
        }
        if let Some(k) = self.bary.iter().position(|&w| w == 1.0) {
            return VertexRecipe::original(corners[k]);
        }
        VertexRecipe {
            src: corners,
            weight: self.bary,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaceOutput {
    /// Corners 0, 1, 2 first; then the edge splits in edge order (all of them, used or not);
    /// then interior points.
    pub points: Vec<FacePoint>,
    /// Counter-clockwise (exact orient2d > 0 on `pos`), sorted, each starting at its
    /// smallest index.
    pub triangles: Vec<[u32; 3]>,
    /// Output edges (smaller index first) lying on input segments, with the segment's tag;
    /// sorted, one entry per (edge, tag). A segment running along a face edge is reported
    /// on those boundary edges.
    pub constrained: Vec<([u32; 2], u32)>,
}

/// Counts for the report, summed over faces with `+=`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct RefacetStats {
    pub faces: u64,
    pub segments_in: u64,
    /// Segments with nothing left after clipping to the face.
    pub segments_outside: u64,
    /// Proper crossings found (segment–segment and segment–edge), over all rounds.
    pub crossings: u64,
    /// Points (endpoints, crossings) merged into another point.
    pub points_merged: u64,
    /// Endpoints (or crossings on the boundary) snapped to a split or corner between 1 and
    /// 4 `merge_tol` away.
    pub endpoints_snapped_far: u64,
    /// Input segments shorter than `merge_tol` (or collapsing to one point).
    pub segments_dropped_short: u64,
    /// Sub-segments shorter than `merge_tol` left out of the constraints.
    pub subsegments_dropped_short: u64,
    /// Constraints spade refused (would cross another): should stay 0.
    pub constraints_refused: u64,
    /// Refinement rounds run (at least one per face with segments).
    pub rounds: u64,
    /// Faces that hit [`MAX_ROUNDS`].
    pub rounds_capped: u64,
    pub output_triangles: u64,
    /// Faces whose segments were pulled inside after a missing split (set by the caller).
    pub retried_inside: u64,
    /// Segments left out of a face because they still met an edge away from its splits
    /// after being pulled inside (set by the caller): thin faces, where pulling toward the
    /// centroid runs along the edge.
    pub segments_dropped_missing_split: u64,
}

impl AddAssign for RefacetStats {
    fn add_assign(&mut self, o: Self) {
        self.faces += o.faces;
        self.segments_in += o.segments_in;
        self.segments_outside += o.segments_outside;
        self.crossings += o.crossings;
        self.points_merged += o.points_merged;
        self.endpoints_snapped_far += o.endpoints_snapped_far;
        self.segments_dropped_short += o.segments_dropped_short;
        self.subsegments_dropped_short += o.subsegments_dropped_short;
        self.constraints_refused += o.constraints_refused;
        self.rounds += o.rounds;
        self.rounds_capped += o.rounds_capped;
        self.output_triangles += o.output_triangles;
        self.retried_inside += o.retried_inside;
        self.segments_dropped_missing_split += o.segments_dropped_missing_split;
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RefacetError {
    #[error("face corners are not finite or not strictly counter-clockwise")]
    DegenerateFace,
    #[error("merge tolerance {0} must be finite and non-negative")]
    BadTolerance(f64),
    #[error("edge {edge} splits: {reason}")]
    BadSplits { edge: u8, reason: String },
    #[error("segment {segment} (tag {tag}) has a non-finite endpoint")]
    NonFiniteSegment { segment: usize, tag: u32 },
    #[error(
        "segment {segment} (tag {tag}) meets edge {edge} at ({x}, {y}), {distance} from the \
         nearest split or corner (merge tolerance {tol}): the caller must split the edge there",
        x = point.x, y = point.y
    )]
    MissingSplit {
        segment: usize,
        tag: u32,
        edge: u8,
        point: DVec2,
        distance: f64,
        tol: f64,
    },
    #[error("spade refused a point: {0}")]
    Insertion(String),
    #[error("internal refacet error: {0}")]
    Internal(String),
}

/// Splits one face along its segments. See the module documentation for the contract.
pub fn refacet_face(
    input: &FaceInput,
    merge_tol: f64,
    stats: &mut RefacetStats,
) -> Result<FaceOutput, RefacetError> {
    let c = input.corners;
    if !c.iter().all(|p| p.is_finite()) || !(orient2d(c[0], c[1], c[2]) > 0.0) {
        return Err(RefacetError::DegenerateFace);
    }
    if !(merge_tol.is_finite() && merge_tol >= 0.0) {
        return Err(RefacetError::BadTolerance(merge_tol));
    }
    for (k, splits) in input.edge_splits.iter().enumerate() {
        let mut prev = 0.0;
        for &t in splits {
            if !(t > prev && t < 1.0) {
                return Err(RefacetError::BadSplits {
                    edge: k as u8,
                    reason: format!("{splits:?} must be finite, strictly increasing, in (0, 1)"),
                });
            }
            prev = t;
        }
    }
    for (i, s) in input.segments.iter().enumerate() {
        if !(s.a.is_finite() && s.b.is_finite()) {
            return Err(RefacetError::NonFiniteSegment {
                segment: i,
                tag: s.tag,
            });
        }
    }
    stats.faces += 1;
    stats.segments_in += input.segments.len() as u64;

    if input.segments.is_empty() && input.edge_splits.iter().all(|s| s.is_empty()) {
        stats.output_triangles += 1;
        return Ok(FaceOutput {
            points: (0..3).map(|k| corner_point(c, k)).collect(),
            triangles: vec![[0, 1, 2]],
            constrained: Vec::new(),
        });
    }

    let mut arr = arrange::Arrangement::new(input, merge_tol);
    arr.add_segments(&input.segments, stats)?;
    arr.refine(stats)?;
    let planar = arr.finish(stats);
    let (triangles, constrained) = cdt::triangulate(&planar, stats)?;
    stats.output_triangles += triangles.len() as u64;

    let points = planar
        .nodes
        .iter()
        .map(|n| match n.kind {
            arrange::NodeKind::Corner(k) => corner_point(c, k as usize),
            arrange::NodeKind::Split { edge, t } => {
                let k = edge as usize;
                let mut bary = [0.0; 3];
                bary[k] = 1.0 - t;
                bary[(k + 1) % 3] = t;
                FacePoint {
                    bary,
                    on_edge: Some((edge, t)),
                    pos: n.p,
                }
            }
            arrange::NodeKind::Interior => FacePoint {
                bary: barycentric(c, n.p),
                on_edge: None,
                pos: n.p,
            },
        })
        .collect();
    Ok(FaceOutput {
        points,
        triangles,
        constrained,
    })
}

/// A face that cannot be re-triangulated (zero area: collinear corners, or two corners
/// welded together) but whose edges carry splits its neighbours use: the polygon of its
/// corners and splits, fanned from its centroid. The triangles have no area to shade, but
/// every split is a vertex on its edge, so the neighbours' split edges are matched exactly
/// (no crack, no T-junction). Points are laid out as [`FaceOutput::points`] says (corners,
/// splits in edge order, then the centroid); triangles follow the corners' order (not
/// necessarily strictly counter-clockwise: the face may have no area), `constrained` is
/// empty. `corners` only gives the points' `pos` (any values will do for a degenerate face).
pub fn fan_face(corners: [DVec2; 3], edge_splits: &[Vec<f64>; 3]) -> FaceOutput {
    let mut points: Vec<FacePoint> = (0..3).map(|k| corner_point(corners, k)).collect();
    let mut polygon: Vec<u32> = Vec::new();
    let mut split_points = Vec::new();
    for (k, splits) in edge_splits.iter().enumerate() {
        polygon.push(k as u32);
        let k1 = (k + 1) % 3;
        for &t in splits {
            let mut bary = [0.0; 3];
            bary[k] = 1.0 - t;
            bary[k1] = t;
            polygon.push((3 + split_points.len()) as u32);
            split_points.push(FacePoint {
                bary,
                on_edge: Some((k as u8, t)),
                pos: corners[k] * (1.0 - t) + corners[k1] * t,
            });
        }
    }
    points.extend(split_points);
    let centre = points.len() as u32;
    points.push(FacePoint {
        bary: [1.0 / 3.0; 3],
        on_edge: None,
        pos: (corners[0] + corners[1] + corners[2]) / 3.0,
    });
    let n = polygon.len();
    let mut triangles: Vec<[u32; 3]> = (0..n)
        .map(|i| {
            let t = [polygon[i], polygon[(i + 1) % n], centre];
            let m = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
            [t[m], t[(m + 1) % 3], t[(m + 2) % 3]]
        })
        .collect();
    triangles.sort_unstable();
    FaceOutput {
        points,
        triangles,
        constrained: Vec::new(),
    }
}

/// A face whose corners `k` and `k + 1` were welded together (`collapsed` = k) but whose
/// own corners are apart: a facet narrower than ε (a thin pipe's), which the bake still
/// shades over its whole length. Both of its long edges are the one welded edge, so they
/// carry the same splits (in opposite directions); the face is cut into bands between
/// matching splits (rungs across the face, one per split), each band two triangles, so
/// each band's value is decided inside it. A fan from the centroid ([`fan_face`]) joined
/// every split to the middle of the face instead, and a shadow crossing the face far from
/// the middle took the value of the triangle's centroid, a third of the way to it.
/// Falls back to [`fan_face`] when the long edges' splits do not pair up (or the collapsed
/// edge has splits). Points as [`fan_face`]'s, without the centroid.
pub fn ladder_face(
    corners: [DVec2; 3],
    edge_splits: &[Vec<f64>; 3],
    collapsed: usize,
) -> FaceOutput {
    let (base_in, apex, base_out) = ((collapsed + 1) % 3, (collapsed + 2) % 3, collapsed);
    // Edge `base_in` runs from corner base_in to the apex, edge `apex` from the apex to
    // corner base_out.
    let (up, down) = (&edge_splits[base_in], &edge_splits[apex]);
    if !edge_splits[collapsed].is_empty() || up.len() != down.len() {
        return fan_face(corners, edge_splits);
    }
    let mut points: Vec<FacePoint> = (0..3).map(|k| corner_point(corners, k)).collect();
    let mut first = [0u32; 3];
    for (k, splits) in edge_splits.iter().enumerate() {
        first[k] = points.len() as u32;
        let k1 = (k + 1) % 3;
        for &t in splits {
            let mut bary = [0.0; 3];
            bary[k] = 1.0 - t;
            bary[k1] = t;
            points.push(FacePoint {
                bary,
                on_edge: Some((k as u8, t)),
                pos: corners[k] * (1.0 - t) + corners[k1] * t,
            });
        }
    }
    let m = up.len() as u32;
    // Rung i (0 = the welded base, m + 1 = the apex): its point on edge `base_in` and on
    // edge `apex`; split j from the base on the first is split m − 1 − j on the second.
    let rung = |i: u32| -> [u32; 2] {
        if i == 0 {
            [base_in as u32, base_out as u32]
        } else {
            [first[base_in] + i - 1, first[apex] + m - i]
        }
    };
    let mut triangles = Vec::with_capacity(2 * m as usize + 1);
    for i in 0..m {
        let ([a, b], [c, d]) = (rung(i), rung(i + 1));
        triangles.push([a, c, d]);
        triangles.push([a, d, b]);
    }
    let [a, b] = rung(m);
    triangles.push([a, apex as u32, b]);
    for t in &mut triangles {
        let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
        *t = [t[k], t[(k + 1) % 3], t[(k + 2) % 3]];
    }
    triangles.sort_unstable();
    FaceOutput {
        points,
        triangles,
        constrained: Vec::new(),
    }
}

fn corner_point(c: [DVec2; 3], k: usize) -> FacePoint {
    let mut bary = [0.0; 3];
    bary[k] = 1.0;
    FacePoint {
        bary,
        on_edge: None,
        pos: c[k],
    }
}

/// Barycentric coordinates of an interior point: sub-triangle areas taken relative to the
/// point itself (no cancellation against the corners' absolute position), normalised by
/// their own sum, clamped to ≥ 0.
fn barycentric(c: [DVec2; 3], p: DVec2) -> [f64; 3] {
    let a = [
        (c[1] - p).perp_dot(c[2] - p),
        (c[2] - p).perp_dot(c[0] - p),
        (c[0] - p).perp_dot(c[1] - p),
    ]
    .map(|x| x.max(0.0));
    let s = a[0] + a[1] + a[2];
    if !(s > 0.0) {
        return [1.0 / 3.0; 3];
    }
    a.map(|x| x / s)
}
