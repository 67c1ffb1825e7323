//! The bake report: printed at the end, or as JSON with `--json`.

use std::fmt;

use serde::Serialize;

use crate::mesh::TopologySummary;
use crate::output::WriteStats;
use crate::scene::{Light, LightSource};

#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    pub load_s: f64,
    pub prepare_s: f64,
    pub bake_s: f64,
    pub write_s: f64,
    pub total_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct LightReport {
    pub index: usize,
    pub name: String,
    pub kind: &'static str,
    pub source: String,
    /// Where its value is stored, e.g. `_SHADOWMASK.x`.
    pub channel: String,
}

impl LightReport {
    pub fn new(index: usize, light: &Light) -> LightReport {
        let source = match &light.source {
            LightSource::Punctual { light, node } => {
                format!("KHR_lights_punctual light {light} on node {node}")
            }
            LightSource::Area { light, node } => {
                format!("EXT_lights_area light {light} on node {node}")
            }
            LightSource::Emissive {
                node,
                mesh,
                primitive,
            } => format!("emissive mesh {mesh} primitive {primitive} on node {node}"),
            LightSource::CommandLine => "command line".to_string(),
        };
        LightReport {
            index,
            name: light.name.clone(),
            kind: light.kind.name(),
            source,
            channel: format!(
                "{}.{}",
                crate::output::shadow_mask_semantic(index / 4),
                ["x", "y", "z", "w"][index % 4]
            ),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub input: String,
    pub output: Option<String>,
    pub method: &'static str,
    /// The absolute ε used (scene units), and as a fraction of the scene diagonal.
    pub epsilon: f64,
    pub epsilon_rel: f64,
    pub scene_diagonal: f64,
    pub lights: Vec<LightReport>,
    pub receiver_instances: usize,
    pub occluder_instances: usize,
    pub receiver_triangles: usize,
    pub occluder_triangles: usize,
    /// Triangles and vertices of the receiving primitives as written.
    pub output_triangles: usize,
    pub output_vertices: usize,
    pub shadow_rays: u64,
    pub topology: TopologySummary,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub analytic: Option<crate::shade::AnalyticStats>,
    pub write: WriteStats,
    pub timings: Timings,
    pub warnings: Vec<String>,
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "epsbake {} bake of {}", self.method, self.input)?;
        if let Some(o) = &self.output {
            writeln!(f, "  output       {o} ({} bytes)", self.write.output_bytes)?;
        }
        writeln!(
            f,
            "  epsilon      {:.6e} scene units ({:.3e} of the {:.6} diagonal)",
            self.epsilon, self.epsilon_rel, self.scene_diagonal
        )?;
        for l in &self.lights {
            writeln!(
                f,
                "  light {}      {} \"{}\" ({}) → {}",
                l.index, l.kind, l.name, l.source, l.channel
            )?;
        }
        writeln!(
            f,
            "  receivers    {} instances, {} triangles → {} triangles, {} vertices",
            self.receiver_instances,
            self.receiver_triangles,
            self.output_triangles,
            self.output_vertices
        )?;
        writeln!(
            f,
            "  occluders    {} instances, {} triangles; {} shadow rays",
            self.occluder_instances, self.occluder_triangles, self.shadow_rays
        )?;
        if let Some(a) = &self.analytic {
            let v = &a.visibility;
            writeln!(
                f,
                "  analytic     {} silhouette edges, {} ESLs ({} degenerate; {} multi-face, {} blocker-fan stops), {} swaths, {} segments, {} faces split ({} failed)",
                v.silhouette_edges, v.esls, v.degenerate_esls, v.multi_face_blocks, v.blocker_fans, v.swaths, v.discontinuity_segments, a.faces_split, a.faces_refacet_failed
            )?;
        }
        let t = &self.timings;
        writeln!(
            f,
            "  time         load {:.3}s  prepare {:.3}s  bake {:.3}s  write {:.3}s  total {:.3}s",
            t.load_s, t.prepare_s, t.bake_s, t.write_s, t.total_s
        )?;
        for w in self.warnings.iter().chain(&self.write.warnings) {
            writeln!(f, "  warning: {w}")?;
        }
        Ok(())
    }
}
