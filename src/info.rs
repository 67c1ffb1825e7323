//! `epsbake info`: what a file holds, as the bake sees it (load + prepare, no baking).

use std::fmt;

use serde::Serialize;

use crate::geom::{EpsilonSpec, Tolerance};
use crate::mesh::{self, TopologySummary};
use crate::scene::{self, LoadError, Scene};

#[derive(Debug, Clone, Serialize)]
pub struct LightInfo {
    pub index: usize,
    pub name: String,
    pub kind: &'static str,
    /// World position (absolute) and unit travel direction.
    pub position: [f64; 3],
    pub direction: [f64; 3],
    pub color: [f64; 3],
    pub intensity: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct InfoReport {
    pub file: String,
    pub meshes: usize,
    pub nodes: usize,
    pub instances: usize,
    pub primitives: usize,
    pub triangles: usize,
    pub lights: Vec<LightInfo>,
    /// World-space bounds (absolute).
    pub bounds_min: [f64; 3],
    pub bounds_max: [f64; 3],
    pub diagonal: f64,
    /// The default ε for this file and the weld tolerance used for the topology below.
    pub epsilon: f64,
    pub topology: TopologySummary,
    pub warnings: Vec<String>,
}

pub fn info(path: &std::path::Path, epsilon: EpsilonSpec) -> Result<InfoReport, LoadError> {
    let scene = scene::load(path)?;
    Ok(describe(&scene, epsilon))
}

pub fn describe(scene: &Scene, epsilon: EpsilonSpec) -> InfoReport {
    let tol = Tolerance::resolve(epsilon, scene.bounds.diagonal());
    let prepared = mesh::prepare(scene, tol.eps);
    let root = &scene.file.root;
    let mut primitives = std::collections::BTreeSet::new();
    for inst in &scene.instances {
        primitives.insert((inst.mesh, inst.primitive));
    }
    // `+ 0.0` turns -0.0 into 0.0 for display.
    let abs = |p: glam::DVec3| (p + scene.origin + 0.0).to_array();
    InfoReport {
        file: scene.file.path.display().to_string(),
        meshes: root.meshes.len(),
        nodes: root.nodes.len(),
        instances: scene.instances.len(),
        primitives: primitives.len(),
        triangles: scene.instances.iter().map(|i| i.triangles.len()).sum(),
        lights: scene
            .lights
            .iter()
            .enumerate()
            .map(|(index, l)| LightInfo {
                index,
                name: l.name.clone(),
                kind: l.kind.name(),
                position: abs(l.position),
                direction: (l.direction + 0.0).to_array(),
                color: l.color.to_array(),
                intensity: l.intensity,
            })
            .collect(),
        bounds_min: abs(scene.bounds.min),
        bounds_max: abs(scene.bounds.max),
        diagonal: scene.bounds.diagonal(),
        epsilon: tol.eps,
        topology: prepared.summary,
        warnings: scene.warnings.clone(),
    }
}

impl fmt::Display for InfoReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}", self.file)?;
        writeln!(
            f,
            "  {} meshes, {} nodes, {} instances of {} primitives, {} triangles",
            self.meshes, self.nodes, self.instances, self.primitives, self.triangles
        )?;
        let [a, b, c] = self.bounds_min;
        let [x, y, z] = self.bounds_max;
        writeln!(
            f,
            "  bounds  ({a:.6}, {b:.6}, {c:.6}) – ({x:.6}, {y:.6}, {z:.6}), diagonal {:.6}",
            self.diagonal
        )?;
        let t = &self.topology;
        writeln!(
            f,
            "  topology (welded within ε = {:.3e}): {} vertices, {} components ({} closed), {} boundary edges, {} non-manifold edges, {} zero-area and {} duplicate triangles",
            self.epsilon,
            t.welded_vertices,
            t.components,
            t.closed_components,
            t.boundary_edges,
            t.nonmanifold_edges,
            t.zero_area_faces,
            t.duplicate_faces
        )?;
        if self.lights.is_empty() {
            writeln!(f, "  no lights")?;
        }
        for l in &self.lights {
            let [px, py, pz] = l.position;
            let [dx, dy, dz] = l.direction;
            writeln!(
                f,
                "  light {} {} \"{}\": position ({px:.4}, {py:.4}, {pz:.4}), direction ({dx:.4}, {dy:.4}, {dz:.4}), intensity {}",
                l.index, l.kind, l.name, l.intensity
            )?;
        }
        for w in &self.warnings {
            writeln!(f, "  warning: {w}")?;
        }
        Ok(())
    }
}
