//! One integration binary, grouped by feature (ripgrep's layout).

// The MSRV rose to 1.88 with i_overlay, which arms this lint; `% n != 0` reads fine.
#![allow(clippy::manual_is_multiple_of)]

mod analytic;
mod bad_input;
mod cli;
mod determinism;
mod roundtrip;
mod sampled;
mod soft;
mod util;
