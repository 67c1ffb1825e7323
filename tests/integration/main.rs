//! One integration binary, grouped by feature (ripgrep's layout).

mod analytic;
mod bad_input;
mod cli;
mod determinism;
mod hostile;
mod preview;
mod properties;
mod robust;
mod roundtrip;
mod sampled;
mod soft;
mod sweep;
mod util;
