//! Writes epsbake's test fixtures (and their README) into a directory.
//!
//! `cargo run --release --example gen_fixtures -- fixtures/`
//!
//! The generator itself lives in `fixtures/gen/mod.rs`, shared with
//! `tests/fixtures_fresh.rs`, which checks that the committed files are fresh.

#[path = "../fixtures/gen/mod.rs"]
mod fixture_gen;

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let dir = args
        .next()
        .map_or_else(|| PathBuf::from("fixtures"), PathBuf::from);
    if args.next().is_some() {
        eprintln!("usage: gen_fixtures [OUTPUT_DIR]   (default: fixtures)");
        return ExitCode::FAILURE;
    }
    match fixture_gen::write_all(&dir) {
        Ok(written) => {
            for (name, triangles) in written {
                if name.ends_with(".glb") {
                    println!("{}: {} triangles", dir.join(&name).display(), triangles);
                } else {
                    println!("{}", dir.join(&name).display());
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("gen_fixtures: writing into {}: {e}", dir.display());
            ExitCode::FAILURE
        }
    }
}
