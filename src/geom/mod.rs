//! Geometry shared by every stage: f64 boxes and the scene's tolerances.

pub mod aabb;
pub mod polygon;
pub mod rng;
pub mod tolerance;

pub use aabb::Aabb;
pub use glam::{DMat4, DVec2, DVec3};
pub use tolerance::{EpsilonSpec, Tolerance};
