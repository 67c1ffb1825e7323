//! Intersection lines of interpenetrating faces (parts of one asset pushed into each other:
//! a tree's trunk in its crown, suzanne's eyes). A receiving face pierced by another
//! component's face gets the intersection segment as a boundary: beyond it the face is
//! inside the other part, and a triangle straddling it would take one value for both sides.
//! Where the segment ends on the receiver's own edge, the point comes from that edge and the
//! other face's plane alone, so the neighbour across the edge splits it identically.

use glam::DVec3;

use super::{FaceRef, SceneFaces, TracePoint};
use crate::geom::Aabb;

/// Signed distances of `tri`'s corners to the plane of `other`.
fn plane_distances(tri: &[DVec3; 3], other: &[DVec3; 3]) -> Option<[f64; 3]> {
    let n = (other[1] - other[0])
        .cross(other[2] - other[0])
        .try_normalize()?;
    Some(tri.map(|p| n.dot(p - other[0])))
}

/// The interval of `tri` along the line `origin + t·dir`, from where its edges cross the
/// other face's plane (`d`: its corners' distances to that plane, all non-zero, mixed signs).
/// Each end carries the edge (corner k → k+1) it lies on.
fn interval(
    tri: &[DVec3; 3],
    d: &[f64; 3],
    origin: DVec3,
    dir: DVec3,
) -> Option<[(f64, usize, DVec3); 2]> {
    let mut ends = Vec::with_capacity(2);
    for k in 0..3 {
        let j = (k + 1) % 3;
        if (d[k] > 0.0) != (d[j] > 0.0) {
            let t = d[k] / (d[k] - d[j]);
            let p = tri[k] + (tri[j] - tri[k]) * t;
            ends.push(((p - origin).dot(dir), k, p));
        }
    }
    if ends.len() != 2 {
        return None;
    }
    if ends[0].0 > ends[1].0 {
        ends.swap(0, 1);
    }
    Some([ends[0], ends[1]])
}

/// The segments along which other components' faces pierce receiver face `g` (global id).
/// Faces of the same component, and faces touching or coplanar within `eps`, are skipped.
pub fn pierced_segments(faces: &SceneFaces, g: u32, eps: f64) -> Vec<(TracePoint, TracePoint)> {
    let r = faces.faces[g as usize];
    let tri = faces.tris[g as usize];
    let mesh = &faces.prepared.instances[r.instance as usize];
    let component = mesh.topology.face_component[r.face as usize];
    let mut out = Vec::new();
    let bounds = Aabb::from_points(&tri).inflated(eps);
    let mut candidates = Vec::new();
    faces.bvh.query_aabb(&bounds, |f| candidates.push(f));
    candidates.sort_unstable();
    for f in candidates {
        let o: FaceRef = faces.faces[f as usize];
        if o.instance == r.instance
            && faces.prepared.instances[o.instance as usize]
                .topology
                .face_component[o.face as usize]
                == component
        {
            continue;
        }
        let other = faces.tris[f as usize];
        let (Some(dr), Some(df)) = (plane_distances(&tri, &other), plane_distances(&other, &tri))
        else {
            continue;
        };
        // Piercing only: the receiver's corners clearly off the other plane (beyond ε), on
        // both sides, so the line is placed robustly on it. The other face need only cross
        // the receiver's plane strictly, with some corner beyond ε (not in contact): its edge
        // may graze that plane within ε, as where a box's corner edge runs within ε of the
        // receiver and the receiver enters the box through the face beside that edge.
        let sides = |d: &[f64; 3]| d.iter().any(|x| *x > 0.0) && d.iter().any(|x| *x < 0.0);
        let clearly_crosses = |d: &[f64; 3]| d.iter().all(|x| x.abs() > eps) && sides(d);
        let crosses = |d: &[f64; 3]| d.iter().any(|x| x.abs() > eps) && sides(d);
        if !clearly_crosses(&dr) || !crosses(&df) {
            continue;
        }
        let nr = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        let nf = (other[1] - other[0]).cross(other[2] - other[0]);
        let Some(dir) = nr.cross(nf).try_normalize() else {
            continue;
        };
        let origin = tri[0];
        let (Some(ir), Some(if_)) = (
            interval(&tri, &dr, origin, dir),
            interval(&other, &df, origin, dir),
        ) else {
            continue;
        };
        let lo = if ir[0].0 >= if_[0].0 {
            (ir[0], true)
        } else {
            (if_[0], false)
        };
        let hi = if ir[1].0 <= if_[1].0 {
            (ir[1], true)
        } else {
            (if_[1], false)
        };
        // Pieces shorter than ε are kept down to the refacet merge tolerance (ε/100): the
        // line crosses the receiver as pieces from each face of the piercer, and a gap in
        // it would join the receiver's part inside the other body to the part outside.
        if hi.0 .0 - lo.0 .0 <= 0.01 * eps {
            continue;
        }
        let point = |(_, k, p): (f64, usize, DVec3), on_receiver_edge: bool| -> TracePoint {
            if on_receiver_edge {
                faces.edge_point(g, k, dr[k], dr[(k + 1) % 3])
            } else {
                // Where the other face's edge pierces the receiver: project onto its plane.
                let n = nr.normalize();
                TracePoint::Interior(p - n * n.dot(p - tri[0]))
            }
        };
        out.push((point(lo.0, lo.1), point(hi.0, hi.1)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::topology::tests::cube;
    use crate::mesh::{prepare_instance, Prepared};

    const EPS: f64 = 0.01;

    /// A unit box at the origin and a vertical quad (own instance) whose plane passes
    /// 0.3ε from the box's corner edge x = z = 0: it enters the box through the −z face
    /// 0.35ε beside that edge, and the box's −z face crosses the quad's plane only by
    /// 0.3ε on one side (the edge grazes it).
    #[test]
    fn a_face_entering_a_box_beside_its_corner_edge_is_pierced() {
        let angle = std::f64::consts::FRAC_PI_3;
        let dir = DVec3::new(angle.cos(), 0.0, angle.sin());
        let s = 0.3 * EPS / angle.sin(); // where the quad's plane crosses z = 0
        let at = |t: f64, y: f64| DVec3::new(s, y, 0.0) + dir * t;
        let quad = [at(-0.5, 0.2), at(1.0, 0.2), at(1.0, 0.8), at(-0.5, 0.8)];
        let (bp, bt) = cube(DVec3::ZERO, 1.0);
        let prepared = Prepared {
            instances: vec![
                prepare_instance(&bp, &bt, 0.0),
                prepare_instance(&quad, &[[0, 1, 2], [0, 2, 3]], 0.0),
            ],
            ..Default::default()
        };
        let faces = SceneFaces::new(&prepared, &[0, 1], &[0, 1], 10.0);
        let mut covered = 0.0;
        for g in 0..faces.faces.len() as u32 {
            if faces.faces[g as usize].instance != 1 {
                continue;
            }
            for (a, b) in pierced_segments(&faces, g, EPS) {
                // On the line where the quad crosses the box's −z face.
                for p in [a.position(), b.position()] {
                    assert!((p.x - s).abs() < 1e-9 && p.z.abs() < 1e-9, "{p}");
                }
                covered += (a.position() - b.position()).length();
            }
        }
        assert!((covered - 0.6).abs() < 1e-9, "covered {covered}");
    }

    /// A horizontal unit square at y = 0 pierced by a wall x = 0.5 of two triangles whose
    /// diagonal crosses y = 0 at z = 1 − 0.4ε: the wall's second triangle meets the square
    /// along a piece shorter than ε. Dropping it would leave a gap in the intersection line,
    /// and the face's region inside the wall would join the outside (a pipe through a
    /// plate, lit inside the plate).
    #[test]
    fn an_intersection_line_shorter_than_eps_on_one_face_of_the_piercer_is_kept() {
        let v = DVec3::new;
        let square = [v(0., 0., 0.), v(1., 0., 0.), v(1., 0., 1.), v(0., 0., 1.)];
        let c = 1.0 - 0.4 * EPS;
        // The diagonal from (y −1, z 2c − 1.5) to (y 1, z 1.5): at y = 0 it is at z = c.
        let wall = [
            v(0.5, -1., 2.0 * c - 1.5),
            v(0.5, -1., 1.5),
            v(0.5, 1., 1.5),
            v(0.5, 1., -0.5),
            v(0.5, -1., -0.5),
        ];
        let prepared = Prepared {
            instances: vec![
                prepare_instance(&square, &[[0, 2, 1], [0, 3, 2]], 0.0),
                prepare_instance(&wall, &[[0, 1, 2], [0, 2, 3], [0, 3, 4]], 0.0),
            ],
            ..Default::default()
        };
        let faces = SceneFaces::new(&prepared, &[0, 1], &[0, 1], 10.0);
        let mut covered = 0.0;
        for g in 0..faces.faces.len() as u32 {
            if faces.faces[g as usize].instance != 0 {
                continue;
            }
            for (a, b) in pierced_segments(&faces, g, EPS) {
                for p in [a.position(), b.position()] {
                    assert!((p.x - 0.5).abs() < 1e-12 && p.y.abs() < 1e-12, "{p}");
                }
                covered += (a.position() - b.position()).length();
            }
        }
        assert!((covered - 1.0).abs() < 1e-12, "covered {covered}");
    }
}
