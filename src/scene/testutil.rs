//! Builders for tiny in-memory glTF files (tests only).

use std::path::Path;

use base64::Engine;
use serde_json::{json, Value};

use super::{load::load_file, GltfFile, LoadError, Scene};

pub(crate) fn data_uri(bytes: &[u8]) -> String {
    format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

pub(crate) fn parse(j: &Value) -> Result<GltfFile, LoadError> {
    GltfFile::from_slice(Path::new("test.gltf"), j.to_string().as_bytes())
}

pub(crate) fn load_json(j: &Value) -> Result<Scene, LoadError> {
    load_file(parse(j)?)
}

/// Accumulates one buffer with one view per accessor.
#[derive(Default)]
pub(crate) struct Bin {
    pub bytes: Vec<u8>,
    pub views: Vec<Value>,
    pub accessors: Vec<Value>,
}

impl Bin {
    /// Adds a view holding `data` and returns its index.
    pub fn view(&mut self, data: &[u8]) -> usize {
        while !self.bytes.len().is_multiple_of(4) {
            self.bytes.push(0);
        }
        self.views
            .push(json!({"buffer": 0, "byteOffset": self.bytes.len(), "byteLength": data.len()}));
        self.bytes.extend_from_slice(data);
        self.views.len() - 1
    }

    /// Adds an accessor; returns its index.
    pub fn accessor(&mut self, a: Value) -> usize {
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    pub fn f32s(&mut self, data: &[f32], ty: &str) -> usize {
        let n = match ty {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            _ => 4,
        };
        let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        let v = self.view(&bytes);
        self.accessor(
            json!({"bufferView": v, "componentType": 5126, "count": data.len() / n, "type": ty}),
        )
    }

    pub fn u16s(&mut self, data: &[u16]) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        let v = self.view(&bytes);
        self.accessor(
            json!({"bufferView": v, "componentType": 5123, "count": data.len(), "type": "SCALAR"}),
        )
    }

    /// `rest` (an object) with `buffers`, `bufferViews`, `accessors` and `asset` set.
    pub fn gltf(&self, mut rest: Value) -> Value {
        let o = rest.as_object_mut().expect("an object");
        o.insert("asset".into(), json!({"version": "2.0"}));
        o.insert(
            "buffers".into(),
            json!([{"byteLength": self.bytes.len(), "uri": data_uri(&self.bytes)}]),
        );
        o.insert("bufferViews".into(), Value::Array(self.views.clone()));
        o.insert("accessors".into(), Value::Array(self.accessors.clone()));
        rest
    }
}

/// A GLB container around `json` and an optional BIN chunk.
pub(crate) fn glb(json: &str, bin: Option<&[u8]>) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&j);
    if let Some(b) = bin {
        let mut b = b.to_vec();
        while b.len() % 4 != 0 {
            b.push(0);
        }
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
        out.extend_from_slice(&b);
    }
    let len = out.len() as u32;
    out[8..12].copy_from_slice(&len.to_le_bytes());
    out
}

/// An area light of `kind` centred at `at`, emitting straight down (−Y), its width along X
/// and its height along −Z.
pub(crate) fn downward_area_light(kind: super::LightKind, at: glam::DVec3) -> super::Light {
    use glam::DVec3;
    super::Light {
        name: "area".into(),
        source: super::LightSource::CommandLine,
        kind,
        color: DVec3::ONE,
        intensity: 1.0,
        position: at,
        direction: DVec3::NEG_Y,
        x_axis: DVec3::X,
        y_axis: DVec3::NEG_Z,
        range: None,
        polygon: Vec::new(),
    }
}

/// The two triangles of a quad from its corners in order.
pub(crate) fn quad_of(p: [glam::DVec3; 4]) -> [[glam::DVec3; 3]; 2] {
    [[p[0], p[1], p[2]], [p[0], p[2], p[3]]]
}

/// A closed room [−1, 1] × [0, 2] × [−1, 1], two triangles per wall, floor first, then the
/// triangles `inside`.
pub(crate) fn closed_room(inside: &[[glam::DVec3; 3]]) -> Vec<[glam::DVec3; 3]> {
    let c = glam::DVec3::new;
    let mut tris = Vec::new();
    for y in [0.0, 2.0] {
        tris.extend(quad_of([
            c(-1., y, -1.),
            c(1., y, -1.),
            c(1., y, 1.),
            c(-1., y, 1.),
        ]));
    }
    for x in [-1.0, 1.0] {
        tris.extend(quad_of([
            c(x, 0., -1.),
            c(x, 2., -1.),
            c(x, 2., 1.),
            c(x, 0., 1.),
        ]));
    }
    for z in [-1.0, 1.0] {
        tris.extend(quad_of([
            c(-1., 0., z),
            c(1., 0., z),
            c(1., 2., z),
            c(-1., 2., z),
        ]));
    }
    tris.extend_from_slice(inside);
    tris
}
