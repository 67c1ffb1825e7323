//! Stages 5–6, refacet and shade for the analytic bake: receiving faces are split along
//! their discontinuity segments, and each output vertex gets its value per light.

mod grade;
pub mod hard;

pub use hard::{bake_analytic, AnalyticStats};
pub mod refine;
pub mod soft;
