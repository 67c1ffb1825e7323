//! Stage 2, prepare: welding, topology, orientation.
//!
//! [`prepare`] turns every [`Instance`](crate::scene::Instance) of a [`Scene`] into an
//! [`InstanceMesh`]: its vertices welded by position ([`weld`]), its triangles over the welded
//! ids, their [`Topology`], the per-face [`outward_flip`] of closed components, and unit face
//! normals after that flip.

pub mod orient;
pub mod topology;
pub mod weld;

use std::ops::AddAssign;

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::geom::Aabb;
use crate::scene::Scene;

pub use orient::{closed_faces, outward_flip};
pub use topology::{is_zero_area, Component, Edge, Topology, NONE};
pub use weld::{weld, Weld};

/// Relative part of the zero-area length tolerance: faces whose area is below
/// `(ZERO_AREA_RELATIVE × instance diagonal)²` are zero-area (see [`zero_area_length`]).
pub const ZERO_AREA_RELATIVE: f64 = 1e-9;

/// The length tolerance [`prepare`] hands to [`Topology::build`] for an instance with bounds
/// `bounds`: `max(weld_tolerance, ZERO_AREA_RELATIVE × diagonal)`. A face is then zero-area
/// when twice its area is at most this length squared (or its vertices are collinear to within
/// rounding, or two of its welded vertices coincide).
pub fn zero_area_length(weld_tolerance: f64, bounds: &Aabb) -> f64 {
    weld_tolerance
        .max(0.0)
        .max(ZERO_AREA_RELATIVE * bounds.diagonal())
}

/// One prepared instance (same index as in `scene.instances`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InstanceMesh {
    pub weld: Weld,
    /// The instance's triangles over welded ids (same order and winding as the input).
    pub triangles: Vec<[u32; 3]>,
    pub topology: Topology,
    /// Per face: reverse it to face outward (see [`outward_flip`]).
    pub flip: Vec<bool>,
    /// Per face: its component is closed and consistently wound (see [`closed_faces`]).
    pub closed: Vec<bool>,
    /// Per face: unit normal of the welded triangle after `flip` (right-handed: counter-clockwise
    /// seen from the side it points to); zero for zero-area faces.
    pub face_normals: Vec<DVec3>,
}

impl InstanceMesh {
    /// The counts of this instance alone.
    pub fn summary(&self) -> TopologySummary {
        let t = &self.topology;
        TopologySummary {
            instances: 1,
            triangles: self.triangles.len(),
            welded_vertices: self.weld.len(),
            components: t.components.len(),
            closed_components: t.closed_components(),
            boundary_edges: t.boundary_edges,
            nonmanifold_edges: t.nonmanifold_edges,
            zero_area_faces: t.zero_area_faces.len(),
            duplicate_faces: t.duplicate_faces.len(),
        }
    }

    /// The welded positions of face `f`, in its original winding.
    pub fn face_positions(&self, f: usize) -> [DVec3; 3] {
        self.triangles[f].map(|i| self.weld.positions[i as usize])
    }

    /// Welded edge `e`'s end positions and, per face of the edge, its corner off the edge
    /// (the silhouette test's input; faces with no such corner are left out).
    pub fn edge_and_opposite_corners(&self, e: u32) -> ([DVec3; 2], Vec<DVec3>) {
        let v = self.topology.edges[e as usize].v;
        let opposite = self
            .topology
            .faces_of_edge(e)
            .iter()
            .filter_map(|&f| {
                let tri = self.triangles[f as usize];
                tri.iter()
                    .find(|c| !v.contains(c))
                    .map(|&c| self.weld.positions[c as usize])
            })
            .collect();
        (v.map(|w| self.weld.positions[w as usize]), opposite)
    }
}

/// Counts over instances (summed with `+=`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TopologySummary {
    pub instances: usize,
    pub triangles: usize,
    pub welded_vertices: usize,
    pub components: usize,
    pub closed_components: usize,
    pub boundary_edges: usize,
    pub nonmanifold_edges: usize,
    pub zero_area_faces: usize,
    pub duplicate_faces: usize,
}

impl AddAssign for TopologySummary {
    fn add_assign(&mut self, o: TopologySummary) {
        self.instances += o.instances;
        self.triangles += o.triangles;
        self.welded_vertices += o.welded_vertices;
        self.components += o.components;
        self.closed_components += o.closed_components;
        self.boundary_edges += o.boundary_edges;
        self.nonmanifold_edges += o.nonmanifold_edges;
        self.zero_area_faces += o.zero_area_faces;
        self.duplicate_faces += o.duplicate_faces;
    }
}

/// The prepared scene: one [`InstanceMesh`] per `scene.instances[i]`, and the totals.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Prepared {
    pub instances: Vec<InstanceMesh>,
    pub summary: TopologySummary,
}

/// A test scene: each mesh (positions, triangles) prepared as an instance, welded exactly.
#[cfg(test)]
pub(crate) fn prepared_exact(meshes: &[(Vec<DVec3>, Vec<[u32; 3]>)]) -> Prepared {
    Prepared {
        instances: meshes
            .iter()
            .map(|(p, t)| prepare_instance(p, t, 0.0))
            .collect(),
        ..Default::default()
    }
}

/// Prepares every instance of `scene` (in parallel over instances; the result does not depend
/// on the thread count). `weld_tolerance` is a length in scene units (0 = exact welding).
pub fn prepare(scene: &Scene, weld_tolerance: f64) -> Prepared {
    let instances: Vec<InstanceMesh> = scene
        .instances
        .par_iter()
        .map(|inst| prepare_instance(&inst.positions, &inst.triangles, weld_tolerance))
        .collect();
    let mut summary = TopologySummary::default();
    for m in &instances {
        summary += m.summary();
    }
    Prepared { instances, summary }
}

/// Prepares one mesh given by its positions and triangles (indices into `positions`).
///
/// Panics on an index out of range.
pub fn prepare_instance(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    weld_tolerance: f64,
) -> InstanceMesh {
    let weld = weld::weld(positions, weld_tolerance);
    let triangles: Vec<[u32; 3]> = triangles
        .iter()
        .map(|t| t.map(|i| weld.map[i as usize]))
        .collect();
    let bounds = Aabb::from_points(&weld.positions);
    let topology = Topology::build(
        &triangles,
        &weld.positions,
        zero_area_length(weld_tolerance, &bounds),
    );
    let flip = outward_flip(&topology);
    let closed = closed_faces(&topology);
    let mut face_normals: Vec<DVec3> = triangles
        .iter()
        .zip(&flip)
        .map(|(t, &fl)| {
            let [a, b, c] = t.map(|i| weld.positions[i as usize]);
            let n = (b - a).cross(c - a).normalize_or_zero();
            if fl {
                -n
            } else {
                n
            }
        })
        .collect();
    for &f in &topology.zero_area_faces {
        face_normals[f as usize] = DVec3::ZERO;
    }
    InstanceMesh {
        weld,
        triangles,
        topology,
        flip,
        closed,
        face_normals,
    }
}

#[cfg(test)]
mod tests {
    use super::topology::tests::cube;
    use super::*;

    /// Expands indexed triangles into a soup (3 fresh vertices per triangle).
    fn soup(p: &[DVec3], t: &[[u32; 3]]) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut sp = Vec::new();
        let mut st = Vec::new();
        for tri in t {
            let n = sp.len() as u32;
            sp.extend(tri.iter().map(|&i| p[i as usize]));
            st.push([n, n + 1, n + 2]);
        }
        (sp, st)
    }

    #[test]
    fn soup_cube_welds_and_flips() {
        let (p, mut t) = cube(DVec3::new(1.0, 2.0, 3.0), 0.5);
        for tri in &mut t {
            tri.swap(1, 2); // inside out
        }
        let (sp, st) = soup(&p, &t);
        let m = prepare_instance(&sp, &st, 0.0);
        assert_eq!(m.weld.len(), 8);
        assert_eq!(m.topology.components.len(), 1);
        assert!(m.topology.components[0].closed);
        assert!(m.flip.iter().all(|&f| f));
        assert!(m.closed.iter().all(|&c| c));
        // After the flip, normals point away from the cube's centre.
        let centre = DVec3::new(1.25, 2.25, 3.25);
        for f in 0..12 {
            let [a, b, c] = m.face_positions(f);
            let n = m.face_normals[f];
            assert!((n.length() - 1.0).abs() < 1e-12);
            assert!(n.dot((a + b + c) / 3.0 - centre) > 0.0);
        }
        let s = m.summary();
        assert_eq!(
            s,
            TopologySummary {
                instances: 1,
                triangles: 12,
                welded_vertices: 8,
                components: 1,
                closed_components: 1,
                boundary_edges: 0,
                nonmanifold_edges: 0,
                zero_area_faces: 0,
                duplicate_faces: 0,
            }
        );
    }

    #[test]
    fn near_coincident_soup_needs_tolerance() {
        let (p, t) = cube(DVec3::ZERO, 1.0);
        let (mut sp, st) = soup(&p, &t);
        // Perturb every soup vertex by a tiny, vertex-dependent amount.
        for (i, v) in sp.iter_mut().enumerate() {
            *v += DVec3::splat(1e-7 * ((i % 5) as f64));
        }
        let exact = prepare_instance(&sp, &st, 0.0);
        assert!(exact.weld.len() > 8);
        assert!(exact.topology.components.len() > 1);
        let welded = prepare_instance(&sp, &st, 1e-5);
        assert_eq!(welded.weld.len(), 8);
        assert_eq!(welded.topology.components.len(), 1);
        assert!(welded.topology.components[0].closed);
        assert!(welded.flip.iter().all(|&f| !f));
    }

    #[test]
    fn degenerate_faces_have_zero_normals() {
        let p = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::Y,
            DVec3::X * 2.0,
            DVec3::X, // duplicate position of vertex 1
        ];
        let t = vec![[0, 1, 2], [0, 1, 3], [1, 4, 2]];
        let m = prepare_instance(&p, &t, 0.0);
        assert_eq!(m.triangles[2], [1, 1, 2]);
        assert_eq!(m.topology.zero_area_faces, vec![1, 2]);
        assert_eq!(m.face_normals[0], DVec3::Z);
        assert_eq!(m.face_normals[1], DVec3::ZERO);
        assert_eq!(m.face_normals[2], DVec3::ZERO);
        assert!(!m.closed[2] && !m.flip[2]);
    }

    /// A glTF with one cube mesh placed twice: as is, and mirrored (scale −1 in x), which
    /// inverts its winding in world space.
    fn mirrored_cubes_gltf() -> String {
        use base64::Engine;
        let (p, t) = cube(DVec3::ZERO, 1.0);
        let mut bytes: Vec<u8> = Vec::new();
        for v in &p {
            for c in v.to_array() {
                bytes.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        let pos_len = bytes.len();
        for tri in &t {
            for &i in tri {
                bytes.extend_from_slice(&(i as u16).to_le_bytes());
            }
        }
        let uri = format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&bytes)
        );
        serde_json::json!({
            "asset": {"version": "2.0"},
            "scene": 0,
            "scenes": [{"nodes": [0, 1]}],
            "nodes": [
                {"mesh": 0, "name": "plain"},
                {"mesh": 0, "name": "mirrored", "scale": [-1.0, 1.0, 1.0],
                 "translation": [5.0, 0.0, 0.0]}
            ],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "buffers": [{"byteLength": bytes.len(), "uri": uri}],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": pos_len},
                {"buffer": 0, "byteOffset": pos_len, "byteLength": bytes.len() - pos_len}
            ],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3",
                 "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0]},
                {"bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR"}
            ]
        })
        .to_string()
    }

    #[test]
    fn prepare_flips_mirrored_instance_and_is_deterministic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cubes.gltf");
        std::fs::write(&path, mirrored_cubes_gltf()).unwrap();
        let scene = crate::scene::load(&path).unwrap();
        assert_eq!(scene.instances.len(), 2);
        let prepared = prepare(&scene, 0.0);
        assert_eq!(prepared.instances.len(), 2);
        for (inst, m) in scene.instances.iter().zip(&prepared.instances) {
            let mirrored = inst.world.determinant() < 0.0;
            assert!(m.flip.iter().all(|&f| f == mirrored), "{}", inst.node_name);
            assert!(m.closed.iter().all(|&c| c));
            // Normals point out of the cube, whichever way it was wound.
            let centre = m.weld.positions.iter().copied().sum::<DVec3>() / 8.0;
            for f in 0..m.triangles.len() {
                let [a, b, c] = m.face_positions(f);
                assert!(m.face_normals[f].dot((a + b + c) / 3.0 - centre) > 0.0);
            }
        }
        assert_eq!(prepared.summary.instances, 2);
        assert_eq!(prepared.summary.closed_components, 2);
        assert_eq!(prepared.summary.welded_vertices, 16);
        // Same result with one thread.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        assert_eq!(pool.install(|| prepare(&scene, 0.0)), prepared);
    }

    #[test]
    fn summary_add_assign_and_serialize() {
        let mut a = TopologySummary {
            instances: 1,
            triangles: 2,
            ..Default::default()
        };
        a += a;
        assert_eq!(a.instances, 2);
        assert_eq!(a.triangles, 4);
        let j = serde_json::to_string(&a).unwrap();
        assert!(j.contains("\"welded_vertices\":0"));
    }
}
