//! Outward orientation of closed components.

use super::topology::{Topology, NONE};

/// Per face: reverse it so that its component faces outward. True for every face of a
/// component that is closed, consistently wound and has a negative signed volume; false
/// everywhere else (open, inconsistent or non-manifold components keep their winding, and
/// collapsed faces have no component).
pub fn outward_flip(topology: &Topology) -> Vec<bool> {
    let flip: Vec<bool> = topology
        .components
        .iter()
        .map(|c| c.closed && c.consistently_wound && c.signed_volume < 0.0)
        .collect();
    topology
        .face_component
        .iter()
        .map(|&c| c != NONE && flip[c as usize])
        .collect()
}

/// Per face: its component is closed and consistently wound, i.e. (after [`outward_flip`])
/// the face bounds a solid with its normal pointing out, so a face turned away from a light is
/// shadowed by the solid itself.
pub fn closed_faces(topology: &Topology) -> Vec<bool> {
    let solid: Vec<bool> = topology
        .components
        .iter()
        .map(|c| c.closed && c.consistently_wound)
        .collect();
    topology
        .face_component
        .iter()
        .map(|&c| c != NONE && solid[c as usize])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::topology::tests::cube;
    use glam::DVec3;

    #[test]
    fn flips_only_inverted_closed_components() {
        let (mut p, mut t) = cube(DVec3::ZERO, 1.0);
        let (p2, t2) = cube(DVec3::splat(3.0), 1.0);
        let n = p.len() as u32;
        p.extend(p2);
        t.extend(t2.iter().map(|x| [x[0] + n, x[2] + n, x[1] + n]));
        // An open, inverted piece: one face of a third cube.
        let (p3, t3) = cube(DVec3::splat(-5.0), 1.0);
        let n = p.len() as u32;
        p.extend(p3);
        t.push([t3[0][0] + n, t3[0][2] + n, t3[0][1] + n]);
        // A collapsed face.
        t.push([0, 0, 1]);
        let topo = Topology::build(&t, &p, 0.0);
        let flip = outward_flip(&topo);
        let closed = closed_faces(&topo);
        assert!(flip[..12].iter().all(|&f| !f));
        assert!(flip[12..24].iter().all(|&f| f));
        assert!(!flip[24] && !flip[25]);
        assert!(closed[..24].iter().all(|&c| c));
        assert!(!closed[24] && !closed[25]);
    }
}
