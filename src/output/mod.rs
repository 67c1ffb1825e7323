//! Stage 7, write: the baked glTF and the report.

pub mod report;
pub mod write;

pub use report::{LightReport, Report, Timings};
pub use write::{
    check_output_path, shadow_mask_semantic, write, write_atomic, WriteError, WriteStats,
};
