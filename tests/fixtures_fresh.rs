//! The committed fixtures in `fixtures/` must be exactly what the generator produces.
//!
//! On failure, regenerate with `cargo run --release --example gen_fixtures -- fixtures/`
//! and commit the result.

#[path = "../fixtures/gen/mod.rs"]
mod fixture_gen;

use std::collections::BTreeSet;
use std::fs;
use std::path::Path;

const REGENERATE: &str =
    "regenerate with `cargo run --release --example gen_fixtures -- fixtures/`";

fn committed_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures"))
}

#[test]
fn committed_fixtures_are_fresh() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let written = fixture_gen::write_all(tmp.path()).expect("generating fixtures");
    let mut stale = Vec::new();
    for (name, _) in &written {
        let fresh = fs::read(tmp.path().join(name)).expect("reading generated file");
        match fs::read(committed_dir().join(name)) {
            Ok(committed) if committed == fresh => {}
            Ok(_) => stale.push(format!("{name} differs")),
            Err(e) => stale.push(format!("{name} missing ({e})")),
        }
    }
    // No committed .glb that the generator no longer makes.
    let generated: BTreeSet<&str> = written.iter().map(|(n, _)| n.as_str()).collect();
    for entry in fs::read_dir(committed_dir()).expect("listing fixtures/") {
        let name = entry.expect("dir entry").file_name();
        let name = name.to_string_lossy();
        if name.ends_with(".glb") && !generated.contains(name.as_ref()) {
            stale.push(format!("{name} is not generated any more"));
        }
    }
    assert!(stale.is_empty(), "stale fixtures: {stale:?}; {REGENERATE}");
}

#[test]
fn generation_is_deterministic() {
    let a = fixture_gen::all_fixtures();
    let b = fixture_gen::all_fixtures();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(x.glb == y.glb, "{} differs between two runs", x.name);
    }
}

#[test]
fn fixtures_load_with_gltf_crate() {
    for f in fixture_gen::all_fixtures() {
        let g = gltf::Gltf::from_slice(&f.glb).unwrap_or_else(|e| panic!("{}: {e}", f.name));
        let mut triangles = 0;
        for mesh in g.meshes() {
            for prim in mesh.primitives() {
                assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles, "{}", f.name);
                let count = match prim.indices() {
                    Some(a) => a.count(),
                    None => prim
                        .get(&gltf::Semantic::Positions)
                        .expect("POSITION")
                        .count(),
                };
                assert_eq!(count % 3, 0, "{}", f.name);
                triangles += count / 3;
            }
        }
        assert_eq!(triangles, f.triangles, "{}", f.name);
        for view in g.views() {
            assert_eq!(view.offset() % 4, 0, "{}: unaligned buffer view", f.name);
        }
        for acc in g.accessors() {
            assert!(acc.view().is_some(), "{}: sparse/empty accessor", f.name);
        }
        assert!(g.nodes().any(|n| n.name() == Some("Ground")), "{}", f.name);
    }
}
