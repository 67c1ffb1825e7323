//! The edge generator/blocker test (the paper's section 4.1, Fig. 6a–b): a line of the
//! family through an edge is blocked by it when the edge's faces lie on both sides of the
//! plane through the edge and the line; otherwise the edge is a generator (a silhouette).

use glam::DVec3;

use super::family::LineFamily;

/// What an edge is to the family's lines through it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeRole {
    /// A silhouette: lines through it graze the surface; it bounds a shadow.
    Generator,
    /// Faces on both sides: lines through it enter the surface.
    Blocker,
    /// The edge is parallel to the lines (within ε over its length): it makes no swath of
    /// its own; its endpoints' events come from the neighbouring edges.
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
}
