//! Fuzz target over the whole pipeline on tiny scenes: bytes → `GltfFile::from_slice` →
//! `load_file` → analytic bake under a sun (with and without `--ground-plane`) → write →
//! load the output again.
//!
//! Every failure must be a `LoadError`/`BakeError` value, never a panic; the baked values
//! must be finite and in [0, 1]; what the writer produced must load back. Scenes bigger than
//! `MAX_TRIANGLES` are only loaded (their bake would be slow, not wrong).
#![no_main]

use std::path::Path;

use epsbake::scene::{load_file, with_ground_plane, GltfFile};
use epsbake::{BakeOptions, Method, NoProgress};
use libfuzzer_sys::fuzz_target;

const MAX_TRIANGLES: usize = 3000;

fn check_values(bake: &epsbake::Bake) {
    for b in &bake.primitives {
        let n = b.geometry.vertex_count();
        assert_eq!(b.factor.len(), n, "one factor per vertex");
        assert_eq!(b.visibility.len(), n * b.light_count, "one value per vertex and light");
        for &v in b.visibility.iter().chain(&b.factor) {
            assert!((0.0..=1.0).contains(&v), "value {v} outside [0, 1]");
        }
    }
}

fuzz_target!(|data: &[u8]| {
    // A directory that does not exist: relative external URIs fail to resolve.
    let path = Path::new("/nonexistent-epsbake-fuzz/input.glb");
    let Ok(file) = GltfFile::from_slice(path, data) else {
        return;
    };
    let Ok(scene) = load_file(file) else {
        return;
    };
    let triangles: usize = scene.instances.iter().map(|i| i.triangles.len()).sum();
    if triangles > MAX_TRIANGLES {
        return;
    }
    let opts = BakeOptions {
        method: Method::Analytic,
        suns: vec![epsbake::geom::DVec3::new(0.3, -1.0, 0.2)],
        ..Default::default()
    };
    let scenes = [Some(scene.clone()), with_ground_plane(scene, 3.0).ok()];
    let out_dir = std::env::temp_dir().join(format!("epsbake-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&out_dir);
    for scene in scenes.into_iter().flatten() {
        let Ok(bake) = epsbake::bake(&scene, &opts, &NoProgress) else {
            continue;
        };
        check_values(&bake);
        let out = out_dir.join("out.glb");
        if epsbake::output::write(&scene, &bake.primitives, &out).is_ok() {
            let again = epsbake::scene::load(&out);
            assert!(again.is_ok(), "the written output does not load: {:?}", again.err());
        }
    }
});
