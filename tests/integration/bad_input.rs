//! Each class of bad input: a clear one-line message naming the file and the element, a
//! non-zero exit, and no output file left behind.

use std::path::{Path, PathBuf};

use base64::Engine;
use serde_json::{json, Value};

use crate::util::*;

/// Splits a GLB into its JSON and BIN chunks.
pub(crate) fn split_glb(bytes: &[u8]) -> (Value, Vec<u8>) {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let bin_start = 20 + json_len;
    let bin = if bytes.len() > bin_start + 8 {
        let len = u32::from_le_bytes(bytes[bin_start..bin_start + 4].try_into().unwrap()) as usize;
        bytes[bin_start + 8..bin_start + 8 + len].to_vec()
    } else {
        Vec::new()
    };
    (json, bin)
}

pub(crate) fn pack_glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

/// The box-on-plane fixture with its JSON edited by `edit`.
pub(crate) fn edited_fixture(dir: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let bytes = std::fs::read(fixture("box_on_plane.glb")).unwrap();
    let (mut json, bin) = split_glb(&bytes);
    edit(&mut json);
    let path = dir.join(name);
    std::fs::write(&path, pack_glb(&json, &bin)).unwrap();
    path
}

/// A one-triangle .gltf with an embedded buffer, positions and optional indices.
pub(crate) fn triangle_gltf(
    dir: &Path,
    name: &str,
    positions: [f32; 9],
    indices: Option<[u32; 3]>,
) -> PathBuf {
    let mut bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    let mut accessors = vec![
        json!({"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
        "min": [0, 0, 0], "max": [1, 1, 0]}),
    ];
    let mut views = vec![json!({"buffer": 0, "byteOffset": 0, "byteLength": 36})];
    let mut prim = json!({"attributes": {"POSITION": 0}});
    if let Some(ix) = indices {
        bin.extend(ix.iter().flat_map(|i| i.to_le_bytes()));
        views.push(json!({"buffer": 0, "byteOffset": 36, "byteLength": 12}));
        accessors
            .push(json!({"bufferView": 1, "componentType": 5125, "count": 3, "type": "SCALAR"}));
        prim["indices"] = json!(1);
    }
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "Tri"}],
        "meshes": [{"primitives": [prim]}],
        "accessors": accessors, "bufferViews": views,
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
    });
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

/// Bakes `input`; asserts failure, a message naming the file and containing each of `needles`,
/// that the input is untouched and that the output directory stays empty.
pub(crate) fn assert_refused(input: &Path, needles: &[&str]) {
    let out_dir = tempdir();
    let output = out_dir.path().join("out.glb");
    let before = std::fs::read(input).ok();
    let out = epsbake(&["bake", s(input), "-o", s(&output), "--sun", "0,-1,0"]);
    assert_eq!(std::fs::read(input).ok(), before, "the input is untouched");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{} was accepted", input.display());
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let file_name = input.file_name().unwrap().to_str().unwrap();
    assert!(stderr.contains(file_name), "names the file: {stderr}");
    for n in needles {
        assert!(
            stderr.to_lowercase().contains(&n.to_lowercase()),
            "mentions {n:?}: {stderr}"
        );
    }
    assert!(only_files(out_dir.path(), &[]), "no output left behind");
}

#[test]
fn truncated_glb() {
    let dir = tempdir();
    let bytes = std::fs::read(fixture("box_on_plane.glb")).unwrap();
    let path = dir.path().join("truncated.glb");
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    assert_refused(&path, &[]);
    std::fs::write(&path, &bytes[..10]).unwrap();
    assert_refused(&path, &[]);
}

#[test]
fn wrong_chunk_length() {
    let dir = tempdir();
    let mut bytes = std::fs::read(fixture("box_on_plane.glb")).unwrap();
    bytes[12..16].copy_from_slice(&(u32::MAX - 3).to_le_bytes());
    let path = dir.path().join("chunk.glb");
    std::fs::write(&path, &bytes).unwrap();
    assert_refused(&path, &[]);
}

#[test]
fn not_gltf() {
    let dir = tempdir();
    let path = dir.path().join("notes.glb");
    std::fs::write(&path, b"this is not a glTF file at all").unwrap();
    assert_refused(&path, &[]);
    let path = dir.path().join("notes.gltf");
    std::fs::write(&path, b"{ not json").unwrap();
    assert_refused(&path, &["json"]);
    let path = dir.path().join("latin1.gltf");
    std::fs::write(
        &path,
        b"{\"asset\":{\"version\":\"2.0\"},\"nodes\":[{\"name\":\"caf\xe9\"}]}",
    )
    .unwrap();
    assert_refused(&path, &[]);
}

#[test]
fn accessor_past_its_buffer() {
    let dir = tempdir();
    let path = edited_fixture(dir.path(), "past.glb", |j| {
        j["accessors"][0]["count"] = json!(1_000_000);
    });
    assert_refused(&path, &["accessor 0"]);
}

#[test]
fn billion_indices() {
    let dir = tempdir();
    let path = edited_fixture(dir.path(), "billion.glb", |j| {
        let idx = j["meshes"][0]["primitives"][0]["indices"].as_u64().unwrap() as usize;
        j["accessors"][idx]["count"] = json!(1_000_000_000u64);
    });
    assert_refused(&path, &["accessor"]);
}

#[test]
fn nan_position() {
    let dir = tempdir();
    let path = triangle_gltf(
        dir.path(),
        "nan.gltf",
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, f32::NAN, 1.0, 0.0],
        None,
    );
    assert_refused(&path, &["accessor 0"]);
    let path = triangle_gltf(
        dir.path(),
        "inf.gltf",
        [0.0, 0.0, f32::INFINITY, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        None,
    );
    assert_refused(&path, &["accessor 0"]);
}

#[test]
fn index_out_of_range() {
    let dir = tempdir();
    let path = triangle_gltf(
        dir.path(),
        "index.gltf",
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        Some([0, 1, 7]),
    );
    assert_refused(&path, &["index"]);
}

#[test]
fn missing_external_buffer() {
    let dir = tempdir();
    let path = triangle_gltf(dir.path(), "missing.gltf", [0.0; 9], None);
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    doc["buffers"][0]["uri"] = json!("missing.bin");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    assert_refused(&path, &["buffer 0", "missing.bin"]);
}

#[test]
fn compressed_input_is_refused_with_a_reason() {
    let dir = tempdir();
    let path = edited_fixture(dir.path(), "draco.glb", |j| {
        j["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
        j["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    });
    assert_refused(&path, &["draco"]);
    let path = edited_fixture(dir.path(), "meshopt.glb", |j| {
        j["extensionsUsed"] = json!(["EXT_meshopt_compression"]);
        j["extensionsRequired"] = json!(["EXT_meshopt_compression"]);
    });
    assert_refused(&path, &["meshopt"]);
}

#[test]
fn spot_light_with_invalid_cone() {
    let dir = tempdir();
    let path = edited_fixture(dir.path(), "spot.glb", |j| {
        j["extensions"]["KHR_lights_punctual"]["lights"][0] =
            json!({"type": "spot", "spot": {"innerConeAngle": 0.2, "outerConeAngle": 3.0}});
    });
    assert_refused(&path, &["light 0"]);
    let path = edited_fixture(dir.path(), "spot_missing.glb", |j| {
        j["extensions"]["KHR_lights_punctual"]["lights"][0] = json!({"type": "spot"});
    });
    assert_refused(&path, &["light 0"]);
}

#[test]
fn node_cycle_and_deep_hierarchy() {
    let dir = tempdir();
    let path = edited_fixture(dir.path(), "cycle.glb", |j| {
        let nodes = j["nodes"].as_array_mut().unwrap();
        let n = nodes.len();
        nodes.push(json!({"name": "A", "children": [n + 1]}));
        nodes.push(json!({"name": "B", "children": [n]}));
        j["scenes"][0]["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!(n));
    });
    assert_refused(&path, &["node"]);
    // 100,000 nested nodes: no stack overflow, either a bake or a clear refusal.
    let path = edited_fixture(dir.path(), "deep.glb", |j| {
        let nodes = j["nodes"].as_array_mut().unwrap();
        let first = nodes.len();
        for k in 0..100_000 {
            nodes.push(json!({"children": [first + k + 1]}));
        }
        nodes.push(json!({"mesh": 0}));
        j["scenes"][0]["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!(first));
    });
    let out_dir = tempdir();
    let out = epsbake(&[
        "bake",
        s(&path),
        "-o",
        s(&out_dir.path().join("o.glb")),
        "-q",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("panicked") && !stderr.contains("overflow"),
        "{stderr}"
    );
}

#[test]
fn output_never_overwrites_the_input() {
    let dir = tempdir();
    let input = dir.path().join("scene.glb");
    std::fs::copy(fixture("box_on_plane.glb"), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    let out = epsbake(&["bake", s(&input), "-o", s(&input), "--sun", "0,-1,0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("input"));
    assert_eq!(std::fs::read(&input).unwrap(), before);

    // A .gltf output whose sibling .bin is the input's buffer.
    let gltf = dir.path().join("a.gltf");
    let bin = dir.path().join("b.bin");
    let tri = triangle_gltf(
        dir.path(),
        "tmp.gltf",
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        None,
    );
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&tri).unwrap()).unwrap();
    let data = doc["buffers"][0]["uri"]
        .as_str()
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .to_string();
    std::fs::write(
        &bin,
        base64::engine::general_purpose::STANDARD
            .decode(data)
            .unwrap(),
    )
    .unwrap();
    doc["buffers"][0]["uri"] = json!("b.bin");
    std::fs::write(&gltf, serde_json::to_vec(&doc).unwrap()).unwrap();
    let bin_before = std::fs::read(&bin).unwrap();
    let out = epsbake(&[
        "bake",
        s(&gltf),
        "-o",
        s(&dir.path().join("b.gltf")),
        "--sun",
        "0,-1,0",
    ]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(std::fs::read(&bin).unwrap(), bin_before);
}

#[test]
fn bad_options() {
    let dir = tempdir();
    let output = dir.path().join("o.glb");
    let input = fixture("box_on_plane.glb");
    for args in [
        vec!["--sun", "0,0,0"],
        vec!["--sun", "1,2"],
        vec!["--method", "exact"],
        vec!["--subdivide", "99"],
    ] {
        let mut all = vec!["bake", s(&input), "-o", s(&output)];
        all.extend(args.iter());
        let out = epsbake(&all);
        assert!(!out.status.success(), "{args:?} accepted");
        assert!(!output.exists());
    }
    let out = epsbake(&["bake", s(&input), "-o", s(&dir.path().join("o.obj"))]);
    assert!(String::from_utf8_lossy(&out.stderr).contains(".glb or .gltf"));
}
