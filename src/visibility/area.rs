//! Area-light events with one generator on the emitter (as in the paper's soft shadows):
//! the EV swaths (an emitter corner and an occluder edge) and the VE wedges (an emitter
//! edge and an occluder vertex), with the VV and VEE extremal stabbing lines that cut them.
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
//! Across such a surface the irradiance of the emitter changes its derivative, so the
//! segments go to the receivers tagged with the area light: the faces are split along them,
//! and the exact per-vertex shading and the refinement of [`crate::shade`] start from a mesh
//! whose edges already follow the penumbra's outline.
//!
//! Not covered: EEE swaths (an emitter edge and two occluder edges: ruled quadrics whose
//! traces are conics) and the E4 lines that end them, and events with no generator on the
//! emitter; the refinement places vertices along them. Disks and soft suns are regular
//! polygons of many sides approximating a smooth outline: their corners and edges are not
//! events of the real light, so only emitters with few corners are traced.

use glam::DVec3;
use rayon::prelude::*;

use super::silhouette::{classify_vertex, VertexRole};
use super::{
    family_boundaries, swath, Discontinuity, FaceRef, LineFamily, SceneFaces, VisibilityStats,
};
use crate::scene::{Emitter, Light};

/// Which events of area lights are traced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AreaEvents {
    /// None: the refinement alone places vertices in penumbrae.
    Off,
    /// The EV swaths from the emitters' corners.
    Corners,
    /// The EV swaths and the VE wedges of the emitters' edges.
    CornersAndEdges,
}

/// Emitters with more corners than this (disks, soft suns, large merged emissive polygons)
/// are shaded without events.
pub const MAX_EVENT_CORNERS: usize = 8;

/// The EV (and with [`AreaEvents::CornersAndEdges`] the VE) events of every area light
/// with at most [`MAX_EVENT_CORNERS`] corners,
/// tagged with its light index, in a deterministic order (light; EV: corner, occluder,
/// edge; then VE: emitter edge, occluder, vertex).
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
    let wedges = events == AreaEvents::CornersAndEdges;
    for (l, light) in lights.iter().enumerate() {
        light_events(
            faces, occluders, light, l as u32, eps, wedges, &mut all, &mut stats,
        );
    }
    (all, stats)
}

/// The events of one light (`light`, tagged `l`): the EV swaths from its corners, then,
/// with `wedges`, the VE wedges of its edges. Nothing for distant emitters or emitters with
/// more than [`MAX_EVENT_CORNERS`] corners.
#[allow(clippy::too_many_arguments)]
fn light_events(
    faces: &SceneFaces,
    occluders: &[usize],
    light: &Light,
    l: u32,
    eps: f64,
    wedges: bool,
    all: &mut Vec<Discontinuity>,
    stats: &mut VisibilityStats,
) {
    let Some(e) = Emitter::of(light, eps) else {
        return;
    };
    if e.distant || e.polygon.len() > MAX_EVENT_CORNERS {
        return;
    }
    let plane_offset = e.direction.dot(e.origin);
    // The emitter lights one side of its plane: an edge with no end beyond it by more than
    // ε casts no event (this drops the emitter's own mesh, which lies in it); a vertex
    // casts none unless it is beyond it.
    let beyond = |p: DVec3| e.direction.dot(p) - plane_offset > eps;
    let casts = |a: DVec3, b: DVec3| beyond(a) || beyond(b);
    let corners = e.corners();
    for &corner in &corners {
        stats.emitter_corners += 1;
        let family = LineFamily::Point { pos: corner };
        family_boundaries(faces, occluders, &family, &casts, l, eps, all, stats);
    }
    if !wedges {
        return;
    }
    for k in 0..corners.len() {
        let edge = (corners[k], corners[(k + 1) % corners.len()]);
        stats.emitter_edges += 1;
        vertex_wedges(faces, occluders, edge, &beyond, l, eps, all, stats);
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
) {
    for &i in occluders {
        let mesh = &faces.prepared.instances[i];
        // The faces around each welded vertex (global ids), in face order.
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
                    let wedges: Vec<[DVec3; 2]> = own
                        .iter()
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
                        .collect();
                    st.vertices_tested += 1;
                    if !grazed_from_edge(pos, &wedges, edge, eps) {
                        return (out, st);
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
                    );
                    for p in pieces {
                        // A closed surface's face turned from the lines is in its own
                        // shadow there: no boundary to draw.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{prepared_exact, Prepared};
    use crate::scene::LightKind;

    const EPS: f64 = 1e-4;

    fn light(kind: LightKind, at: DVec3) -> Light {
        crate::scene::testutil::downward_area_light(kind, at)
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
        light_events(&faces, &[1], light, 0, EPS, false, &mut all, &mut stats);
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
    fn no_events_behind_the_emitter_or_from_smooth_emitters() {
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
        let disk = light(LightKind::Disk { diameter: 0.4 }, DVec3::new(0.0, 2.0, 0.0));
        let (discs, stats) = events(&[disk]);
        assert_eq!(stats.emitter_corners, 0);
        assert!(discs.is_empty());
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
                vertex_wedges(&faces, &[1], edge, &beyond, 0, EPS, &mut out, &mut st);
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
        let mut tris = Vec::new();
        for axis in [1u32, 2, 4] {
            for side in [0u32, axis] {
                // The four corners of the face with bit `axis` = side.
                let f: Vec<u32> = (0..8u32).filter(|k| k & axis == side).collect();
                tris.push([f[0], f[1], f[3]]);
                tris.push([f[0], f[3], f[2]]);
            }
        }
        let per_edge = wedge_segments((pos.clone(), tris));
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
}
