//! Stage 7, write: the input scene with its receiving primitives replaced by their baked
//! versions. The JSON is edited as a raw tree, so everything the bake does not touch —
//! materials, textures, animations, skins, cameras, unknown extensions, extras — survives.
//!
//! All input buffers are merged into one output buffer (the GLB `BIN` chunk, or one sibling
//! `.bin` for `.gltf` output), external images are embedded, and new accessors are appended.
//! The file is written to a temporary name beside the output and renamed into place.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::{json, Map, Value};

use crate::baked::{BakedGeometry, BakedPrimitive, VertexRecipe};
use crate::scene::{
    read_accessor, read_regular_file, uri_file_path, AccessorData, LoadError, Scene,
};

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{}: {problem}", path.display())]
    Output { path: PathBuf, problem: String },
    #[error(transparent)]
    Input(#[from] LoadError),
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct WriteStats {
    pub meshes_deinstanced: usize,
    pub primitives_replaced: usize,
    pub primitives_extended: usize,
    pub output_bytes: u64,
    pub warnings: Vec<String>,
}

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;

/// The semantic of the `k`-th shadow-mask attribute (four lights each).
pub fn shadow_mask_semantic(k: usize) -> String {
    if k == 0 {
        "_SHADOWMASK".to_string()
    } else {
        format!("_SHADOWMASK_{k}")
    }
}

/// Output format by extension: `.glb` or `.gltf` (with a sibling `.bin`).
fn is_glb_path(path: &Path) -> Result<bool, WriteError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("glb") => Ok(true),
        Some("gltf") => Ok(false),
        _ => Err(WriteError::Output {
            path: path.to_path_buf(),
            problem: "the output must end in .glb or .gltf".into(),
        }),
    }
}

fn canonical_target(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    let dir = parent
        .map(|p| p.canonicalize().unwrap_or_else(|_| p.to_path_buf()))
        .unwrap_or_else(|| std::env::current_dir().unwrap_or_default());
    match path.file_name() {
        Some(name) => dir.join(name),
        None => dir,
    }
}

/// Files of the input that an output path must never overwrite: the input itself and its
/// external buffers and images.
fn input_files(scene: &Scene) -> Vec<PathBuf> {
    let input = &scene.file.path;
    let dir = input.parent().unwrap_or(Path::new(""));
    let mut files = vec![canonical_target(input)];
    for key in ["buffers", "images"] {
        if let Some(items) = scene.file.json.get(key).and_then(Value::as_array) {
            for item in items {
                let uri = item.get("uri").and_then(Value::as_str);
                if let Some(path) = uri.and_then(|u| uri_file_path(dir, u)) {
                    files.push(canonical_target(&path));
                }
            }
        }
    }
    files
}

/// Checks the output path before any work: extension known, not one of the input's files.
pub fn check_output_path(scene: &Scene, output: &Path) -> Result<(), WriteError> {
    let glb = is_glb_path(output)?;
    let forbidden = input_files(scene);
    let mut targets = vec![canonical_target(output)];
    if !glb {
        targets.push(canonical_target(&output.with_extension("bin")));
    }
    for t in &targets {
        if forbidden.contains(t) {
            return Err(WriteError::Output {
                path: output.to_path_buf(),
                problem: format!(
                    "refusing to overwrite the input file {} (choose another output name)",
                    t.display()
                ),
            });
        }
    }
    Ok(())
}

/// Appends binary data and JSON objects for new accessors.
struct BinBuilder {
    bin: Vec<u8>,
    buffer_views: Vec<Value>,
    accessors: Vec<Value>,
    view_base: usize,
    accessor_base: usize,
}

impl BinBuilder {
    fn align(&mut self, to: usize) {
        while !self.bin.len().is_multiple_of(to) {
            self.bin.push(0);
        }
    }

    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        self.align(4);
        let mut view = json!({
            "buffer": 0,
            "byteOffset": self.bin.len(),
            "byteLength": bytes.len(),
        });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.buffer_views.push(view);
        self.view_base + self.buffer_views.len() - 1
    }

    fn floats(&mut self, values: &[f32], components: usize, with_bounds: bool) -> usize {
        let mut bytes = Vec::with_capacity(values.len() * 4);
        for v in values {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        let view = self.view(&bytes, Some(ARRAY_BUFFER));
        let count = values.len() / components.max(1);
        let mut acc = json!({
            "bufferView": view,
            "componentType": FLOAT,
            "count": count,
            "type": type_name(components),
        });
        if with_bounds && count > 0 {
            let mut min = vec![f32::INFINITY; components];
            let mut max = vec![f32::NEG_INFINITY; components];
            for chunk in values.chunks(components) {
                for (c, &v) in chunk.iter().enumerate() {
                    min[c] = min[c].min(v);
                    max[c] = max[c].max(v);
                }
            }
            acc["min"] = json!(min);
            acc["max"] = json!(max);
        }
        self.accessors.push(acc);
        self.accessor_base + self.accessors.len() - 1
    }

    fn joints(&mut self, values: &[u16]) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(ARRAY_BUFFER));
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": UNSIGNED_SHORT,
            "count": values.len() / 4,
            "type": "VEC4",
        }));
        self.accessor_base + self.accessors.len() - 1
    }

    fn indices(&mut self, triangles: &[[u32; 3]], vertex_count: usize) -> usize {
        let flat = triangles.iter().flatten();
        let (bytes, ty): (Vec<u8>, u32) = if vertex_count <= u16::MAX as usize {
            (
                flat.flat_map(|&i| (i as u16).to_le_bytes()).collect(),
                UNSIGNED_SHORT,
            )
        } else {
            (flat.flat_map(|&i| i.to_le_bytes()).collect(), UNSIGNED_INT)
        };
        let view = self.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": ty,
            "count": triangles.len() * 3,
            "type": "SCALAR",
        }));
        self.accessor_base + self.accessors.len() - 1
    }
}

fn type_name(components: usize) -> &'static str {
    match components {
        1 => "SCALAR",
        2 => "VEC2",
        3 => "VEC3",
        4 => "VEC4",
        9 => "MAT3",
        16 => "MAT4",
        _ => "SCALAR",
    }
}

/// Interpolates an accessor's elements at the recipes.
fn interpolate(data: &AccessorData, recipes: &[VertexRecipe]) -> Vec<f64> {
    let c = data.components;
    let mut out = Vec::with_capacity(recipes.len() * c);
    for r in recipes {
        for k in 0..c {
            let mut v = 0.0;
            for j in 0..3 {
                if r.weight[j] != 0.0 {
                    v += data.values[r.src[j] as usize * c + k] * r.weight[j];
                }
            }
            out.push(v);
        }
    }
    out
}

/// The source with the largest weight (for attributes that cannot be blended).
fn dominant(r: &VertexRecipe) -> usize {
    let mut best = 0;
    for j in 1..3 {
        if r.weight[j] > r.weight[best] {
            best = j;
        }
    }
    r.src[best] as usize
}

fn normalize_chunks(values: &mut [f64], stride: usize, len: usize) {
    for chunk in values.chunks_mut(stride) {
        let n = chunk[..len].iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.0 {
            for x in &mut chunk[..len] {
                *x /= n;
            }
        }
    }
}

fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&v| v as f32).collect()
}

fn accessor_index(v: &Value) -> Option<usize> {
    v.as_u64().map(|i| i as usize)
}

/// Writes `scene` with the baked primitives to `output`.
pub fn write(
    scene: &Scene,
    baked: &[BakedPrimitive],
    output: &Path,
) -> Result<WriteStats, WriteError> {
    check_output_path(scene, output)?;
    let glb = is_glb_path(output)?;
    let file = &scene.file;
    let mut root = file.json.clone();
    let mut stats = WriteStats::default();
    let mut bin: Vec<u8> = Vec::new();

    // 1. Merge every input buffer into buffer 0, keeping 16-byte alignment of each start so
    //    the original views stay aligned.
    let mut base = Vec::with_capacity(file.buffers.len());
    for data in &file.buffers {
        while !bin.len().is_multiple_of(16) {
            bin.push(0);
        }
        base.push(bin.len());
        bin.extend_from_slice(data);
    }
    if let Some(views) = root.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for view in views {
            let b = view.get("buffer").and_then(Value::as_u64).unwrap_or(0) as usize;
            let offset = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
            view["buffer"] = json!(0);
            view["byteOffset"] = json!(base.get(b).copied().unwrap_or(0) + offset);
        }
    }
    let view_base = root
        .get("bufferViews")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    let accessor_base = root
        .get("accessors")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    let mut builder = BinBuilder {
        bin,
        buffer_views: Vec::new(),
        accessors: Vec::new(),
        view_base,
        accessor_base,
    };

    // 2. Embed external images, so the output does not depend on its directory.
    let input_dir = file.path.parent().unwrap_or(Path::new("")).to_path_buf();
    if let Some(images) = root.get_mut("images").and_then(Value::as_array_mut) {
        for (i, image) in images.iter_mut().enumerate() {
            let Some(uri) = image.get("uri").and_then(Value::as_str).map(str::to_string) else {
                continue;
            };
            let Some(path) = uri_file_path(&input_dir, &uri) else {
                continue;
            };
            match read_regular_file(&path, None) {
                Ok(bytes) => {
                    let mime = mime_of(&uri, &bytes);
                    let view = builder.view(&bytes, None);
                    let obj = image.as_object_mut().expect("image is an object");
                    obj.remove("uri");
                    obj.insert("bufferView".into(), json!(view));
                    obj.insert("mimeType".into(), json!(mime));
                }
                Err(e) => stats.warnings.push(format!(
                    "image {i} (uri {uri:?}): cannot be read ({e}); its uri is kept as is"
                )),
            }
        }
    }

    // 3. Receiving nodes get their own mesh when the mesh is shared with another node.
    let mut by_node: BTreeMap<usize, Vec<&BakedPrimitive>> = BTreeMap::new();
    for b in baked {
        by_node
            .entry(scene.instances[b.instance].node)
            .or_default()
            .push(b);
    }
    let mut mesh_users: BTreeMap<usize, usize> = BTreeMap::new();
    if let Some(nodes) = root.get("nodes").and_then(Value::as_array) {
        for node in nodes {
            if let Some(m) = node.get("mesh").and_then(accessor_index) {
                *mesh_users.entry(m).or_default() += 1;
            }
        }
    }
    let mut receiving_users: BTreeMap<usize, usize> = BTreeMap::new();
    for prims in by_node.values() {
        *receiving_users
            .entry(scene.instances[prims[0].instance].mesh)
            .or_default() += 1;
    }
    // A mesh all of whose users receive is edited in place for its first user; every other
    // receiving user gets a copy, so non-receiving users keep the original.
    let mut original_taken: std::collections::BTreeSet<usize> = Default::default();
    for (&node, prims) in &by_node {
        let mesh = scene.instances[prims[0].instance].mesh;
        let all_receive = mesh_users.get(&mesh) == receiving_users.get(&mesh);
        let target_mesh = if all_receive && original_taken.insert(mesh) {
            mesh
        } else {
            // From the input, not `root`: the in-place user may have edited it already.
            let copy = file.json["meshes"][mesh].clone();
            let meshes = root["meshes"].as_array_mut().expect("meshes array");
            meshes.push(copy);
            let index = meshes.len() - 1;
            root["nodes"][node]["mesh"] = json!(index);
            stats.meshes_deinstanced += 1;
            index
        };
        for b in prims {
            let inst = &scene.instances[b.instance];
            let prim = root["meshes"][target_mesh]["primitives"][inst.primitive].take();
            let prim = write_primitive(scene, b, prim, &mut builder, &mut stats)?;
            root["meshes"][target_mesh]["primitives"][inst.primitive] = prim;
        }
    }

    // 4. One buffer for everything.
    let BinBuilder {
        mut bin,
        buffer_views,
        accessors,
        ..
    } = builder;
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    append_array(&mut root, "bufferViews", buffer_views);
    append_array(&mut root, "accessors", accessors);
    let bin_path = output.with_extension("bin");
    if bin.is_empty() {
        if let Some(obj) = root.as_object_mut() {
            obj.remove("buffers");
        }
    } else {
        let mut buffer = Map::new();
        buffer.insert("byteLength".into(), json!(bin.len()));
        if !glb {
            let name = bin_path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("scene.bin");
            buffer.insert("uri".into(), json!(uri_escape(name)));
        }
        root["buffers"] = json!([Value::Object(buffer)]);
    }

    // 5. Serialize and write atomically.
    if glb {
        let json_bytes = serde_json::to_vec(&root).map_err(|e| out_err(output, e))?;
        let mut bytes = Vec::with_capacity(json_bytes.len() + bin.len() + 64);
        let glb_file = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: 0,
            },
            json: std::borrow::Cow::Owned(json_bytes),
            bin: if bin.is_empty() {
                None
            } else {
                Some(std::borrow::Cow::Owned(bin))
            },
        };
        glb_file
            .to_writer(&mut bytes)
            .map_err(|e| out_err(output, format!("{e:?}")))?;
        stats.output_bytes = bytes.len() as u64;
        write_atomic(output, &[(output, &bytes)])?;
    } else {
        let mut json_bytes = serde_json::to_vec_pretty(&root).map_err(|e| out_err(output, e))?;
        json_bytes.push(b'\n');
        stats.output_bytes = (json_bytes.len() + bin.len()) as u64;
        if bin.is_empty() {
            write_atomic(output, &[(output, &json_bytes)])?;
        } else {
            write_atomic(output, &[(&bin_path, &bin), (output, &json_bytes)])?;
        }
    }
    Ok(stats)
}

fn append_array(root: &mut Value, key: &str, items: Vec<Value>) {
    if items.is_empty() {
        return;
    }
    match root.get_mut(key).and_then(Value::as_array_mut) {
        Some(a) => a.extend(items),
        None => root[key] = Value::Array(items),
    }
}

fn out_err(path: &Path, e: impl std::fmt::Display) -> WriteError {
    WriteError::Output {
        path: path.to_path_buf(),
        problem: e.to_string(),
    }
}

fn uri_escape(name: &str) -> String {
    let mut s = String::new();
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

fn mime_of(uri: &str, bytes: &[u8]) -> &'static str {
    if bytes.starts_with(&[0x89, b'P', b'N', b'G']) {
        "image/png"
    } else if bytes.starts_with(&[0xFF, 0xD8]) {
        "image/jpeg"
    } else if bytes.len() > 12 && &bytes[8..12] == b"WEBP" {
        "image/webp"
    } else if uri.to_ascii_lowercase().ends_with(".ktx2") {
        "image/ktx2"
    } else {
        "application/octet-stream"
    }
}

/// Writes every (path, bytes) to a temporary file beside it, then renames them in order; on
/// any failure the temporaries are removed and no output is left.
pub fn write_atomic(output: &Path, files: &[(&Path, &[u8])]) -> Result<(), WriteError> {
    let mut temps: Vec<(PathBuf, &Path)> = Vec::new();
    let cleanup = |temps: &[(PathBuf, &Path)]| {
        for (t, _) in temps {
            let _ = fs::remove_file(t);
        }
    };
    for (path, bytes) in files {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
        let tmp = path.with_file_name(format!(".{name}.epsbake-{}.tmp", std::process::id()));
        let result = fs::File::create(&tmp).and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_all()
        });
        temps.push((tmp, path));
        if let Err(e) = result {
            cleanup(&temps);
            return Err(out_err(
                output,
                format!("cannot write {}: {e}", path.display()),
            ));
        }
    }
    for (i, (tmp, path)) in temps.iter().enumerate() {
        if let Err(e) = fs::rename(tmp, path) {
            cleanup(&temps[i..]);
            return Err(out_err(
                output,
                format!("cannot rename into {}: {e}", path.display()),
            ));
        }
    }
    Ok(())
}

/// Replaces (refaceted) or extends (original geometry) one primitive's JSON.
fn write_primitive(
    scene: &Scene,
    baked: &BakedPrimitive,
    mut prim: Value,
    builder: &mut BinBuilder,
    stats: &mut WriteStats,
) -> Result<Value, WriteError> {
    let file = &scene.file;
    let n = baked.geometry.vertex_count();
    // Every attribute is read per source vertex: one element per POSITION element (the
    // loader checks this; a mismatch here is an error, never an out-of-bounds index).
    let sources = scene.instances[baked.instance].positions.len();
    let read = |a: usize| -> Result<AccessorData, WriteError> {
        let d = read_accessor(file, a)?;
        if d.count != sources {
            return Err(file
                .error(
                    file.accessor_element(a),
                    format!(
                        "has {} elements, but the primitive has {sources} vertices",
                        d.count
                    ),
                )
                .into());
        }
        Ok(d)
    };
    let attributes: Vec<(String, usize)> = prim
        .get("attributes")
        .and_then(Value::as_object)
        .map(|a| {
            a.iter()
                .filter_map(|(k, v)| accessor_index(v).map(|i| (k.clone(), i)))
                .collect()
        })
        .unwrap_or_default();
    let original_color = attributes.iter().find(|(k, _)| k == "COLOR_0").map(|a| a.1);

    let mut new_attributes = Map::new();
    let color: Vec<f64> = match &baked.geometry {
        BakedGeometry::Original { .. } => {
            stats.primitives_extended += 1;
            match original_color {
                Some(a) => rgba(&read(a)?),
                None => vec![1.0; n * 4],
            }
        }
        BakedGeometry::Refaceted {
            vertices,
            triangles,
        } => {
            stats.primitives_replaced += 1;
            let mut color = vec![1.0; n * 4];
            for (name, acc) in &attributes {
                if name.starts_with("_SHADOWMASK") {
                    continue;
                }
                let d = read(*acc)?;
                let index = if name.starts_with("JOINTS_") {
                    let mut joints: Vec<u16> = Vec::with_capacity(vertices.len() * 4);
                    for r in vertices {
                        let s = dominant(r);
                        for k in 0..4 {
                            let j = d.values.get(s * d.components + k).copied().unwrap_or(0.0);
                            joints.push(j as u16);
                        }
                    }
                    builder.joints(&joints)
                } else {
                    let mut values = interpolate(&d, vertices);
                    if name == "NORMAL" {
                        // VEC3 (the loader checks it); the stride keeps any other shape in bounds.
                        normalize_chunks(&mut values, d.components, d.components.min(3));
                    } else if name == "TANGENT" && d.components == 4 {
                        normalize_chunks(&mut values, 4, 3);
                        for (chunk, r) in values.chunks_mut(4).zip(vertices) {
                            chunk[3] = d.values[dominant(r) * 4 + 3].signum();
                        }
                    }
                    if name == "COLOR_0" {
                        let rebuilt = AccessorData {
                            count: n,
                            components: d.components,
                            values,
                        };
                        color = rgba(&rebuilt);
                        continue;
                    }
                    builder.floats(&to_f32(&values), d.components, name == "POSITION")
                };
                new_attributes.insert(name.clone(), json!(index));
            }
            // Morph targets are linear in the weights too.
            if let Some(targets) = prim.get_mut("targets").and_then(Value::as_array_mut) {
                for target in targets {
                    if let Some(obj) = target.as_object_mut() {
                        for (_, v) in obj.iter_mut() {
                            if let Some(a) = accessor_index(v) {
                                let d = read(a)?;
                                let values = interpolate(&d, vertices);
                                *v = json!(builder.floats(&to_f32(&values), d.components, true));
                            }
                        }
                    }
                }
            }
            let indices = builder.indices(triangles, n);
            let obj = prim.as_object_mut().expect("primitive is an object");
            obj.insert("indices".into(), json!(indices));
            obj.remove("mode");
            color
        }
    };

    // COLOR_0 = original colour × the shadow factor (alpha kept).
    let mut out_color = color;
    for (v, f) in baked.factor.iter().enumerate() {
        for c in 0..3 {
            out_color[v * 4 + c] *= *f as f64;
        }
    }
    let color_index = builder.floats(&to_f32(&out_color), 4, false);

    // _SHADOWMASK, _SHADOWMASK_1, …: four lights each; unused channels are 1 (unshadowed).
    let lights = baked.light_count;
    let mut masks = Vec::new();
    for k in 0..lights.div_ceil(4) {
        let mut values = vec![1.0f32; n * 4];
        for v in 0..n {
            for c in 0..4 {
                let l = k * 4 + c;
                if l < lights {
                    values[v * 4 + c] = baked.visibility[v * lights + l];
                }
            }
        }
        masks.push((shadow_mask_semantic(k), builder.floats(&values, 4, false)));
    }

    let attrs = prim
        .as_object_mut()
        .expect("primitive is an object")
        .entry("attributes")
        .or_insert_with(|| json!({}));
    let attrs = attrs.as_object_mut().expect("attributes is an object");
    if matches!(baked.geometry, BakedGeometry::Refaceted { .. }) {
        *attrs = new_attributes;
    }
    attrs.retain(|k, _| !k.starts_with("_SHADOWMASK"));
    attrs.insert("COLOR_0".into(), json!(color_index));
    for (name, index) in masks {
        attrs.insert(name, json!(index));
    }
    Ok(prim)
}

/// Any COLOR_n accessor as RGBA (alpha 1 for RGB).
fn rgba(d: &AccessorData) -> Vec<f64> {
    let c = d.components.max(1);
    let mut out = Vec::with_capacity(d.count * 4);
    for chunk in d.values.chunks(c) {
        let get = |k: usize, default: f64| chunk.get(k).copied().unwrap_or(default);
        out.extend([get(0, 1.0), get(1, 1.0), get(2, 1.0), get(3, 1.0)]);
    }
    out
}
