//! Stage 1, load: a glTF/GLB file → [`Scene`], world-space geometry in f64 with back-links to
//! the file's nodes, meshes, primitives and vertices, and the lights.
//!
//! Only this module and `output/` touch f32 or the glTF crates.

mod accessor;
pub mod emitters;
mod file;
mod ground;
mod json;
pub mod lights;
mod load;
#[cfg(test)]
pub(crate) mod testutil;

use std::path::PathBuf;

use glam::{DMat4, DVec3};

use crate::geom::Aabb;

pub use accessor::{read_accessor, read_indices, AccessorData, MAX_UNBACKED_VALUES};
pub use emitters::{emissive_lights, Emitter};
pub(crate) use file::read_regular_file;
pub use file::{uri_file_path, GltfFile};
pub use ground::{with_ground_plane, GROUND_NAME};
pub use load::{load, load_file, MAX_NODE_PATH_BYTES, MAX_SCENE_TRIANGLES, MAX_SCENE_VERTICES};

/// A bad input: the file, the element (node / mesh / accessor / light … with index and name)
/// and what is wrong with it. Displayed as one line.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{}: {element}: {problem}", file.display())]
pub struct LoadError {
    pub file: PathBuf,
    pub element: String,
    pub problem: String,
}

/// The loaded scene. Every position and light position in here is in world space *minus
/// [`Scene::origin`]* (a local origin, so that far-from-origin assets keep f64 precision).
#[derive(Debug, Clone)]
pub struct Scene {
    /// The parsed source file, kept whole for the writer.
    pub file: GltfFile,
    /// World-space point subtracted from every position (centre of the world bounds).
    pub origin: DVec3,
    /// One per (node, mesh primitive) drawn as triangles.
    pub instances: Vec<Instance>,
    pub lights: Vec<Light>,
    /// Bounds of all instance vertices (relative to `origin`).
    pub bounds: Aabb,
    /// Non-fatal findings (skipped line/point primitives, …), one line each.
    pub warnings: Vec<String>,
}

/// One primitive of one mesh as placed by one node.
#[derive(Debug, Clone)]
pub struct Instance {
    pub node: usize,
    /// The node's name, or "" when it has none.
    pub node_name: String,
    /// Names of the node's ancestors from the scene root down to and including the node
    /// (unnamed nodes give ""): `--receivers`/`--occluders` globs match any of them.
    pub node_path: Vec<String>,
    pub mesh: usize,
    pub mesh_name: String,
    pub primitive: usize,
    /// The node's absolute world matrix, composed in f64 (not relative to `origin`).
    pub world: DMat4,
    /// One per vertex of the primitive's POSITION accessor: world space minus origin.
    pub positions: Vec<DVec3>,
    /// Triangles as indices into `positions` (lists, strips and fans expanded; indexed or not).
    pub triangles: Vec<[u32; 3]>,
    pub material: Option<usize>,
    /// Linear emitted radiance: `emissiveFactor` × `KHR_materials_emissive_strength` (zero
    /// when not emissive). Emissive faces become area lights in the area-light stage.
    pub emission: DVec3,
    /// Material `doubleSided`.
    pub double_sided: bool,
    /// The node has a skin (its drawn shape depends on the animation pose).
    pub skinned: bool,
    /// The primitive has morph targets.
    pub morphed: bool,
}

/// Where a light came from.
#[derive(Debug, Clone, PartialEq)]
pub enum LightSource {
    /// `KHR_lights_punctual` light index, placed by `node`.
    Punctual { light: usize, node: usize },
    /// `EXT_lights_area` light index, placed by `node`.
    Area { light: usize, node: usize },
    /// An emissive primitive (`--emissive-lights`): mesh `mesh`, primitive `primitive`, as
    /// placed by `node`.
    Emissive {
        node: usize,
        mesh: usize,
        primitive: usize,
    },
    /// Added on the command line (`--sun`, …).
    CommandLine,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    Directional,
    Point,
    /// Cone half-angles in radians.
    Spot {
        inner_cone: f64,
        outer_cone: f64,
    },
    /// Rectangle in the light's local XY plane, centred on its position: `width` along
    /// `x_axis`, `height` along `y_axis` (world units, node scale applied).
    Rect {
        width: f64,
        height: f64,
    },
    /// Disk in the light's local XY plane (world units, node scale applied).
    Disk {
        diameter: f64,
    },
    /// A planar polygon (an emissive mesh face, or merged coplanar faces): its corners are
    /// [`Light::polygon`], in the plane through `position` spanned by `x_axis`, `y_axis`;
    /// emits one-sided along `direction`.
    Polygon,
    /// A sun with an angular diameter (radians, > 0): a distant disk of directions centred on
    /// `direction`, its intensity in lux as for a directional light.
    SoftSun {
        angular_diameter: f64,
    },
}

impl LightKind {
    pub fn name(&self) -> &'static str {
        match self {
            LightKind::Directional => "directional",
            LightKind::Point => "point",
            LightKind::Spot { .. } => "spot",
            LightKind::Rect { .. } => "rect",
            LightKind::Disk { .. } => "disk",
            LightKind::Polygon => "polygon",
            LightKind::SoftSun { .. } => "soft sun",
        }
    }

    /// Lights with an extent (soft shadows): rect, disk, polygon and the soft sun.
    pub fn is_area(&self) -> bool {
        matches!(
            self,
            LightKind::Rect { .. }
                | LightKind::Disk { .. }
                | LightKind::Polygon
                | LightKind::SoftSun { .. }
        )
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    pub name: String,
    pub source: LightSource,
    pub kind: LightKind,
    /// Linear RGB.
    pub color: DVec3,
    /// lux (directional), candela (point, spot), nits (area).
    pub intensity: f64,
    /// World position minus the scene origin (unused for directional lights).
    pub position: DVec3,
    /// Unit direction the light travels (the node's local −Z in world space). Area lights
    /// emit toward this side only.
    pub direction: DVec3,
    /// Unit world directions of the light's local +X and +Y (the area light's frame).
    pub x_axis: DVec3,
    pub y_axis: DVec3,
    /// `KHR_lights_punctual` range, if given.
    pub range: Option<f64>,
    /// [`LightKind::Polygon`]: the corners (world minus origin), in order; empty otherwise.
    pub polygon: Vec<DVec3>,
}
