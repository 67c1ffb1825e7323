//! Per-mesh topology of welded triangles: edges, their incident faces, connected components,
//! closedness, winding consistency and signed volume.
//!
//! Terms used below:
//! - A face is **collapsed** when two of its welded vertex ids are equal. Collapsed faces count
//!   as zero-area, have no edges (`face_edges` holds [`NONE`]) and belong to no component
//!   (`face_component` holds [`NONE`]).
//! - A face is **zero-area** when it is collapsed or when `|(b − a) × (c − a)|` (twice its
//!   area) is at most `max(length_tolerance², 1e-12 · |b − a| · |c − a|)`: an area on the
//!   order of `length_tolerance²`, or vertices collinear to within f64 rounding of transformed
//!   data. Non-collapsed zero-area faces still take part in edges and components (they connect
//!   the surface), but their normals are meaningless.
//! - A face is a **duplicate** when it is not collapsed and its set of welded vertex ids equals
//!   that of an earlier (lower-index) face, whatever the winding. Duplicates take part in edges.

use glam::DVec3;

use super::weld::{fast_map, FastMap};

/// "No edge" / "no component" marker.
pub const NONE: u32 = u32::MAX;

/// An undirected edge between welded vertices `v[0] < v[1]`. Its incident faces are
/// `Topology::edge_faces[first .. first + count]` (ascending face index), and
/// `Topology::edge_forward` says for each whether the face traverses the edge `v[0] → v[1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    pub v: [u32; 2],
    pub first: u32,
    pub count: u32,
}

/// One connected component (faces connected through shared edges).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Component {
    /// Number of faces.
    pub faces: u32,
    /// Every edge of the component has exactly 2 faces.
    pub closed: bool,
    /// No edge of the component has more than 2 faces, and each edge with 2 faces is traversed
    /// in opposite directions by them. (Boundary edges are allowed: an open sheet can be
    /// consistently wound.)
    pub consistently_wound: bool,
    /// Σ a·(b×c)/6 over the component's faces, relative to its first vertex. For a closed,
    /// consistently wound component: the enclosed volume, positive when it is wound
    /// counter-clockwise seen from outside (normals out).
    pub signed_volume: f64,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Topology {
    /// Sorted by `(v0, v1)`, `v0 < v1`.
    pub edges: Vec<Edge>,
    /// Incident faces of all edges, grouped per edge (see [`Edge`]).
    pub edge_faces: Vec<u32>,
    /// Parallel to `edge_faces`: the face traverses its edge from `v[0]` to `v[1]`.
    pub edge_forward: Vec<bool>,
    /// Per face: the edges `(t0,t1)`, `(t1,t2)`, `(t2,t0)`; [`NONE`] ×3 for collapsed faces.
    pub face_edges: Vec<[u32; 3]>,
    /// Per face: its component, numbered by smallest face index; [`NONE`] for collapsed faces.
    pub face_component: Vec<u32>,
    pub components: Vec<Component>,
    /// Edges with exactly one face.
    pub boundary_edges: usize,
    /// Edges with more than two faces.
    pub nonmanifold_edges: usize,
    /// Ascending face indices (collapsed faces included).
    pub zero_area_faces: Vec<u32>,
    /// Ascending face indices of faces repeating an earlier face's vertex set.
    pub duplicate_faces: Vec<u32>,
}

#[inline]
fn collapsed(t: [u32; 3]) -> bool {
    t[0] == t[1] || t[1] == t[2] || t[0] == t[2]
}

/// Twice the area of a triangle is "zero" (see the module documentation).
#[inline]
pub fn is_zero_area(a: DVec3, b: DVec3, c: DVec3, length_tolerance: f64) -> bool {
    let e1 = b - a;
    let e2 = c - a;
    let cross = e1.cross(e2).length();
    let relative = 1e-12 * (e1.length() * e2.length());
    // Not `x > y`, so that NaN areas count as zero.
    cross.partial_cmp(&(length_tolerance * length_tolerance).max(relative))
        != Some(std::cmp::Ordering::Greater)
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        // Deterministic: the smaller root wins.
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

impl Topology {
    /// Builds the topology of `triangles` (indices into `positions`, the welded vertices).
    /// `length_tolerance` sets the zero-area threshold (see the module documentation).
    ///
    /// Panics on an index out of range or more than 2³⁰ faces.
    pub fn build(triangles: &[[u32; 3]], positions: &[DVec3], length_tolerance: f64) -> Topology {
        let nf = triangles.len();
        assert!(nf < (1 << 30), "topology: too many faces");

        let mut zero_area_faces = Vec::new();
        // Half-edges of non-collapsed faces: (v0 << 32 | v1 with v0 < v1, face << 2 | slot).
        let mut half: Vec<(u64, u32)> = Vec::with_capacity(nf * 3);
        for (f, &t) in triangles.iter().enumerate() {
            if collapsed(t) {
                zero_area_faces.push(f as u32);
                continue;
            }
            let [a, b, c] = t.map(|i| positions[i as usize]);
            if is_zero_area(a, b, c, length_tolerance) {
                zero_area_faces.push(f as u32);
            }
            for slot in 0..3 {
                let (p, q) = (t[slot], t[(slot + 1) % 3]);
                let key = ((p.min(q) as u64) << 32) | p.max(q) as u64;
                half.push((key, ((f as u32) << 2) | slot as u32));
            }
        }
        // All entries are distinct, so an unstable sort is deterministic.
        half.sort_unstable();

        let mut edges = Vec::new();
        let mut edge_faces = Vec::with_capacity(half.len());
        let mut edge_forward = Vec::with_capacity(half.len());
        let mut face_edges = vec![[NONE; 3]; nf];
        let mut boundary_edges = 0;
        let mut nonmanifold_edges = 0;
        let mut parent: Vec<u32> = (0..nf as u32).collect();
        let mut i = 0;
        while i < half.len() {
            let key = half[i].0;
            let mut j = i;
            let e = edges.len() as u32;
            let v0 = (key >> 32) as u32;
            while j < half.len() && half[j].0 == key {
                let (f, slot) = (half[j].1 >> 2, (half[j].1 & 3) as usize);
                face_edges[f as usize][slot] = e;
                edge_faces.push(f);
                edge_forward.push(triangles[f as usize][slot] == v0);
                if j > i {
                    union(&mut parent, half[i].1 >> 2, f);
                }
                j += 1;
            }
            let count = (j - i) as u32;
            match count {
                1 => boundary_edges += 1,
                2 => {}
                _ => nonmanifold_edges += 1,
            }
            edges.push(Edge {
                v: [v0, key as u32],
                first: i as u32,
                count,
            });
            i = j;
        }
        drop(half);

        // Components, numbered by smallest face index.
        let mut face_component = vec![NONE; nf];
        let mut comp_of_root = vec![NONE; nf];
        let mut components: Vec<Component> = Vec::new();
        let mut reference: Vec<DVec3> = Vec::new();
        for f in 0..nf {
            if collapsed(triangles[f]) {
                continue;
            }
            let r = find(&mut parent, f as u32) as usize;
            if comp_of_root[r] == NONE {
                comp_of_root[r] = components.len() as u32;
                components.push(Component {
                    faces: 0,
                    closed: true,
                    consistently_wound: true,
                    signed_volume: 0.0,
                });
                reference.push(positions[triangles[f][0] as usize]);
            }
            let c = comp_of_root[r];
            face_component[f] = c;
            let comp = &mut components[c as usize];
            comp.faces += 1;
            let o = reference[c as usize];
            let [a, b, cc] = triangles[f].map(|i| positions[i as usize] - o);
            comp.signed_volume += a.dot(b.cross(cc)) / 6.0;
        }
        for e in &edges {
            let first = e.first as usize;
            let comp = &mut components[face_component[edge_faces[first] as usize] as usize];
            match e.count {
                1 => comp.closed = false,
                2 => {
                    if edge_forward[first] == edge_forward[first + 1] {
                        comp.consistently_wound = false;
                    }
                }
                _ => {
                    comp.closed = false;
                    comp.consistently_wound = false;
                }
            }
        }

        // Duplicate faces.
        let mut seen: FastMap<(u32, u32, u32), ()> = fast_map(nf);
        let mut duplicate_faces = Vec::new();
        for (f, &t) in triangles.iter().enumerate() {
            if collapsed(t) {
                continue;
            }
            let mut s = t;
            s.sort_unstable();
            if seen.insert((s[0], s[1], s[2]), ()).is_some() {
                duplicate_faces.push(f as u32);
            }
        }

        Topology {
            edges,
            edge_faces,
            edge_forward,
            face_edges,
            face_component,
            components,
            boundary_edges,
            nonmanifold_edges,
            zero_area_faces,
            duplicate_faces,
        }
    }

    /// Number of faces.
    pub fn faces(&self) -> usize {
        self.face_component.len()
    }

    /// The faces of edge `e`, ascending.
    pub fn faces_of_edge(&self, e: u32) -> &[u32] {
        let e = &self.edges[e as usize];
        &self.edge_faces[e.first as usize..(e.first + e.count) as usize]
    }

    /// The faces of edge `e` with their direction (`true`: the face traverses `v[0] → v[1]`).
    pub fn incidences(&self, e: u32) -> impl Iterator<Item = (u32, bool)> + '_ {
        let e = &self.edges[e as usize];
        let r = e.first as usize..(e.first + e.count) as usize;
        self.edge_faces[r.clone()]
            .iter()
            .copied()
            .zip(self.edge_forward[r].iter().copied())
    }

    /// The edge index of `(a, b)` (either order), by binary search.
    pub fn find_edge(&self, a: u32, b: u32) -> Option<u32> {
        let key = [a.min(b), a.max(b)];
        self.edges
            .binary_search_by(|e| e.v.cmp(&key))
            .ok()
            .map(|i| i as u32)
    }

    /// The face is zero-area (collapsed or by geometry).
    pub fn is_zero_area(&self, f: u32) -> bool {
        self.zero_area_faces.binary_search(&f).is_ok()
    }

    /// The face's component, or `None` for a collapsed face.
    pub fn component_of(&self, f: u32) -> Option<&Component> {
        match self.face_component[f as usize] {
            NONE => None,
            c => Some(&self.components[c as usize]),
        }
    }

    pub fn closed_components(&self) -> usize {
        self.components.iter().filter(|c| c.closed).count()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A unit cube as 12 outward (counter-clockwise from outside) triangles over 8 vertices.
    pub(crate) fn cube(offset: DVec3, scale: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for i in 0..8u32 {
            p.push(
                offset
                    + scale
                        * DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64),
            );
        }
        let quads = [
            [0, 2, 3, 1], // z = 0, normal −z
            [4, 5, 7, 6], // z = 1, +z
            [0, 1, 5, 4], // y = 0, −y
            [2, 6, 7, 3], // y = 1, +y
            [0, 4, 6, 2], // x = 0, −x
            [1, 3, 7, 5], // x = 1, +x
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        (p, t)
    }

    #[test]
    fn cube_is_closed_consistent_positive() {
        let (p, t) = cube(DVec3::new(10.0, -3.0, 2.0), 2.0);
        let topo = Topology::build(&t, &p, 0.0);
        assert_eq!(topo.edges.len(), 18);
        assert!(topo.edges.windows(2).all(|w| w[0].v < w[1].v));
        assert!(topo.edges.iter().all(|e| e.v[0] < e.v[1] && e.count == 2));
        assert_eq!(topo.components.len(), 1);
        let c = topo.components[0];
        assert_eq!(c.faces, 12);
        assert!(c.closed && c.consistently_wound);
        assert!((c.signed_volume - 8.0).abs() < 1e-12, "{}", c.signed_volume);
        assert_eq!(topo.boundary_edges, 0);
        assert_eq!(topo.nonmanifold_edges, 0);
        assert!(topo.zero_area_faces.is_empty());
        assert!(topo.duplicate_faces.is_empty());
        // face_edges point to the right edges.
        for (f, tri) in t.iter().enumerate() {
            for s in 0..3 {
                let e = topo.face_edges[f][s];
                assert_eq!(topo.find_edge(tri[s], tri[(s + 1) % 3]), Some(e));
                assert!(topo.faces_of_edge(e).contains(&(f as u32)));
            }
        }
    }

    #[test]
    fn inverted_cube_has_negative_volume() {
        let (p, mut t) = cube(DVec3::ZERO, 1.0);
        for tri in &mut t {
            tri.swap(1, 2);
        }
        let topo = Topology::build(&t, &p, 0.0);
        let c = topo.components[0];
        assert!(c.closed && c.consistently_wound);
        assert!((c.signed_volume + 1.0).abs() < 1e-12);
    }

    #[test]
    fn one_flipped_face_breaks_consistency_not_closedness() {
        let (p, mut t) = cube(DVec3::ZERO, 1.0);
        t[3].swap(1, 2);
        let topo = Topology::build(&t, &p, 0.0);
        let c = topo.components[0];
        assert!(c.closed);
        assert!(!c.consistently_wound);
    }

    #[test]
    fn open_sheet_and_components_numbering() {
        // Face 0 and 2 form a quad; face 1 is a separate triangle.
        let p = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(5.0, 0.0, 0.0),
            DVec3::new(6.0, 0.0, 0.0),
            DVec3::new(5.0, 1.0, 0.0),
        ];
        let t = vec![[0, 1, 2], [4, 5, 6], [0, 2, 3]];
        let topo = Topology::build(&t, &p, 0.0);
        assert_eq!(topo.face_component, vec![0, 1, 0]);
        assert_eq!(topo.components.len(), 2);
        assert_eq!(topo.components[0].faces, 2);
        assert!(!topo.components[0].closed);
        assert!(topo.components[0].consistently_wound);
        assert_eq!(topo.boundary_edges, 4 + 3);
        assert_eq!(topo.edges.len(), 5 + 3);
        let shared = topo.find_edge(0, 2).unwrap();
        let inc: Vec<_> = topo.incidences(shared).collect();
        assert_eq!(inc, vec![(0, false), (2, true)]);
    }

    #[test]
    fn nonmanifold_duplicate_and_degenerate_faces() {
        let p = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, -1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(2.0, 0.0, 0.0), // collinear with 0 and 1
        ];
        let t = vec![
            [0, 1, 2],
            [1, 0, 3],
            [0, 1, 4], // third face on edge (0,1): non-manifold
            [2, 1, 0], // duplicate of face 0, reversed
            [1, 1, 2], // collapsed
            [0, 1, 5], // collinear: zero-area by geometry, still has edges
        ];
        let topo = Topology::build(&t, &p, 0.0);
        assert_eq!(topo.duplicate_faces, vec![3]);
        assert_eq!(topo.zero_area_faces, vec![4, 5]);
        assert!(topo.is_zero_area(4) && topo.is_zero_area(5) && !topo.is_zero_area(0));
        assert_eq!(topo.face_edges[4], [NONE; 3]);
        assert_eq!(topo.face_component[4], NONE);
        assert!(topo.face_edges[5].iter().all(|&e| e != NONE));
        let e01 = topo.find_edge(0, 1).unwrap();
        assert_eq!(topo.faces_of_edge(e01), &[0, 1, 2, 3, 5]);
        assert_eq!(topo.nonmanifold_edges, 1);
        assert_eq!(topo.components.len(), 1);
        let c = topo.components[0];
        assert_eq!(c.faces, 5);
        assert!(!c.closed && !c.consistently_wound);
    }

    #[test]
    fn zero_area_tolerance() {
        let a = DVec3::ZERO;
        let b = DVec3::new(1e-3, 0.0, 0.0);
        let c = DVec3::new(0.0, 1e-3, 0.0);
        // Twice the area is 1e-6.
        assert!(!is_zero_area(a, b, c, 0.0));
        assert!(!is_zero_area(a, b, c, 9e-4));
        assert!(is_zero_area(a, b, c, 1.1e-3));
        assert!(is_zero_area(a, b, DVec3::new(f64::NAN, 0.0, 0.0), 0.0));
        // Collinear up to rounding.
        let d = DVec3::new(0.1, 0.2, 0.3);
        assert!(is_zero_area(a, d, d * 3.0, 0.0));
    }

    #[test]
    fn two_cubes_two_components() {
        let (mut p, mut t) = cube(DVec3::ZERO, 1.0);
        let (p2, t2) = cube(DVec3::splat(3.0), 1.0);
        let n = p.len() as u32;
        p.extend(p2);
        // Second cube inside out.
        t.extend(t2.iter().map(|x| [x[0] + n, x[2] + n, x[1] + n]));
        let topo = Topology::build(&t, &p, 0.0);
        assert_eq!(topo.components.len(), 2);
        assert!(topo.face_component[..12].iter().all(|&c| c == 0));
        assert!(topo.face_component[12..].iter().all(|&c| c == 1));
        assert!(topo.components[0].signed_volume > 0.0);
        assert!(topo.components[1].signed_volume < 0.0);
        assert_eq!(topo.closed_components(), 2);
    }
}
