//! `--ground-plane`: a square ground under the scene, added to the file itself (a new mesh
//! and node named `epsbake_ground`), so an asset's contact shadow can be baked and seen on
//! its own. Tests and benchmarks use it to put real assets "on a ground plane under a sun".

use serde_json::{json, Value};

use super::{load_file, LoadError, Scene};

/// The node and mesh name of the added ground.
pub const GROUND_NAME: &str = "epsbake_ground";

/// Quads along each side of the ground.
pub const GRID: usize = 8;

/// Adds a ground square at the lowest point of the scene's bounds, centred under it, `size`
/// times as wide as the scene's larger horizontal extent (Y is up).
pub fn with_ground_plane(scene: Scene, size: f64) -> Result<Scene, LoadError> {
    let fail = |problem: String| LoadError {
        file: scene.file.path.clone(),
        element: "--ground-plane".into(),
        problem,
    };
    if !(size.is_finite() && size > 0.0) {
        return Err(fail(format!(
            "scale {size}: must be a finite number greater than 0"
        )));
    }
    if scene.bounds.is_empty() {
        return Err(fail(
            "the scene has no triangle geometry to put a ground under".into(),
        ));
    }
    let lo = scene.bounds.min + scene.origin;
    let hi = scene.bounds.max + scene.origin;
    let c = (lo + hi) * 0.5;
    let half = 0.5 * size * (hi.x - lo.x).max(hi.z - lo.z).max(f64::MIN_POSITIVE);
    let y = lo.y;
    // A grid rather than two triangles, as a real ground would be: shadows then split
    // many small faces instead of one huge one.
    let n = GRID;
    let mut corners = Vec::with_capacity((n + 1) * (n + 1));
    for j in 0..=n {
        for i in 0..=n {
            let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
            corners.push([c.x - half + 2.0 * half * u, y, c.z - half + 2.0 * half * v]);
        }
    }
    let mut bytes = Vec::with_capacity(corners.len() * 12 + n * n * 24);
    for p in &corners {
        for v in p {
            bytes.extend_from_slice(&(*v as f32).to_le_bytes());
        }
    }
    let position_bytes = bytes.len();
    // Counter-clockwise seen from above (+Y): the ground faces up.
    for j in 0..n {
        for i in 0..n {
            let a = (j * (n + 1) + i) as u32;
            let (b, c, d) = (a + 1, a + (n + 1) as u32 + 1, a + (n + 1) as u32);
            for idx in [a, c, b, a, d, c] {
                bytes.extend_from_slice(&idx.to_le_bytes());
            }
        }
    }
    let index_count = 6 * n * n;
    if corners.iter().flatten().any(|v| !(*v as f32).is_finite()) {
        return Err(fail(format!(
            "a ground {} wide at ({}, {}, {}) does not fit in f32 coordinates",
            2.0 * half,
            c.x,
            y,
            c.z
        )));
    }
    let mut file = scene.file;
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
        json!({"buffer": buffer, "byteOffset": 0, "byteLength": position_bytes}),
    );
    let idx_view = push(
        root,
        "bufferViews",
        json!({"buffer": buffer, "byteOffset": position_bytes, "byteLength": index_count * 4}),
    );
    let pos = push(
        root,
        "accessors",
        json!({"bufferView": pos_view, "componentType": 5126, "count": corners.len(), "type": "VEC3", "min": min, "max": max}),
    );
    let idx = push(
        root,
        "accessors",
        json!({"bufferView": idx_view, "componentType": 5125, "count": index_count, "type": "SCALAR"}),
    );
    let mesh = push(
        root,
        "meshes",
        json!({"name": GROUND_NAME, "primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]}),
    );
    let node = push(root, "nodes", json!({"name": GROUND_NAME, "mesh": mesh}));
    let mut scene_index = root.get("scene").and_then(Value::as_u64).unwrap_or(0) as usize;
    if root
        .get("scenes")
        .and_then(|s| s.get(scene_index))
        .is_none()
    {
        // No scenes: the loader drew every parentless node. A scene made now must list
        // them all, or the asset would vanish from its own bake behind the new ground.
        let mut has_parent = vec![false; node];
        for n in root["nodes"].as_array().into_iter().flatten() {
            for c in n
                .get("children")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
            {
                if let Some(c) = c.as_u64().and_then(|c| has_parent.get_mut(c as usize)) {
                    *c = true;
                }
            }
        }
        let roots: Vec<usize> = (0..node).filter(|&i| !has_parent[i]).collect();
        scene_index = push(root, "scenes", json!({ "nodes": roots }));
        root["scene"] = json!(scene_index);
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
