//! Exact soft shadows of area lights and soft suns at a point: the emitter polygon minus the
//! occluders' projections seen from the point, integrated in closed form.
//!
//! For a receiving point `c` (offset off its surface like a shadow ray's origin) and an
//! emitter plane (the emitter's own plane; for a soft sun, the plane at unit distance toward
//! the sun, where its disk of directions is a polygon of half-angle tangents):
//! 1. the emitter polygon is clipped to the point's horizon (the receiver's tangent plane);
//! 2. the occluder triangles in the shaft (a frustum from `c` through the emitter's
//!    bounding rectangle, from the BVH) are clipped to the slab between `c` and the emitter
//!    plane and projected from `c` onto that plane;
//! 3. their union is subtracted from the emitter (`i_overlay`, a maintained polygon boolean
//!    crate with exact integer snapping; hand-written clipping of thousands of overlapping
//!    triangles is where robustness goes to die); it is handed the boundary loops of
//!    patches of projected triangles rather than the triangles themselves ([`Union`]),
//!    clipped to a box around the emitter so that `i_overlay`'s snapping grid stays fine,
//!    and
//! 4. the remaining polygons, holes negative, are integrated with Lambert's formula
//!    ([`lambert`]): ∫ cos θ dω, the irradiance per unit radiance.
//!
//! The value is occluded ÷ unoccluded, as the sampled reference computes it by rays.

use glam::{DVec2, DVec3};
use i_overlay::core::fill_rule::FillRule;
use i_overlay::core::overlay_rule::OverlayRule;
use i_overlay::float::single::SingleFloatOverlay;

use crate::accel::Bvh;
use crate::geom::polygon::{clip_box, clip_half_plane, clip_half_space, lambert, signed_area};
use crate::geom::{Aabb, Tolerance};
use crate::mesh::weld::{fast_map, FastMap};
use crate::reference::{Irradiance, ReceiverPoint};
use crate::scene::{Emitter, Light};

/// Exact shading of the soft lights of a bake.
pub struct SoftShader<'a> {
    /// Per light (report order): its emitter, `None` for hard lights.
    emitters: Vec<Option<Emitter>>,
    /// The occluder triangles, indexed as in `bvh`.
    triangles: &'a [[DVec3; 3]],
    /// Per triangle id its slot: the triangles numbered in the order the BVH's leaves are
    /// walked, so that a query reads what it finds (nearly) in sequence, not scattered
    /// over megabytes.
    slot_of: Vec<u32>,
    /// Per slot, the triangle.
    by_slot: Vec<[DVec3; 3]>,
    /// Per slot, its corners as vertex ids (bit-identical positions are one vertex), so
    /// that an edge shared by two triangles is recognized after projection.
    vertex_ids: Vec<[u32; 3]>,
    /// Per slot and edge k (corner k to k + 1): the slot across it times 2, plus 1 if that
    /// triangle runs along the edge the other way; [`NO_NEIGHBOUR`] on a boundary or
    /// non-manifold edge.
    neighbours: Vec<[u32; 3]>,
    bvh: &'a Bvh,
    ray_offset: f64,
    union: Union,
}

/// What [`SoftShader::shaft`] finds between a receiving triangle and an emitter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Shaft {
    /// Nothing can come between: the triangle is wholly lit.
    Clear,
    /// Only occluders at least as large as asked.
    LargeCasters,
    /// An occluder smaller than asked.
    SmallCaster,
}

/// What the occluders' projections are handed to the polygon union as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Union {
    /// Boundary loops: every projected triangle wound counter-clockwise, and edges that two
    /// of them traverse in opposite directions (neighbours facing the same way from the
    /// point) cancelled. The winding number of what is left is, at every point, the number
    /// of projected triangles covering it, so its non-zero region is their union; but
    /// `i_overlay` only sees the outlines of same-facing patches, not thousands of
    /// overlapping triangles. Triangles cut by the slab's planes stay single polygons.
    Loops,
    /// Every projected triangle as its own polygon: the plain construction, kept as the
    /// reference that the loops are tested against.
    Triangles,
}

/// A directed edge of a projected occluder triangle: welded vertex ids and the projection
/// of its start.
#[derive(Debug, Clone, Copy)]
struct ProjectedEdge {
    from: u32,
    to: u32,
    at: DVec2,
}

/// Chains directed edges into closed loops. Every vertex must have as many edges in as out
/// (true of the boundary of any sum of triangles, cancelled pairs removed), so a walk along
/// unused edges returns to its start. Deterministic (sorted by vertex ids).
fn boundary_loops(mut kept: Vec<ProjectedEdge>) -> Vec<Vec<DVec2>> {
    kept.sort_unstable_by_key(|e| (e.from, e.to));
    let n = kept.len();
    let mut used = vec![false; n];
    // Per vertex: the first edge out of it that may still be unused.
    let mut cursor: FastMap<u32, usize> = fast_map(n);
    let mut take = |v: u32, used: &[bool]| -> Option<usize> {
        let k = cursor
            .entry(v)
            .or_insert_with(|| kept.partition_point(|e| e.from < v));
        while *k < n && kept[*k].from == v && used[*k] {
            *k += 1;
        }
        (*k < n && kept[*k].from == v).then_some(*k)
    };
    let mut loops = Vec::new();
    for s in 0..n {
        if used[s] {
            continue;
        }
        used[s] = true;
        let start = kept[s].from;
        let mut contour = vec![kept[s].at];
        let mut v = kept[s].to;
        while v != start {
            // Always found (see above); a missing edge would only close the loop early.
            let Some(k) = take(v, &used) else { break };
            used[k] = true;
            contour.push(kept[k].at);
            v = kept[k].to;
        }
        loops.push(contour);
    }
    loops
}

/// Statistics of one evaluation (summed by callers that report them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PointStats {
    /// Occluder triangles whose projection reached the emitter.
    pub projected: u64,
}

/// Per triangle, its corners' ids among the distinct positions (by bit pattern).
fn weld_bits(triangles: &[[DVec3; 3]]) -> Vec<[u32; 3]> {
    let mut ids: FastMap<[u64; 3], u32> = fast_map(triangles.len());
    triangles
        .iter()
        .map(|t| {
            t.map(|p| {
                let next = ids.len() as u32;
                *ids.entry(p.to_array().map(f64::to_bits)).or_insert(next)
            })
        })
        .collect()
}

const NO_NEIGHBOUR: u32 = u32::MAX;

/// [`SoftShader::neighbours`] of triangles given by vertex ids.
fn edge_neighbours(vertex_ids: &[[u32; 3]]) -> Vec<[u32; 3]> {
    // (low, high, triangle, edge) of every triangle edge, sorted: an edge's sides are adjacent.
    let mut sides: Vec<(u32, u32, u32, u8)> = Vec::with_capacity(vertex_ids.len() * 3);
    for (t, v) in vertex_ids.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            if a != b {
                sides.push((a.min(b), a.max(b), t as u32, k as u8));
            }
        }
    }
    sides.sort_unstable();
    let mut out = vec![[NO_NEIGHBOUR; 3]; vertex_ids.len()];
    let mut i = 0;
    while i < sides.len() {
        let mut j = i + 1;
        while j < sides.len() && sides[j].0 == sides[i].0 && sides[j].1 == sides[i].1 {
            j += 1;
        }
        if j == i + 2 {
            let ((_, _, s, ks), (_, _, t, kt)) = (sides[i], sides[i + 1]);
            let forward = |t: u32, k: u8| vertex_ids[t as usize][k as usize] == sides[i].0;
            let opposite = (forward(s, ks) != forward(t, kt)) as u32;
            out[s as usize][ks as usize] = 2 * t + opposite;
            out[t as usize][kt as usize] = 2 * s + opposite;
        }
        i = j;
    }
    out
}

/// Per thread, which occluder triangles the current evaluation projected and how: a
/// generation stamp per triangle (so nothing is cleared between evaluations) and whether its
/// projection was reversed to wind counter-clockwise.
#[derive(Default)]
struct Marks {
    generation: u32,
    stamps: Vec<(u32, bool)>,
}

thread_local! {
    static MARKS: std::cell::RefCell<Marks> = std::cell::RefCell::new(Marks::default());
}

/// Relative margin under which a caster's longest edge counts as shorter than the receiving
/// triangle's in [`SoftShader::shaft`]: exact ties stay ties whatever a scaled or moved copy
/// of the scene rounds.
const SIZE_TIE: f64 = 1e-9;

impl<'a> SoftShader<'a> {
    pub fn new(
        lights: &[Light],
        triangles: &'a [[DVec3; 3]],
        bvh: &'a Bvh,
        tolerance: &Tolerance,
    ) -> SoftShader<'a> {
        let n = triangles.len();
        let mut slot_of = vec![u32::MAX; n];
        let mut in_order: Vec<u32> = Vec::with_capacity(n);
        let mut place = |id: u32| {
            if slot_of.get(id as usize) == Some(&u32::MAX) {
                slot_of[id as usize] = in_order.len() as u32;
                in_order.push(id);
            }
        };
        bvh.query_where(|_| true, &mut place);
        (0..n as u32).for_each(&mut place);
        let by_slot: Vec<[DVec3; 3]> = in_order.iter().map(|&id| triangles[id as usize]).collect();
        let vertex_ids = weld_bits(&by_slot);
        SoftShader {
            emitters: lights
                .iter()
                .map(|l| Emitter::of(l, tolerance.eps))
                .collect(),
            neighbours: edge_neighbours(&vertex_ids),
            vertex_ids,
            slot_of,
            by_slot,
            triangles,
            bvh,
            ray_offset: tolerance.ray_offset,
            union: Union::Loops,
        }
    }

    /// The same shader with the occluders' projections united as `union`.
    pub fn with_union(self, union: Union) -> SoftShader<'a> {
        SoftShader { union, ..self }
    }

    /// Whether light `l` is soft (shaded here).
    pub fn is_soft(&self, l: usize) -> bool {
        self.emitters.get(l).is_some_and(Option::is_some)
    }

    /// The exact irradiance from soft light `l` at `point`, with and without occluders, and
    /// whether the point faces away on an oriented surface (as [`crate::reference::Sampler`]
    /// defines it). A hard light gives [`Irradiance::NONE`].
    pub fn irradiance(&self, point: &ReceiverPoint, l: usize) -> (Irradiance, bool) {
        match self.emitters.get(l).and_then(Option::as_ref) {
            Some(e) => {
                let (irr, away, _) = self.evaluate(point, e);
                (irr, away)
            }
            None => (Irradiance::NONE, false),
        }
    }

    /// What can shadow part of the triangle `tri` from soft light `l`: the occluder
    /// triangles that meet the convex hull of `tri` and the emitter (for a soft sun, of `tri`
    /// swept along its cone of directions across the scene), not counting triangles in the
    /// plane of `tri` or of the emitter, nor triangles whose plane has the whole hull on one
    /// side (they cannot come between); [`Shaft::SmallCaster`] when one of them has its
    /// longest edge shorter than `small` (scene units). Conservative: the emitter stands for
    /// its bounding rectangle, and a triangle is "in" unless one hull plane has all its
    /// corners outside.
    pub fn shaft(&self, tri: &[DVec3; 3], l: usize, small: f64) -> Shaft {
        let Some(e) = self.emitters.get(l).and_then(Option::as_ref) else {
            return Shaft::Clear;
        };
        let (_, _, rect) = bounding_rect(&e.polygon);
        let mut pts: Vec<DVec3> = tri.to_vec();
        let bounds = self.bvh.bounds();
        if e.distant {
            let far = 2.0 * (bounds.diagonal() + (tri[0] - bounds.center()).length());
            for corner in tri {
                for q in rect {
                    let w = -e.direction + e.ex * q.x + e.ey * q.y;
                    pts.push(*corner + w * far);
                }
            }
        } else {
            pts.extend(rect.iter().map(|q| e.origin + e.ex * q.x + e.ey * q.y));
        }
        let scale = pts
            .iter()
            .map(|p| p.abs().max_element())
            .fold(bounds.diagonal(), f64::max);
        let slack = 1e-9 * scale;
        // Hull planes by brute force (few points): n·x ≤ d inside.
        let mut planes: Vec<(DVec3, f64)> = Vec::new();
        let k = pts.len();
        for i in 0..k {
            for j in i + 1..k {
                for m in j + 1..k {
                    let Some(n) = (pts[j] - pts[i]).cross(pts[m] - pts[i]).try_normalize() else {
                        continue;
                    };
                    let d = n.dot(pts[i]);
                    let (mut above, mut below) = (false, false);
                    for p in &pts {
                        let s = n.dot(*p) - d;
                        above |= s > slack;
                        below |= s < -slack;
                    }
                    match (above, below) {
                        (false, _) => planes.push((n, d + slack)),
                        (true, false) => planes.push((-n, -d + slack)),
                        _ => {}
                    }
                }
            }
        }
        if planes.is_empty() {
            return Shaft::SmallCaster;
        }
        let in_plane = |t: &[DVec3; 3], n: DVec3, d: f64| {
            n != DVec3::ZERO && t.iter().all(|p| (n.dot(*p) - d).abs() <= slack * 4.0)
        };
        let rn = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
        let rd = rn.dot(tri[0]);
        let en = e.direction;
        let ed = en.dot(e.origin);
        let box_in = |b: &Aabb| {
            planes.iter().all(|(n, d)| {
                let x = DVec3::new(
                    if n.x > 0.0 { b.min.x } else { b.max.x },
                    if n.y > 0.0 { b.min.y } else { b.max.y },
                    if n.z > 0.0 { b.min.z } else { b.max.z },
                );
                n.dot(x) <= *d
            })
        };
        let mut found = Shaft::Clear;
        self.bvh.query_where(box_in, |id| {
            if found == Shaft::SmallCaster {
                return;
            }
            let t = &self.triangles[id as usize];
            if planes.iter().any(|(n, d)| t.iter().all(|p| n.dot(*p) > *d)) {
                return;
            }
            if in_plane(t, rn, rd) || (!e.distant && in_plane(t, en, ed)) {
                return;
            }
            if beside_hull(t, &pts, slack) {
                return;
            }
            let longest = (0..3)
                .map(|k| (t[(k + 1) % 3] - t[k]).length())
                .fold(0.0, f64::max);
            // Shorter beyond rounding: a caster as long as the triangle (a unit box's face
            // over a unit grid cell's diagonal) is large at every scale.
            found = if longest < small * (1.0 - SIZE_TIE) {
                Shaft::SmallCaster
            } else {
                Shaft::LargeCasters
            };
        });
        found
    }

    /// The edges of the projected triangles `whole`, each wound counter-clockwise, less the
    /// edges that a neighbour in `whole` runs along the other way (same facing from the
    /// point).
    fn uncancelled_edges(&self, whole: &[(u32, [DVec2; 3], bool)]) -> Vec<ProjectedEdge> {
        let n = self.by_slot.len();
        MARKS.with_borrow_mut(|marks| {
            marks.generation = marks.generation.wrapping_add(1);
            if marks.generation == 0 || marks.stamps.len() < n {
                marks.stamps.clear();
                marks.stamps.resize(n, (0, false));
                marks.generation = 1;
            }
            let generation = marks.generation;
            for &(slot, _, reversed) in whole {
                marks.stamps[slot as usize] = (generation, reversed);
            }
            let mut edges = Vec::with_capacity(whole.len());
            for &(slot, q, reversed) in whole {
                let v = self.vertex_ids[slot as usize];
                for k in 0..3 {
                    let across = self.neighbours[slot as usize][k];
                    if across != NO_NEIGHBOUR {
                        let (stamp, other) = marks.stamps[(across / 2) as usize];
                        // Traversed the other way by the neighbour: cancelled.
                        if stamp == generation && (reversed ^ other ^ (across & 1 == 1)) {
                            continue;
                        }
                    }
                    let (a, b) = (k, (k + 1) % 3);
                    let (a, b) = if reversed { (b, a) } else { (a, b) };
                    edges.push(ProjectedEdge {
                        from: v[a],
                        to: v[b],
                        at: q[a],
                    });
                }
            }
            edges
        })
    }

    /// [`Self::irradiance`] with statistics.
    ///
    /// A two-sided (not oriented) point takes the side that sees more of the light, by
    /// visible fraction: an emitter can straddle the receiver's plane, and the inside of a
    /// box left open below sees none of it.
    pub fn evaluate(&self, point: &ReceiverPoint, e: &Emitter) -> (Irradiance, bool, PointStats) {
        let p = point.position;
        let toward = if e.distant {
            -e.direction
        } else {
            (e.origin - p).normalize_or_zero()
        };
        let facing = point.normal.dot(toward);
        if point.oriented {
            let (irr, stats) = self.evaluate_side(p, point.normal, e);
            return (irr, facing <= 0.0, stats);
        }
        let front = if facing >= 0.0 {
            point.normal
        } else {
            -point.normal
        };
        let (a, sa) = self.evaluate_side(p, front, e);
        let (b, sb) = self.evaluate_side(p, -front, e);
        let stats = PointStats {
            projected: sa.projected + sb.projected,
        };
        let pick = match (a.unoccluded > 0.0, b.unoccluded > 0.0) {
            (true, true) if b.visibility(false) > a.visibility(false) => b,
            (false, true) => b,
            _ => a,
        };
        (pick, false, stats)
    }

    /// The irradiance at `p` on the side of unit normal `side`.
    fn evaluate_side(&self, p: DVec3, side: DVec3, e: &Emitter) -> (Irradiance, PointStats) {
        let mut stats = PointStats::default();
        let c = p + side * self.ray_offset;

        // The projection plane: origin `o`, depth axis `m` (from c toward the plane), depth h.
        let m = -e.direction;
        let (o, h) = if e.distant {
            (c + m, 1.0)
        } else {
            let h = (c - e.origin).dot(e.direction);
            if !(h > self.ray_offset) {
                return (Irradiance::NONE, stats); // behind the emitter
            }
            (e.origin, h)
        };
        let to_plane = o - c;
        let w3 = |q: DVec2| to_plane + e.ex * q.x + e.ey * q.y;

        // 1. The emitter above the horizon.
        let (a0, au, av) = (side.dot(to_plane), side.dot(e.ex), side.dot(e.ey));
        let lit = clip_half_plane(&e.polygon, |q| a0 + au * q.x + av * q.y);
        let norm = if e.distant { e.solid_angle } else { 1.0 };
        let unoccluded = if lit.len() >= 3 {
            lambert(lit.iter().map(|&q| w3(q)), side).abs() / norm
        } else {
            0.0
        };
        if !(unoccluded > 0.0) {
            return (Irradiance::NONE, stats);
        }

        // 2. Occluders in the frustum through the emitter's bounding rectangle.
        let (lo, hi, rect) = bounding_rect(&lit);
        let centre = w3((lo + hi) * 0.5);
        let mut planes: Vec<(DVec3, f64)> = Vec::with_capacity(6);
        for k in 0..4 {
            let n = w3(rect[k]).cross(w3(rect[(k + 1) % 4]));
            let n = if n.dot(centre) < 0.0 { -n } else { n };
            planes.push((n, n.dot(c)));
        }
        let near = self.ray_offset;
        planes.push((m, m.dot(c) + near));
        if !e.distant {
            planes.push((-m, -(m.dot(c) + h - near)));
        }
        let box_inside = |b: &Aabb| {
            planes.iter().all(|(n, d)| {
                let x = DVec3::new(
                    if n.x > 0.0 { b.max.x } else { b.min.x },
                    if n.y > 0.0 { b.max.y } else { b.min.y },
                    if n.z > 0.0 { b.max.z } else { b.min.z },
                );
                n.dot(x) >= *d
            })
        };
        let margin = (hi - lo).max_element() * 1e-6;
        let (blo, bhi) = (lo - DVec2::splat(margin), hi + DVec2::splat(margin));
        let depth = |x: DVec3| (x - c).dot(m);
        let project = |x: DVec3, d: f64| {
            let q = (x - c) * (h / d) - to_plane;
            DVec2::new(q.dot(e.ex), q.dot(e.ey))
        };
        let mut clips: Vec<Vec<[f64; 2]>> = Vec::new();
        // Triangles whole in the slab: (slot, projected corners, reversed).
        let mut whole: Vec<(u32, [DVec2; 3], bool)> = Vec::new();
        self.bvh.query_where(box_inside, |id| {
            let Some(&slot) = self.slot_of.get(id as usize) else {
                return;
            };
            let t = &self.by_slot[slot as usize];
            let d = t.map(depth);
            let in_slab = d.iter().all(|&x| x >= near && (e.distant || x <= h - near));
            if in_slab && self.union == Union::Loops {
                // Whole in the slab: its edges go to the loops, counter-clockwise.
                let q = [0, 1, 2].map(|k| project(t[k], d[k]));
                let (qlo, qhi) = (q[0].min(q[1]).min(q[2]), q[0].max(q[1]).max(q[2]));
                if qlo.x > bhi.x || qlo.y > bhi.y || qhi.x < blo.x || qhi.y < blo.y {
                    return;
                }
                let area = (q[1] - q[0]).perp_dot(q[2] - q[0]);
                if area == 0.0 || !area.is_finite() {
                    return;
                }
                stats.projected += 1;
                whole.push((slot, q, area < 0.0));
                return;
            }
            let mut poly = clip_half_space(t, |x| depth(x) - near);
            if !e.distant {
                poly = clip_half_space(&poly, |x| h - near - depth(x));
            }
            if poly.len() < 3 {
                return;
            }
            let proj: Vec<DVec2> = poly.iter().map(|&x| project(x, depth(x))).collect();
            let mut cut = clip_box(&proj, blo, bhi);
            if cut.len() < 3 {
                return;
            }
            let area = signed_area(&cut);
            if area == 0.0 || !area.is_finite() {
                return;
            }
            if area < 0.0 {
                cut.reverse();
            }
            stats.projected += 1;
            clips.push(cut.iter().map(|q| [q.x, q.y]).collect());
        });
        for contour in boundary_loops(self.uncancelled_edges(&whole)) {
            let cut = clip_box(&contour, blo, bhi);
            // Not reoriented: a loop may bound a hole of its patch.
            let area = signed_area(&cut);
            if cut.len() >= 3 && area != 0.0 && area.is_finite() {
                clips.push(cut.iter().map(|q| [q.x, q.y]).collect());
            }
        }
        if clips.is_empty() {
            let irr = Irradiance {
                occluded: unoccluded,
                unoccluded,
                rays: 0,
            };
            return (irr, stats);
        }

        // 3–4. Emitter minus the union of the projections, integrated.
        let subject: Vec<[f64; 2]> = lit.iter().map(|q| [q.x, q.y]).collect();
        let shapes = subject.overlay(&clips, OverlayRule::Difference, FillRule::NonZero);
        let mut visible = 0.0;
        for shape in &shapes {
            for (k, contour) in shape.iter().enumerate() {
                let e3 = lambert(contour.iter().map(|q| w3(DVec2::new(q[0], q[1]))), side).abs();
                visible += if k == 0 { e3 } else { -e3 };
            }
        }
        let occluded = (visible / norm).clamp(0.0, unoccluded);
        let irr = Irradiance {
            occluded,
            unoccluded,
            rays: 0,
        };
        (irr, stats)
    }
}

/// Whether the hull of `pts` lies on one closed side of the plane of triangle `t` (within
/// `slack`, a rounding bound): then no segment between two points of the hull crosses that
/// plane, so `t` can hide nothing in it. A wall of a closed room has the whole room on its
/// inner side, however much of the room's hull it touches.
fn beside_hull(t: &[DVec3; 3], pts: &[DVec3], slack: f64) -> bool {
    let Some(n) = (t[1] - t[0]).cross(t[2] - t[0]).try_normalize() else {
        return false;
    };
    let d = n.dot(t[0]);
    let (mut above, mut below) = (false, false);
    for p in pts {
        let s = n.dot(*p) - d;
        above |= s > slack;
        below |= s < -slack;
    }
    !(above && below)
}

/// The bounding rectangle of a non-empty 2-D polygon: its low and high corners, and its
/// four corners counter-clockwise from the low one.
fn bounding_rect(poly: &[DVec2]) -> (DVec2, DVec2, [DVec2; 4]) {
    let (mut lo, mut hi) = (poly[0], poly[0]);
    for q in poly {
        lo = lo.min(*q);
        hi = hi.max(*q);
    }
    let rect = [
        DVec2::new(lo.x, lo.y),
        DVec2::new(hi.x, lo.y),
        DVec2::new(hi.x, hi.y),
        DVec2::new(lo.x, hi.y),
    ];
    (lo, hi, rect)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::EpsilonSpec;
    use crate::reference::Sampler;
    use crate::scene::testutil::quad_of;
    use crate::scene::LightKind;

    fn rect_light(w: f64, h: f64, at: DVec3) -> Light {
        crate::scene::testutil::downward_area_light(
            LightKind::Rect {
                width: w,
                height: h,
            },
            at,
        )
    }

    fn quad(y: f64, x0: f64, x1: f64, z0: f64, z1: f64) -> [[DVec3; 3]; 2] {
        let p = [
            DVec3::new(x0, y, z0),
            DVec3::new(x1, y, z0),
            DVec3::new(x1, y, z1),
            DVec3::new(x0, y, z1),
        ];
        [[p[0], p[1], p[2]], [p[0], p[2], p[3]]]
    }

    fn up(x: f64, z: f64) -> ReceiverPoint {
        ReceiverPoint {
            position: DVec3::new(x, 0.0, z),
            normal: DVec3::Y,
            oriented: false,
        }
    }

    /// Point-to-parallel-rectangle form factor, point below a corner (a × b at height c).
    fn corner_form_factor(a: f64, b: f64, c: f64) -> f64 {
        let (x, y) = (a / c, b / c);
        let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
        (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
    }

    fn compare_with_rays(lights: &[Light], tris: &[[DVec3; 3]], points: &[ReceiverPoint]) {
        let tol = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 10.0);
        let bvh = Bvh::build(tris);
        let soft = SoftShader::new(lights, tris, &bvh, &tol);
        let sampler = Sampler {
            occluders: &bvh,
            tolerance: &tol,
            area_samples: 16384,
        };
        for (i, p) in points.iter().enumerate() {
            let (a, away) = soft.irradiance(p, 0);
            let (s, _) = sampler.irradiance(p, &lights[0], i as u64);
            let (va, vs) = (a.visibility(away), s.visibility(away));
            assert!(
                (a.unoccluded - s.unoccluded).abs() <= 0.02 * s.unoccluded + 1e-12,
                "{i}: unoccluded {} vs {}",
                a.unoccluded,
                s.unoccluded
            );
            assert!(
                (va - vs).abs() < 0.01,
                "{i} at {}: exact {va} sampled {vs}",
                p.position
            );
            assert!((0.0..=1.0).contains(&va));
        }
    }

    #[test]
    fn unoccluded_rect_is_the_closed_form() {
        let tol = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 10.0);
        let bvh = Bvh::build(&[]);
        // 1 × 2 light at height 1, the point below its corner.
        let light = rect_light(1.0, 2.0, DVec3::new(0.5, 1.0, -1.0));
        let soft = SoftShader::new(std::slice::from_ref(&light), &[], &bvh, &tol);
        let (irr, _) = soft.irradiance(&up(0.0, 0.0), 0);
        let want = std::f64::consts::PI * corner_form_factor(1.0, 2.0, 1.0);
        assert!(
            (irr.unoccluded - want).abs() < 1e-7,
            "{} {want}",
            irr.unoccluded
        );
        assert_eq!(irr.occluded, irr.unoccluded);
        // Above the light: nothing.
        let above = ReceiverPoint {
            position: DVec3::new(0.0, 2.0, 0.0),
            ..up(0.0, 0.0)
        };
        assert_eq!(soft.irradiance(&above, 0).0.unoccluded, 0.0);
    }

    #[test]
    fn half_and_fully_occluded_points() {
        let light = rect_light(1.0, 1.0, DVec3::new(0.0, 2.0, 0.0));
        // A blocker at height 1 covering x < 0 entirely (far beyond the light's shaft).
        let tris = quad(1.0, -10.0, 0.0, -10.0, 10.0);
        let tol = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 10.0);
        let bvh = Bvh::build(&tris);
        let lights = [light];
        let soft = SoftShader::new(&lights, &tris, &bvh, &tol);
        // Directly below the blocker's edge: exactly half the light (by symmetry).
        let (irr, _) = soft.irradiance(&up(0.0, 0.0), 0);
        assert!((irr.visibility(false) - 0.5).abs() < 1e-9, "{irr:?}");
        // Far under the blocker: umbra; far outside: fully lit.
        assert_eq!(soft.irradiance(&up(-3.0, 0.0), 0).0.visibility(false), 0.0);
        assert_eq!(soft.irradiance(&up(3.0, 0.0), 0).0.visibility(false), 1.0);
    }

    #[test]
    fn walls_of_a_closed_room_cast_nothing_and_casters_are_sized() {
        let tol = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 3.5);
        let light = rect_light(0.5, 0.4, DVec3::new(0.0, 1.98, 0.0));
        let lights = [light];
        let floor = quad(0.0, -1.0, 1.0, -1.0, 1.0);
        let wall = quad_of([
            DVec3::new(-1.0, 0.0, -1.0),
            DVec3::new(-1.0, 2.0, -1.0),
            DVec3::new(-1.0, 2.0, 1.0),
            DVec3::new(-1.0, 0.0, 1.0),
        ]);
        let room = crate::scene::testutil::closed_room;
        // Every wall touches the hull of a floor or wall triangle and the light, but has the
        // whole room on one side: it can hide nothing.
        let empty = room(&[]);
        let bvh = Bvh::build(&empty);
        let soft = SoftShader::new(&lights, &empty, &bvh, &tol);
        for t in floor.iter().chain(&wall) {
            assert_eq!(soft.shaft(t, 0, f64::INFINITY), Shaft::Clear, "{t:?}");
        }
        // A 0.4 m block on the floor is in the floor's shaft: a small caster for the floor's
        // 2.8 m triangles, not for triangles shorter than its own edges.
        let mut block: Vec<[DVec3; 3]> = quad(0.4, -0.2, 0.2, -0.2, 0.2).to_vec();
        block.extend(quad_of([
            DVec3::new(-0.2, 0.0, 0.2),
            DVec3::new(0.2, 0.0, 0.2),
            DVec3::new(0.2, 0.4, 0.2),
            DVec3::new(-0.2, 0.4, 0.2),
        ]));
        let with_block = room(&block);
        let bvh = Bvh::build(&with_block);
        let soft = SoftShader::new(&lights, &with_block, &bvh, &tol);
        let longest = 8f64.sqrt();
        assert_eq!(soft.shaft(&floor[0], 0, longest), Shaft::SmallCaster);
        assert_eq!(soft.shaft(&floor[0], 0, 0.5), Shaft::LargeCasters);
        // The ceiling is behind the light: nothing between.
        let ceiling = quad(2.0, -1.0, 1.0, -1.0, 1.0);
        assert_eq!(soft.shaft(&ceiling[0], 0, longest), Shaft::Clear);
    }

    #[test]
    fn exact_matches_many_rays_with_overlapping_occluders() {
        let light = rect_light(1.0, 0.6, DVec3::new(0.0, 2.0, 0.0));
        let mut tris: Vec<[DVec3; 3]> = Vec::new();
        tris.extend(quad(1.0, -0.6, 0.1, -0.3, 0.4));
        tris.extend(quad(1.3, -0.2, 0.5, -0.5, 0.1)); // overlaps the first in projection
                                                      // A tilted triangle crossing the point's level would be clipped: one below the
                                                      // receiver plane and above it.
        tris.push([
            DVec3::new(0.4, -0.5, 0.3),
            DVec3::new(0.9, 1.5, 0.3),
            DVec3::new(0.9, 1.5, 0.8),
        ]);
        let points: Vec<ReceiverPoint> = (0..12)
            .map(|i| {
                let t = i as f64 / 11.0;
                up(-1.2 + 2.4 * t, 0.5 - t)
            })
            .collect();
        compare_with_rays(&[light], &tris, &points);
    }

    #[test]
    fn tilted_receiver_and_disk_and_soft_sun() {
        let tris: Vec<[DVec3; 3]> = quad(1.0, -0.3, 0.3, -0.2, 0.2).to_vec();
        let tilted = |x: f64| ReceiverPoint {
            position: DVec3::new(x, 0.0, 0.1),
            normal: DVec3::new(0.6, 0.8, 0.0),
            oriented: true,
        };
        let points: Vec<ReceiverPoint> = (0..8).map(|i| tilted(-1.0 + 0.3 * i as f64)).collect();
        let mut disk = rect_light(1.0, 1.0, DVec3::new(0.2, 2.0, 0.0));
        disk.kind = LightKind::Disk { diameter: 1.2 };
        compare_with_rays(&[disk], &tris, &points);
        let sun = Light {
            kind: LightKind::SoftSun {
                angular_diameter: 20f64.to_radians(),
            },
            direction: DVec3::new(0.2, -1.0, 0.1).normalize(),
            ..rect_light(1.0, 1.0, DVec3::ZERO)
        };
        let points: Vec<ReceiverPoint> = (0..10).map(|i| up(-0.5 + 0.1 * i as f64, 0.05)).collect();
        compare_with_rays(&[sun], &tris, &points);
    }

    /// A random height field of `n` × `n` cells over [-1, 1]², heights from `heights`
    /// (folded, so that seen from below some of its triangles face each way; some above the
    /// light or below the receiver, so that the slab cuts them), every other triangle's
    /// winding flipped when `mixed`.
    fn height_field(n: usize, heights: &[f64], mixed: bool) -> Vec<[DVec3; 3]> {
        let at = |i: usize, j: usize| {
            let s = |k: usize| -1.0 + 2.0 * k as f64 / n as f64;
            DVec3::new(s(i), heights[(i * (n + 1) + j) % heights.len()], s(j))
        };
        let mut tris = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                tris.push([a, b, c]);
                tris.push(if mixed && (i + j) % 2 == 1 {
                    [a, d, c]
                } else {
                    [a, c, d]
                });
            }
        }
        tris
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 256,
            ..proptest::prelude::ProptestConfig::default()
        })]

        /// The boundary loops of patches give the same visible part of the light as the
        /// union of every projected triangle on its own.
        #[test]
        fn patch_loops_match_the_per_triangle_union(
            n in 1usize..7,
            heights in proptest::collection::vec(-0.3f64..2.4, 4..64),
            mixed in proptest::bool::ANY,
            points in proptest::collection::vec((-1.5f64..1.5, -1.5f64..1.5, -0.6f64..0.6), 1..6),
        ) {
            let tris = height_field(n, &heights, mixed);
            let light = rect_light(1.0, 0.6, DVec3::new(0.1, 2.0, -0.05));
            let lights = [light];
            let tol = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 10.0);
            let bvh = Bvh::build(&tris);
            let loops = SoftShader::new(&lights, &tris, &bvh, &tol);
            let single = SoftShader::new(&lights, &tris, &bvh, &tol).with_union(Union::Triangles);
            for (x, z, tilt) in points {
                let p = ReceiverPoint {
                    position: DVec3::new(x, 0.0, z),
                    normal: DVec3::new(tilt, 1.0, 0.0).normalize(),
                    oriented: false,
                };
                let (a, _) = loops.irradiance(&p, 0);
                let (b, _) = single.irradiance(&p, 0);
                proptest::prop_assert!(a.unoccluded == b.unoccluded);
                // Both are exact up to i_overlay's snapping to integers over the input's
                // bounding box (about 1e-9 of it), which differs between the two inputs.
                proptest::prop_assert!(
                    (a.occluded - b.occluded).abs() <= 1e-7 * b.unoccluded,
                    "at {}: loops {} triangles {} of {}", p.position, a.occluded, b.occluded,
                    b.unoccluded
                );
            }
        }
    }
}
