//! `--ground-plane`: a square ground under the scene, added to the file itself (a new mesh
//! and node named `epsbake_ground`), so an asset's contact shadow can be baked and seen on
//! its own. Tests and benchmarks use it to put real assets "on a ground plane under a sun".

use serde_json::{json, Value};

use super::{load_file, LoadError, Scene};

/// The node and mesh name of the added ground.
pub const GROUND_NAME: &str = "epsbake_ground";

/// Adds a ground square at the lowest point of the scene's bounds, centred under it, `size`
/// times as wide as the scene's larger horizontal extent (Y is up).
pub fn with_ground_plane(scene: Scene, size: f64) -> Result<Scene, LoadError> {
    let mut file = scene.file;
    let lo = scene.bounds.min + scene.origin;
    let hi = scene.bounds.max + scene.origin;
    let c = (lo + hi) * 0.5;
    let half = 0.5 * size * (hi.x - lo.x).max(hi.z - lo.z).max(f64::MIN_POSITIVE);
    let y = lo.y;
    let corners = [
        [c.x - half, y, c.z - half],
        [c.x + half, y, c.z - half],
        [c.x + half, y, c.z + half],
        [c.x - half, y, c.z + half],
    ];
    let mut bytes = Vec::with_capacity(72);
    for p in &corners {
        for v in p {
            bytes.extend_from_slice(&(*v as f32).to_le_bytes());
        }
    }
    // Counter-clockwise seen from above (+Y): the ground faces up.
    for i in [0u32, 2, 1, 0, 3, 2] {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    let f32s = |i: usize| corners.iter().map(move |p| p[i] as f32);
    let min: Vec<f32> = (0..3)
        .map(|i| f32s(i).fold(f32::INFINITY, f32::min))
        .collect();
    let max: Vec<f32> = (0..3)
        .map(|i| f32s(i).fold(f32::NEG_INFINITY, f32::max))
        .collect();

    let root = &mut file.json;
    let push = |root: &mut Value, key: &str, item: Value| -> usize {
        if !root.get(key).is_some_and(Value::is_array) {
            root[key] = json!([]);
        }
        let a = root[key].as_array_mut().expect("array");
        a.push(item);
        a.len() - 1
    };
    let buffer = push(root, "buffers", json!({"byteLength": bytes.len()}));
    let pos_view = push(
        root,
        "bufferViews",
        json!({"buffer": buffer, "byteOffset": 0, "byteLength": 48}),
    );
    let idx_view = push(
        root,
        "bufferViews",
        json!({"buffer": buffer, "byteOffset": 48, "byteLength": 24}),
    );
    let pos = push(
        root,
        "accessors",
        json!({"bufferView": pos_view, "componentType": 5126, "count": 4, "type": "VEC3", "min": min, "max": max}),
    );
    let idx = push(
        root,
        "accessors",
        json!({"bufferView": idx_view, "componentType": 5125, "count": 6, "type": "SCALAR"}),
    );
    let mesh = push(
        root,
        "meshes",
        json!({"name": GROUND_NAME, "primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]}),
    );
    let node = push(root, "nodes", json!({"name": GROUND_NAME, "mesh": mesh}));
    let scene_index = root.get("scene").and_then(Value::as_u64).unwrap_or(0) as usize;
    if root
        .get("scenes")
        .and_then(|s| s.get(scene_index))
        .is_none()
    {
        push(root, "scenes", json!({"nodes": []}));
    }
    let scene_nodes = &mut root["scenes"][scene_index]["nodes"];
    if !scene_nodes.is_array() {
        *scene_nodes = json!([]);
    }
    scene_nodes.as_array_mut().expect("array").push(json!(node));
    file.buffers.push(bytes);
    file.root = serde_json::from_value(file.json.clone()).map_err(|e| LoadError {
        file: file.path.clone(),
        element: "JSON".into(),
        problem: format!("after adding the ground plane: {e}"),
    })?;
    load_file(file)
}
