//! Intersection and contact lines. A receiving face pierced by another component's face
//! (parts of one asset pushed into each other: a tree's trunk in its crown, suzanne's eyes)
//! gets the intersection segment as a boundary: beyond it the face is inside the other part,
//! and a triangle straddling it would take one value for both sides. A face resting on the
//! receiver's plane along an edge (a block standing on the floor) gives that edge, the
//! **contact line**: under the block the floor sees nothing, beside it the light, a jump of
//! no width that the soft refinement would otherwise chase down to its shortest edges.
//! "On the plane" means within ε (see [`intersection_segments`] for the cases); coplanar
//! faces, faces touching at a point, contacts of a component with itself and contacts from
//! behind a closed receiver (inside its own body) make no line.
//! Where the segment ends on the receiver's own edge, the point comes from that edge and the
//! other face's plane alone, so the neighbour across the edge splits it identically.

use glam::DVec3;

use super::{FaceRef, SceneFaces, TracePoint};
use crate::geom::Aabb;

/// Distances to a plane below this fraction of the faces' size are rounding (a face scaled
/// or moved off exact coordinates): taken as on the plane, whatever their sign.
const ROUNDING_SLACK: f64 = 1e-12;

/// The rounding slack of two faces' plane distances ([`ROUNDING_SLACK`] of their extent).
fn rounding(a: &[DVec3; 3], b: &[DVec3; 3]) -> f64 {
    let pts = [a[0], a[1], a[2], b[0], b[1], b[2]];
    ROUNDING_SLACK * Aabb::from_points(&pts).diagonal()
}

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

/// The segments along which other components' faces pierce or touch receiver face `g`
/// (global id). Faces of the same component, and faces coplanar with the receiver within
/// `eps`, are skipped.
///
/// With the other face's corners' distances to the receiver's plane measured against `eps`
/// (within ε: *on* the plane):
/// * **pierced**: the other face crosses the plane strictly, some corner beyond ε: the
///   segment is where its plane meets the receiver's (this includes a face through the
///   plane with one corner on it, and one whose edge grazes the plane from across it);
/// * **contact**: otherwise, two corners on the plane and the third beyond ε (a box resting
///   on a plate, its side's bottom edge on the plate): the segment is that edge, projected
///   onto the receiver's plane. Where the value jumps from dark (under the box) to lit, no
///   output triangle may straddle it;
/// * one corner on the plane, the others beyond ε on one side: touching at a point, no line.
///
/// Either way the receiver's corners must lie beyond ε on both sides of the other face's
/// plane, so that the line is placed robustly on the receiver (a receiver corner within ε
/// of it is in contact with that face, not crossed).
pub fn intersection_segments(
    faces: &SceneFaces,
    g: u32,
    eps: f64,
) -> Vec<(TracePoint, TracePoint)> {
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
        let Some(meeting) = meeting(&dr, &df, eps, rounding(&tri, &other)) else {
            continue;
        };
        if let Meeting::Contact(a, b) = meeting {
            // A closed receiver's back is inside its own body: a face resting on it from
            // there (a box's side ending in the plane of the other box's top) hides nothing
            // from its outside.
            let behind = mesh.closed[r.face as usize]
                && mesh.face_normals[r.face as usize].dot(other[3 - a - b] - tri[0]) < 0.0;
            if behind || across_touching_edge_pierces(faces, o, a, b, &tri, eps) {
                continue;
            }
        }
        let nr = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        let nf = (other[1] - other[0]).cross(other[2] - other[0]);
        let Some(dir) = nr.cross(nf).try_normalize() else {
            continue;
        };
        let n = nr.normalize();
        // Onto the receiver's plane.
        let project = |p: DVec3| p - n * n.dot(p - tri[0]);
        let origin = tri[0];
        let Some(ir) = interval(&tri, &dr, origin, dir) else {
            continue;
        };
        // The other face's interval: where its edges cross the receiver's plane, or its
        // touching edge projected onto that plane.
        let if_ = match meeting {
            Meeting::Pierced => {
                interval(&other, &df, origin, dir).map(|ends| ends.map(|(t, _, p)| (t, project(p))))
            }
            Meeting::Contact(a, b) => {
                let mut ends = [a, b].map(|k| {
                    let p = project(other[k]);
                    ((p - origin).dot(dir), p)
                });
                if ends[0].0 > ends[1].0 {
                    ends.swap(0, 1);
                }
                Some(ends)
            }
        };
        let Some(if_) = if_ else {
            continue;
        };
        let on_receiver = |(t, k, _): (f64, usize, DVec3)| -> (f64, TracePoint) {
            (t, faces.edge_point(g, k, dr[k], dr[(k + 1) % 3]))
        };
        let inside = |(t, p): (f64, DVec3)| (t, TracePoint::Interior(p));
        let lo = if ir[0].0 >= if_[0].0 {
            on_receiver(ir[0])
        } else {
            inside(if_[0])
        };
        let hi = if ir[1].0 <= if_[1].0 {
            on_receiver(ir[1])
        } else {
            inside(if_[1])
        };
        // Pieces shorter than ε are kept down to the refacet merge tolerance (ε/100): the
        // line crosses the receiver as pieces from each face of the piercer, and a gap in
        // it would join the receiver's part inside the other body to the part outside.
        if hi.0 - lo.0 <= 0.01 * eps {
            continue;
        }
        out.push((lo.1, hi.1));
    }
    out
}

/// How another face meets a receiver's plane, when it makes a line on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Meeting {
    /// It crosses the plane.
    Pierced,
    /// Its edge between these corners lies on the plane.
    Contact(usize, usize),
}

/// Whether (and how) a face meets a receiver's plane in a line, from the receiver's
/// corners' distances to the face's plane (`dr`) and the face's corners' distances to the
/// receiver's plane (`df`), with tolerance `eps` (see [`intersection_segments`]); distances
/// within `round` are rounding, on the plane.
fn meeting(dr: &[f64; 3], df: &[f64; 3], eps: f64, round: f64) -> Option<Meeting> {
    // The receiver's corners clearly off the other plane (beyond ε), on both sides, so the
    // line is placed robustly on it. The other face need only cross the receiver's plane
    // strictly, with some corner beyond ε (not in contact): its edge may graze that plane
    // within ε, as where a box's corner edge runs within ε of the receiver and the receiver
    // enters the box through the face beside that edge.
    let sides = |d: &[f64; 3]| d.iter().any(|x| *x > round) && d.iter().any(|x| *x < -round);
    if !(dr.iter().all(|x| x.abs() > eps) && sides(dr)) {
        return None;
    }
    let on: Vec<usize> = (0..3).filter(|&k| df[k].abs() <= eps).collect();
    if let [a, b] = on[..] {
        // An edge within ε of the plane: the face crosses the plane beside that edge if both
        // its ends lie strictly across from the third corner, beyond rounding (where they are
        // on both sides, or on it, the crossing between them is rounding); otherwise it rests
        // on the plane.
        let third = df[3 - a - b];
        let across = |d: f64| d * third < 0.0 && d.abs() > round;
        return Some(if across(df[a]) && across(df[b]) {
            Meeting::Pierced
        } else {
            Meeting::Contact(a, b)
        });
    }
    (df.iter().any(|x| x.abs() > eps) && sides(df)).then_some(Meeting::Pierced)
}

/// Whether a face across the touching edge (corners `a`, `b`) of face `o` pierces the
/// receiver `tri`'s plane: then the surface crosses the plane there (an edge grazing it
/// from across), and that face's line, within ε of the edge, already separates the sides.
fn across_touching_edge_pierces(
    faces: &SceneFaces,
    o: FaceRef,
    a: usize,
    b: usize,
    tri: &[DVec3; 3],
    eps: f64,
) -> bool {
    let mesh = &faces.prepared.instances[o.instance as usize];
    let k = if (a + 1) % 3 == b { a } else { b };
    let edge = mesh.topology.face_edges[o.face as usize][k];
    if edge == crate::mesh::NONE {
        return false;
    }
    mesh.topology.faces_of_edge(edge).iter().any(|&f| {
        if f == o.face || mesh.topology.is_zero_area(f) {
            return false;
        }
        let next = mesh.face_positions(f as usize);
        match (plane_distances(tri, &next), plane_distances(&next, tri)) {
            (Some(dr), Some(df)) => {
                meeting(&dr, &df, eps, rounding(tri, &next)) == Some(Meeting::Pierced)
            }
            _ => false,
        }
    })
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
            for (a, b) in intersection_segments(&faces, g, EPS) {
                // On the line where the quad crosses the box's −z face.
                for p in [a.position(), b.position()] {
                    assert!((p.x - s).abs() < 1e-9 && p.z.abs() < 1e-9, "{p}");
                }
                covered += (a.position() - b.position()).length();
            }
        }
        assert!((covered - 0.6).abs() < 1e-9, "covered {covered}");
    }

    /// A box of side 0.6 resting on a 2 × 2 plate at y = 0 (its bottom exactly in the
    /// plate's plane) and hanging over the plate's edge x = 1; the plate's two triangles
    /// meet along the diagonal x = −z, which the footprint crosses. Every side face with an
    /// edge on the plate gives the plate that edge, clipped to it: the footprint's three
    /// sides on the plate (0.6 + 0.4 + 0.4), nothing else (the bottom is coplanar, the
    /// upper triangles of the sides touch at a corner). Where a segment ends on the
    /// diagonal, both plate triangles place the end at the same canonical edge point.
    #[test]
    fn a_box_resting_on_a_plate_gives_it_its_footprint() {
        let v = DVec3::new;
        let plate = [
            v(-1., 0., -1.),
            v(1., 0., -1.),
            v(1., 0., 1.),
            v(-1., 0., 1.),
        ];
        let (bp, bt) = cube(v(0.6, 0.0, -0.9), 0.6);
        let prepared = Prepared {
            instances: vec![
                prepare_instance(&plate, &[[0, 1, 3], [1, 2, 3]], 0.0),
                prepare_instance(&bp, &bt, 0.0),
            ],
            ..Default::default()
        };
        let faces = SceneFaces::new(&prepared, &[0, 1], &[0, 1], 10.0);
        let on_footprint = |p: DVec3| {
            let on_x = (p.x - 0.6).abs() < 1e-12 && (-0.9..=-0.3).contains(&p.z);
            let on_z = ((p.z + 0.9).abs() < 1e-12 || (p.z + 0.3).abs() < 1e-12)
                && (0.6..=1.0).contains(&p.x);
            p.y.abs() < 1e-12 && (on_x || on_z)
        };
        let (mut covered, mut on_diagonal) = (0.0, Vec::new());
        for g in 0..faces.faces.len() as u32 {
            if faces.faces[g as usize].instance != 0 {
                continue;
            }
            for (a, b) in intersection_segments(&faces, g, EPS) {
                covered += (a.position() - b.position()).length();
                for end in [a, b] {
                    let p = end.position();
                    assert!(on_footprint(p), "{p}");
                    if let TracePoint::Edge { edge, t, pos, .. } = end {
                        if (p.x + p.z).abs() < 1e-12 {
                            on_diagonal.push((g, edge, t.to_bits(), pos.to_array()));
                        }
                    }
                }
            }
        }
        assert!((covered - 1.4).abs() < 1e-12, "covered {covered}");
        // The footprint crosses the diagonal at (0.6, −0.6) and (0.9, −0.9): each end made
        // by both plate triangles, bit for bit.
        on_diagonal.sort_by_key(|e| (e.2, e.0));
        assert_eq!(on_diagonal.len(), 4, "{on_diagonal:?}");
        for pair in on_diagonal.chunks(2) {
            assert_ne!(pair[0].0, pair[1].0);
            assert_eq!(
                (pair[0].1, pair[0].2, pair[0].3),
                (pair[1].1, pair[1].2, pair[1].3)
            );
        }
    }

    /// Two unit boxes overlapping by half in x and z, tops and bottoms in the same planes:
    /// each box's sides end in the plane of the other's top from below, inside the other's
    /// body, so the closed tops get no contact lines (the top of one inside the other's
    /// outline is the other's top too: nothing there is hidden). The sides pierce each
    /// other's sides: those lines are kept.
    /// Likewise with the second box a rounding hair lower or higher (as scaling a file off
    /// exact coordinates leaves it): its sides' edges within rounding of the planes count as
    /// on them, whatever their sign.
    #[test]
    fn a_face_touching_a_closed_receiver_from_behind_makes_no_line() {
        for dy in [0.0, -1e-16, 1e-16, -3e-15] {
            touching_from_behind_makes_no_line(dy);
        }
    }

    fn touching_from_behind_makes_no_line(dy: f64) {
        let (ap, at) = cube(DVec3::ZERO, 1.0);
        let (bp, bt) = cube(DVec3::new(0.5, dy, 0.5), 1.0);
        let prepared = Prepared {
            instances: vec![
                prepare_instance(&ap, &at, 0.0),
                prepare_instance(&bp, &bt, 0.0),
            ],
            ..Default::default()
        };
        let faces = SceneFaces::new(&prepared, &[0, 1], &[0, 1], 10.0);
        let mut sides = 0;
        for g in 0..faces.faces.len() as u32 {
            let n = faces.prepared.instances[faces.faces[g as usize].instance as usize]
                .face_normals[faces.faces[g as usize].face as usize];
            let segments = intersection_segments(&faces, g, EPS);
            if n.y.abs() > 0.5 {
                assert!(
                    segments.is_empty(),
                    "dy {dy}, face {g} (normal {n}): {segments:?}"
                );
            } else {
                sides += segments.len();
            }
        }
        assert!(sides > 0, "the sides pierce each other");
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
            for (a, b) in intersection_segments(&faces, g, EPS) {
                for p in [a.position(), b.position()] {
                    assert!((p.x - 0.5).abs() < 1e-12 && p.y.abs() < 1e-12, "{p}");
                }
                covered += (a.position() - b.position()).length();
            }
        }
        assert!((covered - 1.0).abs() < 1e-12, "covered {covered}");
    }
}
