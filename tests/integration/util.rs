//! Shared helpers: paths, running the CLI, the validator, reading outputs back.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn fixture(name: &str) -> PathBuf {
    root().join("fixtures").join(name)
}

/// A file of `../shared/scenes/`.
pub fn shared_scene(rel: &str) -> PathBuf {
    root().join("../shared/scenes").join(rel)
}

pub fn tempdir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("epsbake-test")
        .tempdir()
        .expect("temp dir")
}

pub fn epsbake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_epsbake"))
        .args(args)
        .output()
        .expect("run epsbake")
}

pub fn epsbake_ok(args: &[&str]) -> Output {
    let out = epsbake(args);
    assert!(
        out.status.success(),
        "epsbake {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The Khronos glTF-Validator's error count and first messages for a file.
pub struct Validation {
    pub errors: u64,
    pub messages: Vec<String>,
}

pub fn validate(files: &[&Path]) -> Vec<Validation> {
    let script = root().join("tools/validator/validate.mjs");
    assert!(
        root()
            .join("tools/validator/node_modules/gltf-validator")
            .exists(),
        "the glTF validator is not installed: run `npm ci --prefix tools/validator`"
    );
    let out = Command::new("node")
        .arg(&script)
        .args(files)
        .output()
        .expect("run node");
    assert!(
        out.status.success(),
        "validator: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|line| {
            let v: serde_json::Value = serde_json::from_str(line).expect("validator JSON");
            Validation {
                errors: v["errors"].as_u64().unwrap_or(u64::MAX),
                messages: v["messages"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .map(|m| m.as_str().unwrap_or("").to_string())
                            .collect()
                    })
                    .unwrap_or_default(),
            }
        })
        .collect()
}

/// Asserts that the validator reports no error for any of `files`.
pub fn assert_valid(files: &[&Path]) {
    for (r, f) in validate(files).iter().zip(files) {
        assert_eq!(r.errors, 0, "{}: {:?}", f.display(), r.messages);
    }
}

/// Triangles over all instances, as epsbake's loader sees them.
pub fn triangle_count(path: &Path) -> usize {
    let scene = epsbake::scene::load(path).expect("load");
    scene.instances.iter().map(|i| i.triangles.len()).sum()
}

/// The values of a primitive attribute of the first instance of a node named `node`.
pub fn attribute(path: &Path, node: &str, semantic: &str) -> epsbake::scene::AccessorData {
    let scene = epsbake::scene::load(path).expect("load");
    let inst = scene
        .instances
        .iter()
        .find(|i| i.node_name == node)
        .unwrap_or_else(|| panic!("no node {node}"));
    let root = &scene.file.json;
    let index = root["meshes"][inst.mesh]["primitives"][inst.primitive]["attributes"][semantic]
        .as_u64()
        .unwrap_or_else(|| panic!("{node} has no {semantic}"));
    epsbake::scene::read_accessor(&scene.file, index as usize).expect("accessor")
}

/// No file in `dir` other than `keep`.
pub fn only_files(dir: &Path, keep: &[&str]) -> bool {
    std::fs::read_dir(dir)
        .expect("read dir")
        .filter_map(|e| e.ok())
        .all(|e| keep.contains(&e.file_name().to_str().unwrap_or("")))
}
