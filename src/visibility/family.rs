//! The lines a hard light sends through the scene: all parallel to its direction
//! (directional light) or all through its position (point and spot lights).

use glam::DVec3;

use crate::scene::{Light, LightKind};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LineFamily {
    /// Unit direction of travel.
    Parallel { dir: DVec3 },
    /// The light's position (lines leave it).
    Point { pos: DVec3 },
}

impl LineFamily {
    /// The family of a hard light; `None` for area lights.
    pub fn of(light: &Light) -> Option<LineFamily> {
        match light.kind {
            LightKind::Directional => Some(LineFamily::Parallel {
                dir: light.direction.normalize(),
            }),
            LightKind::Point | LightKind::Spot { .. } => Some(LineFamily::Point {
                pos: light.position,
            }),
            LightKind::Rect { .. }
            | LightKind::Disk { .. }
            | LightKind::Polygon
            | LightKind::SoftSun { .. } => None,
        }
    }

    /// Unit direction of travel of the family's line through `x` (zero at a point light).
    pub fn dir_at(&self, x: DVec3) -> DVec3 {
        match *self {
            LineFamily::Parallel { dir } => dir,
            LineFamily::Point { pos } => (x - pos).normalize_or_zero(),
        }
    }
}
