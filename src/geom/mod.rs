//! Geometry shared by every stage: f64 boxes and the scene's tolerances.

pub mod aabb;
pub mod polygon;
pub mod rng;
pub mod tolerance;

pub use aabb::Aabb;
pub use glam::{DMat4, DVec2, DVec3};
pub use tolerance::{EpsilonSpec, Tolerance};

/// Distance from `p` to the segment `a`–`b` (to `a` when the segment is a point).
pub fn segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let d = b - a;
    let l2 = d.length_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + d * t)
}
