//! The spade step: insert every node, constrain the boundary polygon and the chain edges with
//! `try_add_constraint` (the arrangement guarantees they do not cross), keep the triangles
//! inside the polygon.

use spade::handles::{FixedDirectedEdgeHandle, FixedVertexHandle};
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

use glam::DVec2;

use super::arrange::Planar;
use super::predicates::orient2d;
use super::{RefacetError, RefacetStats};

type Cdt = ConstrainedDelaunayTriangulation<Point2<f64>>;

fn edge_vertices(cdt: &Cdt, e: FixedDirectedEdgeHandle) -> [u32; 2] {
    let e = cdt.directed_edge(e);
    let (a, b) = (e.from().fix().index() as u32, e.to().fix().index() as u32);
    if a < b {
        [a, b]
    } else {
        [b, a]
    }
}

/// Triangles (counter-clockwise, sorted, smallest index first) and constrained edges with
/// their tags (sorted), in the numbering of `planar.nodes`.
#[allow(clippy::type_complexity)]
pub(super) fn triangulate(
    planar: &Planar,
    stats: &mut RefacetStats,
) -> Result<(Vec<[u32; 3]>, Vec<([u32; 2], u32)>), RefacetError> {
    let mut cdt = Cdt::new();
    for (i, n) in planar.nodes.iter().enumerate() {
        let h = cdt
            .insert(Point2::new(n.p.x, n.p.y))
            .map_err(|e| RefacetError::Insertion(format!("{e:?} at ({}, {})", n.p.x, n.p.y)))?;
        if h.index() != i {
            return Err(RefacetError::Internal(format!(
                "point {i} at ({}, {}) coincides with point {}",
                n.p.x,
                n.p.y,
                h.index()
            )));
        }
    }
    let v = FixedVertexHandle::from_index;

    let mut walls = Vec::new();
    let np = planar.polygon.len();
    for i in 0..np {
        let (a, b) = (planar.polygon[i], planar.polygon[(i + 1) % np]);
        let added = cdt.try_add_constraint(v(a as usize), v(b as usize));
        if added.is_empty() {
            stats.constraints_refused += 1;
        }
        walls.extend(added);
    }

    let mut constrained = Vec::new();
    for ([a, b], tags) in &planar.constraints {
        let added = cdt.try_add_constraint(v(*a as usize), v(*b as usize));
        if added.is_empty() {
            stats.constraints_refused += 1;
        }
        for e in added {
            let ends = edge_vertices(&cdt, e);
            constrained.extend(tags.iter().map(|&t| (ends, t)));
        }
    }
    constrained.sort_unstable();
    constrained.dedup();

    // Flood fill from the face left of the first boundary edge, not crossing the polygon.
    let mut wall = vec![false; cdt.num_undirected_edges()];
    for e in &walls {
        wall[e.as_undirected().index()] = true;
    }
    let seed = cdt
        .get_edge_from_neighbors(v(planar.polygon[0] as usize), v(planar.polygon[1] as usize))
        .and_then(|e| e.face().as_inner())
        .ok_or_else(|| RefacetError::Internal("no triangle inside the first boundary edge".into()))?
        .fix();
    let mut inside = vec![false; cdt.num_all_faces()];
    inside[seed.index()] = true;
    let mut stack = vec![seed];
    while let Some(f) = stack.pop() {
        for e in cdt.face(f).adjacent_edges() {
            if wall[e.as_undirected().fix().index()] {
                continue;
            }
            let Some(nb) = e.rev().face().as_inner() else {
                return Err(RefacetError::Internal(
                    "the boundary polygon is not closed in the triangulation".into(),
                ));
            };
            let nb = nb.fix();
            if !inside[nb.index()] {
                inside[nb.index()] = true;
                stack.push(nb);
            }
        }
    }

    let mut triangles = Vec::new();
    for f in cdt.inner_faces() {
        if !inside[f.fix().index()] {
            continue;
        }
        let vs = f.vertices();
        let p = vs.map(|h| {
            let q = h.position();
            glam::DVec2::new(q.x, q.y)
        });
        if !(orient2d(p[0], p[1], p[2]) > 0.0) {
            return Err(RefacetError::Internal(format!(
                "triangle {:?} is not strictly counter-clockwise",
                vs.map(|h| h.fix().index())
            )));
        }
        triangles.push(smallest_first(vs.map(|h| h.fix().index() as u32)));
    }
    let mut fixed: std::collections::HashSet<[u32; 2]> =
        walls.iter().map(|&e| edge_vertices(&cdt, e)).collect();
    fixed.extend(constrained.iter().map(|&(ends, _)| ends));
    let pos: Vec<DVec2> = planar.nodes.iter().map(|n| n.p).collect();
    canonical_diagonals(&pos, &mut triangles, &fixed);
    triangles.sort_unstable();
    Ok((triangles, constrained))
}

/// Two triangles whose four corners are cocircular to within this angle (radians: the
/// opposite angles' sum off π) are both Delaunay; which diagonal spade keeps then follows
/// the rounding of the coordinates, so it changes when the scene is scaled or moved.
const COCIRCULAR_ANGLE: f64 = 1e-9;

/// A triangle's corners rotated (orientation kept) to start at its smallest index.
fn smallest_first(t: [u32; 3]) -> [u32; 3] {
    let m = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
    [t[m], t[(m + 1) % 3], t[(m + 2) % 3]]
}

/// Flips every free edge whose quadrilateral is cocircular within [`COCIRCULAR_ANGLE`] to
/// the diagonal through the quad's smallest node index (indices are the same at any scale):
/// the triangulation no longer depends on rounding where the Delaunay criterion is a tie (a
/// grid's rectangles cut by shadow boundaries at grid-aligned fractions). Triangles stay
/// counter-clockwise, smallest index first.
fn canonical_diagonals(
    pos: &[DVec2],
    triangles: &mut [[u32; 3]],
    fixed: &std::collections::HashSet<[u32; 2]>,
) {
    use std::collections::BTreeMap;
    let angle = |p: DVec2, a: DVec2, b: DVec2| {
        let (u, v) = (a - p, b - p);
        u.perp_dot(v).abs().atan2(u.dot(v))
    };
    // Directed edge → its triangle (ordered map: the scan order is by indices alone).
    let mut by_edge: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    for (i, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            by_edge.insert((t[k], t[(k + 1) % 3]), i);
        }
    }
    // Each flip puts the quad's smallest index on the diagonal; the cap only guards
    // against cycling among many cocircular points.
    let mut budget = 4 * triangles.len() + 16;
    let mut changed = true;
    while changed && budget > 0 {
        changed = false;
        let edges: Vec<(u32, u32)> = by_edge.keys().copied().filter(|&(a, b)| a < b).collect();
        for (a, b) in edges {
            let (Some(&i), Some(&j)) = (by_edge.get(&(a, b)), by_edge.get(&(b, a))) else {
                continue;
            };
            if fixed.contains(&[a, b]) || budget == 0 {
                continue;
            }
            let third = |t: [u32; 3], x: u32, y: u32| t.into_iter().find(|&v| v != x && v != y);
            let (Some(c), Some(d)) = (third(triangles[i], a, b), third(triangles[j], a, b)) else {
                continue;
            };
            if c.min(d) > a.min(b) {
                continue;
            }
            let [pa, pb, pc, pd] = [a, b, c, d].map(|v| pos[v as usize]);
            let off = angle(pc, pa, pb) + angle(pd, pb, pa) - std::f64::consts::PI;
            // (a, b, c) and (b, a, d) are counter-clockwise; the flip gives (a, d, c) and
            // (d, b, c), which must be too (a convex quad).
            if off.abs() > COCIRCULAR_ANGLE
                || !(orient2d(pa, pd, pc) > 0.0 && orient2d(pd, pb, pc) > 0.0)
            {
                continue;
            }
            for t in [triangles[i], triangles[j]] {
                for k in 0..3 {
                    by_edge.remove(&(t[k], t[(k + 1) % 3]));
                }
            }
            triangles[i] = smallest_first([a, d, c]);
            triangles[j] = smallest_first([d, b, c]);
            for idx in [i, j] {
                let t = triangles[idx];
                for k in 0..3 {
                    by_edge.insert((t[k], t[(k + 1) % 3]), idx);
                }
            }
            budget -= 1;
            changed = true;
        }
    }
}
