//! Reading a glTF / GLB file: container, JSON (raw and typed), required extensions, buffers.

use std::path::{Path, PathBuf};

use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};
use base64::Engine;

use super::LoadError;

/// A parsed glTF file: its JSON (raw, for the writer, and typed) and its resolved buffers.
#[derive(Debug, Clone)]
pub struct GltfFile {
    pub path: PathBuf,
    /// The input was a GLB container.
    pub is_glb: bool,
    /// The JSON exactly as parsed (key order preserved): the writer edits a copy of it.
    pub json: serde_json::Value,
    /// The same JSON, typed.
    pub root: gltf_json::Root,
    /// Bytes of each buffer, by buffer index (GLB BIN chunk, external file or data URI).
    pub buffers: Vec<Vec<u8>>,
}

/// Required extensions that mean the geometry is compressed.
const COMPRESSION_EXTENSIONS: &[&str] = &[
    "KHR_draco_mesh_compression",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
];

/// Required extensions we read correctly (or that cannot change what we bake).
fn required_extension_ok(name: &str) -> bool {
    matches!(
        name,
        "KHR_mesh_quantization"
            | "KHR_texture_transform"
            | "KHR_lights_punctual"
            | "EXT_lights_area"
            // Texture formats: they change how images decode, never the geometry.
            | "KHR_texture_basisu"
            | "EXT_texture_webp"
            | "EXT_texture_avif"
            | "MSFT_texture_dds"
    ) || name.starts_with("KHR_materials_")
}

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// `kind index ("name")`, or `kind index` when unnamed: the element part of a [`LoadError`].
pub(crate) fn describe(kind: &str, index: usize, name: Option<&str>) -> String {
    match name {
        Some(n) => format!("{kind} {index} ({n:?})"),
        None => format!("{kind} {index}"),
    }
}

impl GltfFile {
    /// Reads and parses a `.gltf` or `.glb` file and resolves its buffers (GLB BIN chunk,
    /// `data:` URIs, external files relative to the file's directory).
    pub fn open(path: &Path) -> Result<GltfFile, LoadError> {
        let bytes = read_regular_file(path, None).map_err(|e| LoadError {
            file: path.to_path_buf(),
            element: "file".into(),
            problem: format!("cannot read: {e}"),
        })?;
        GltfFile::from_slice(path, &bytes)
    }

    /// Parses file contents already in memory. `path` names the file in messages and is the
    /// base for external buffer URIs.
    pub fn from_slice(path: &Path, bytes: &[u8]) -> Result<GltfFile, LoadError> {
        let fail = |element: &str, problem: String| LoadError {
            file: path.to_path_buf(),
            element: element.to_string(),
            problem,
        };
        let is_glb = bytes.starts_with(GLB_MAGIC);
        let (json_bytes, bin) = if is_glb {
            let glb = parse_glb(bytes).map_err(|(e, p)| fail(&e, p))?;
            (glb.json, glb.bin)
        } else {
            (bytes, None)
        };
        let json_bytes = trim_json(json_bytes);
        if !is_glb && json_bytes.first() != Some(&b'{') {
            return Err(fail(
                "file",
                "not a glTF file: neither a GLB (magic \"glTF\") nor a JSON object".into(),
            ));
        }
        let json: serde_json::Value =
            serde_json::from_slice(json_bytes).map_err(|e| fail("JSON", e.to_string()))?;
        if !json.is_object() {
            return Err(fail("JSON", "the top level is not an object".into()));
        }
        check_required_extensions(&json).map_err(|p| fail("extensionsRequired", p))?;
        super::lights::check_light_definitions(&json).map_err(|(e, p)| fail(&e, p))?;
        let root: gltf_json::Root =
            serde_json::from_slice(json_bytes).map_err(|e| fail("JSON", e.to_string()))?;
        let mut file = GltfFile {
            path: path.to_path_buf(),
            is_glb,
            json,
            root,
            buffers: Vec::new(),
        };
        file.buffers = file.resolve_buffers(bin)?;
        Ok(file)
    }

    /// A [`LoadError`] about this file.
    pub(crate) fn error(
        &self,
        element: impl Into<String>,
        problem: impl Into<String>,
    ) -> LoadError {
        LoadError {
            file: self.path.clone(),
            element: element.into(),
            problem: problem.into(),
        }
    }

    pub(crate) fn accessor_element(&self, i: usize) -> String {
        let name = self.root.accessors.get(i).and_then(|a| a.name.as_deref());
        describe("accessor", i, name)
    }

    pub(crate) fn node_element(&self, i: usize) -> String {
        let name = self.root.nodes.get(i).and_then(|n| n.name.as_deref());
        describe("node", i, name)
    }

    pub(crate) fn mesh_element(&self, i: usize) -> String {
        let name = self.root.meshes.get(i).and_then(|m| m.name.as_deref());
        describe("mesh", i, name)
    }

    pub(crate) fn primitive_element(&self, mesh: usize, primitive: usize) -> String {
        format!("{} primitive {primitive}", self.mesh_element(mesh))
    }

    pub(crate) fn material_element(&self, i: usize) -> String {
        let name = self.root.materials.get(i).and_then(|m| m.name.as_deref());
        describe("material", i, name)
    }

    pub(crate) fn scene_element(&self, i: usize) -> String {
        let name = self.root.scenes.get(i).and_then(|s| s.name.as_deref());
        describe("scene", i, name)
    }

    fn buffer_element(&self, i: usize) -> String {
        match self.root.buffers.get(i).and_then(|b| b.uri.as_deref()) {
            Some(uri) if uri.starts_with("data:") => format!("buffer {i} (data URI)"),
            Some(uri) => format!("buffer {i} (uri {uri:?})"),
            None => describe(
                "buffer",
                i,
                self.root.buffers.get(i).and_then(|b| b.name.as_deref()),
            ),
        }
    }

    fn resolve_buffers(&self, bin: Option<&[u8]>) -> Result<Vec<Vec<u8>>, LoadError> {
        let base = self.path.parent().unwrap_or(Path::new(""));
        let mut out = Vec::with_capacity(self.root.buffers.len());
        let mut bin = bin;
        for (i, buffer) in self.root.buffers.iter().enumerate() {
            let element = self.buffer_element(i);
            let raw = super::json::path(&self.json, &["buffers"]).and_then(|b| b.get(i));
            if raw
                .and_then(|b| super::json::field(b, "byteLength"))
                .is_none()
            {
                return Err(self.error(element, "has no byteLength"));
            }
            let mut data = match buffer.uri.as_deref() {
                None => {
                    let meshopt = raw
                        .and_then(|b| super::json::field(b, "extensions"))
                        .and_then(|e| {
                            ["EXT_meshopt_compression", "KHR_meshopt_compression"]
                                .into_iter()
                                .find(|k| super::json::field(e, k).is_some())
                        });
                    if let Some(ext) = meshopt {
                        return Err(self.error(
                            element,
                            format!(
                                "is a {ext} fallback buffer without data: the file is \
                                 compressed; decompress it first (e.g. `gltf-transform copy \
                                 in.glb out.glb`)"
                            ),
                        ));
                    }
                    if !self.is_glb {
                        return Err(self.error(
                            element,
                            "has no uri (only the first buffer of a GLB may refer to its BIN chunk)",
                        ));
                    }
                    match bin.take() {
                        Some(b) => b.to_vec(),
                        None => {
                            return Err(self.error(
                                element,
                                "has no uri, and the GLB has no (unclaimed) BIN chunk for it",
                            ))
                        }
                    }
                }
                Some(uri) if uri.starts_with("data:") => {
                    decode_data_uri(uri).map_err(|p| self.error(&element, p))?
                }
                Some(uri) => {
                    if has_scheme(uri) {
                        return Err(self.error(
                            element,
                            "URI scheme not supported: only relative file paths and data: URIs",
                        ));
                    }
                    let decoded = percent_decode(uri);
                    let rel = String::from_utf8(decoded).map_err(|_| {
                        self.error(&element, "the uri is not valid UTF-8 once percent-decoded")
                    })?;
                    let full = base.join(&rel);
                    // At most byteLength bytes: a huge file (or /dev/zero) is not read whole.
                    read_regular_file(&full, Some(buffer.byte_length.0)).map_err(|e| {
                        self.error(&element, format!("cannot read {}: {e}", full.display()))
                    })?
                }
            };
            let declared = buffer.byte_length.0;
            if (data.len() as u64) < declared {
                return Err(self.error(
                    element,
                    format!(
                        "holds {} bytes, fewer than its byteLength {declared}",
                        data.len()
                    ),
                ));
            }
            // Drop GLB chunk padding (and any excess): a buffer is exactly byteLength bytes.
            data.truncate(declared as usize);
            out.push(data);
        }
        Ok(out)
    }
}

/// Reads a regular file, at most `limit` bytes of it. Anything else (a directory, a FIFO
/// that would block, a device such as `/dev/zero` that never ends) is an error, so that a
/// URI cannot make the loader hang or exhaust memory.
pub(crate) fn read_regular_file(path: &Path, limit: Option<u64>) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    // Checked before opening: opening a FIFO for reading blocks until a writer comes.
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::other(
            "not a regular file (a directory, device or pipe)",
        ));
    }
    let file = std::fs::File::open(path)?;
    let len = limit.map_or(meta.len(), |l| l.min(meta.len()));
    // A capacity hint only (the file may change size while read), capped.
    let mut data = Vec::with_capacity(len.min(1 << 28) as usize);
    file.take(limit.unwrap_or(u64::MAX))
        .read_to_end(&mut data)?;
    Ok(data)
}

struct Glb<'a> {
    json: &'a [u8],
    bin: Option<&'a [u8]>,
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a GLB into its JSON and BIN chunks. Errors are `(element, problem)`.
fn parse_glb(bytes: &[u8]) -> Result<Glb<'_>, (String, String)> {
    let header = |p: String| ("GLB header".to_string(), p);
    if bytes.len() < 12 {
        return Err(header(format!(
            "the file is {} bytes, shorter than the 12-byte GLB header",
            bytes.len()
        )));
    }
    let version = u32_at(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(header(format!(
            "GLB version {version} is not supported (only glTF 2.0)"
        )));
    }
    let length = u32_at(bytes, 8).unwrap_or(0) as usize;
    if length > bytes.len() {
        return Err(header(format!(
            "the header gives a length of {length} bytes, but the file has only {} (truncated?)",
            bytes.len()
        )));
    }
    if length < 12 {
        return Err(header(format!(
            "the header gives a length of {length} bytes, less than the header itself"
        )));
    }
    let data = &bytes[..length];
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    let mut chunk = 0usize;
    while at < data.len() {
        let element = format!("GLB chunk {chunk}");
        let (Some(len), Some(kind)) = (u32_at(data, at), u32_at(data, at + 4)) else {
            return Err((
                element,
                format!(
                    "truncated chunk header at byte {at} (the GLB is {} bytes)",
                    data.len()
                ),
            ));
        };
        let start = at + 8;
        let end = start
            .checked_add(len as usize)
            .filter(|&e| e <= data.len())
            .ok_or_else(|| {
                (
                    element.clone(),
                    format!(
                        "chunk length {len} at byte {at} runs past the end of the GLB ({} bytes)",
                        data.len()
                    ),
                )
            })?;
        let body = &data[start..end];
        if chunk == 0 {
            if kind != CHUNK_JSON {
                return Err((element, "the first chunk is not a JSON chunk".into()));
            }
            json = Some(body);
        } else if kind == CHUNK_BIN && bin.is_none() {
            bin = Some(body);
        } else if kind == CHUNK_JSON {
            return Err((element, "a second JSON chunk".into()));
        }
        at = end;
        chunk += 1;
    }
    let json = json.ok_or_else(|| ("GLB".to_string(), "the GLB has no JSON chunk".to_string()))?;
    Ok(Glb { json, bin })
}

/// Drops a UTF-8 byte-order mark and trailing NUL / whitespace padding.
fn trim_json(bytes: &[u8]) -> &[u8] {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let mut end = bytes.len();
    while end > 0 && matches!(bytes[end - 1], 0 | b' ' | b'\t' | b'\r' | b'\n') {
        end -= 1;
    }
    let mut start = 0;
    while start < end && matches!(bytes[start], b' ' | b'\t' | b'\r' | b'\n') {
        start += 1;
    }
    &bytes[start..end]
}

fn check_required_extensions(json: &serde_json::Value) -> Result<(), String> {
    let Some(required) = json.get("extensionsRequired") else {
        return Ok(());
    };
    let list = required
        .as_array()
        .ok_or_else(|| "is not an array".to_string())?;
    let mut names = Vec::with_capacity(list.len());
    for v in list {
        names.push(
            v.as_str()
                .ok_or_else(|| format!("holds a non-string entry {v}"))?,
        );
    }
    if let Some(c) = names.iter().find(|n| COMPRESSION_EXTENSIONS.contains(n)) {
        return Err(format!(
            "the file is compressed with {c}, which epsbake does not decode: decompress it first \
             (e.g. `gltf-transform copy in.glb out.glb`, or `gltfpack -i in.glb -o out.glb` \
             without -cc), then bake the uncompressed file"
        ));
    }
    let unsupported: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| !required_extension_ok(n))
        .collect();
    if !unsupported.is_empty() {
        return Err(format!(
            "the file requires {}, which epsbake does not support: it could not bake the file \
             correctly",
            unsupported.join(", ")
        ));
    }
    Ok(())
}

/// `scheme:` at the start of a URI (not a one-letter Windows drive).
fn has_scheme(uri: &str) -> bool {
    let Some(colon) = uri.find(':') else {
        return false;
    };
    let scheme = &uri[..colon];
    scheme.len() > 1
        && scheme.starts_with(|c: char| c.is_ascii_alphabetic())
        && scheme
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
}

fn hex(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

/// The file a relative (non-`data:`) URI names, relative to `dir`: percent-decoded. `None`
/// for a URI with a scheme or that is not UTF-8 once decoded.
pub fn uri_file_path(dir: &Path, uri: &str) -> Option<PathBuf> {
    if uri.starts_with("data:") || has_scheme(uri) {
        return None;
    }
    String::from_utf8(percent_decode(uri))
        .ok()
        .map(|rel| dir.join(rel))
}

/// `%XX` → byte; malformed escapes are kept as they are.
fn percent_decode(s: &str) -> Vec<u8> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            if let (Some(h), Some(l)) = (
                b.get(i + 1).copied().and_then(hex),
                b.get(i + 2).copied().and_then(hex),
            ) {
                out.push(h * 16 + l);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    out
}

fn decode_data_uri(uri: &str) -> Result<Vec<u8>, String> {
    let rest = &uri["data:".len()..];
    let comma = rest
        .find(',')
        .ok_or_else(|| "malformed data URI: no ',' before the data".to_string())?;
    let (meta, payload) = (&rest[..comma], &rest[comma + 1..]);
    if meta.ends_with(";base64") {
        let engine = GeneralPurpose::new(
            &base64::alphabet::STANDARD,
            GeneralPurposeConfig::new()
                .with_decode_padding_mode(DecodePaddingMode::Indifferent)
                .with_decode_allow_trailing_bits(true),
        );
        let payload: Vec<u8> = if payload.contains('%') {
            percent_decode(payload)
        } else {
            payload.as_bytes().to_vec()
        };
        let payload: Vec<u8> = payload
            .into_iter()
            .filter(|b| !b.is_ascii_whitespace())
            .collect();
        engine
            .decode(&payload)
            .map_err(|e| format!("bad base64 in data URI: {e}"))
    } else {
        Ok(percent_decode(payload))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::testutil::*;

    const MIN: &str = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":8}]}"#;

    #[test]
    fn glb_with_bin_chunk() {
        let bytes = glb(MIN, Some(&[1, 2, 3, 4, 5, 6, 7, 8]));
        let f = GltfFile::from_slice(Path::new("a.glb"), &bytes).unwrap();
        assert!(f.is_glb);
        assert_eq!(f.buffers, vec![vec![1, 2, 3, 4, 5, 6, 7, 8]]);
        // Chunk padding is not part of the buffer.
        let j = MIN.replace("8", "6");
        let f =
            GltfFile::from_slice(Path::new("a.glb"), &glb(&j, Some(&[1, 2, 3, 4, 5, 6]))).unwrap();
        assert_eq!(f.buffers, vec![vec![1, 2, 3, 4, 5, 6]]);
    }

    #[test]
    fn truncated_glb_is_an_error() {
        let bytes = glb(MIN, Some(&[0; 8]));
        for cut in [4, 11, 12, 19, 30, bytes.len() - 1] {
            let e = GltfFile::from_slice(Path::new("a.glb"), &bytes[..cut]).unwrap_err();
            assert!(e.element.starts_with("GLB"), "{cut}: {e}");
        }
        let e = GltfFile::from_slice(Path::new("a.glb"), &bytes[..bytes.len() - 1]).unwrap_err();
        assert_eq!(e.element, "GLB header");
        assert!(e.problem.contains("truncated"), "{e}");
        // Wrong chunk length, header length patched to match the file.
        let mut bad = bytes.clone();
        bad[12..16].copy_from_slice(&10_000u32.to_le_bytes());
        let e = GltfFile::from_slice(Path::new("a.glb"), &bad).unwrap_err();
        assert_eq!(e.element, "GLB chunk 0");
        assert!(e.problem.contains("runs past the end"), "{e}");
        // Missing BIN chunk.
        let e = GltfFile::from_slice(Path::new("a.glb"), &glb(MIN, None)).unwrap_err();
        assert!(e.to_string().contains("a.glb: buffer 0: has no uri"), "{e}");
    }

    #[test]
    fn not_gltf_and_bad_json() {
        let e = GltfFile::from_slice(Path::new("x.gltf"), b"\x89PNG\r\n").unwrap_err();
        assert!(e.problem.contains("not a glTF file"), "{e}");
        let e = GltfFile::from_slice(Path::new("x.gltf"), b"{\"asset\": ").unwrap_err();
        assert_eq!(e.element, "JSON");
        let e = GltfFile::from_slice(Path::new("x.gltf"), b"{\"asset\":{\"version\":\"2\xff\"}}")
            .unwrap_err();
        assert_eq!(e.element, "JSON");
        let e = GltfFile::from_slice(Path::new("x.gltf"), b"{}").unwrap_err();
        assert_eq!(e.element, "JSON");
        assert!(e.problem.contains("asset"), "{e}");
        // Deep nesting is refused by serde's recursion limit, not a stack overflow.
        let deep = format!(
            "{{\"asset\":{{\"version\":\"2.0\"}},\"extras\":{}{}}}",
            "[".repeat(100_000),
            "]".repeat(100_000)
        );
        let e = GltfFile::from_slice(Path::new("x.gltf"), deep.as_bytes()).unwrap_err();
        assert_eq!(e.element, "JSON");
    }

    #[test]
    fn draco_and_unknown_required_extensions_are_refused() {
        let j = r#"{"asset":{"version":"2.0"},"extensionsUsed":["KHR_draco_mesh_compression"],
            "extensionsRequired":["KHR_draco_mesh_compression"]}"#;
        let e = GltfFile::from_slice(Path::new("d.gltf"), j.as_bytes()).unwrap_err();
        assert_eq!(e.element, "extensionsRequired");
        assert!(e.problem.contains("compressed"), "{e}");
        assert!(e.problem.contains("KHR_draco_mesh_compression"), "{e}");
        assert!(e.problem.contains("gltf-transform"), "{e}");
        let j = r#"{"asset":{"version":"2.0"},"extensionsRequired":["EXT_meshopt_compression"]}"#;
        let e = GltfFile::from_slice(Path::new("d.gltf"), j.as_bytes()).unwrap_err();
        assert!(e.problem.contains("decompress"), "{e}");
        let j = r#"{"asset":{"version":"2.0"},"extensionsUsed":["EXT_meshopt_compression"],
            "buffers":[{"byteLength":4,"extensions":{"EXT_meshopt_compression":{"fallback":true}}}]}"#;
        let e = GltfFile::from_slice(Path::new("d.gltf"), j.as_bytes()).unwrap_err();
        assert!(e.problem.contains("compressed"), "{e}");
        let j = r#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_mesh_quantization",
            "KHR_materials_emissive_strength","KHR_texture_transform","EXT_lights_area"]}"#;
        GltfFile::from_slice(Path::new("d.gltf"), j.as_bytes()).unwrap();
        let j = r#"{"asset":{"version":"2.0"},"extensionsRequired":["EXT_mesh_gpu_instancing"]}"#;
        let e = GltfFile::from_slice(Path::new("d.gltf"), j.as_bytes()).unwrap_err();
        assert!(e.problem.contains("EXT_mesh_gpu_instancing"), "{e}");
    }

    #[test]
    fn data_uris_and_external_buffers() {
        assert_eq!(
            decode_data_uri("data:application/octet-stream;base64,AQID").unwrap(),
            [1, 2, 3]
        );
        assert_eq!(decode_data_uri("data:;base64,AQI").unwrap(), [1, 2]);
        assert_eq!(decode_data_uri("data:,a%20b").unwrap(), b"a b");
        assert!(decode_data_uri("data:;base64,&&&").is_err());
        assert!(decode_data_uri("data:nocomma").is_err());

        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("my data.bin"), [9u8; 12]).unwrap();
        let j =
            r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":12,"uri":"my%20data.bin"}]}"#;
        let path = dir.path().join("s.gltf");
        std::fs::write(&path, j).unwrap();
        let f = GltfFile::open(&path).unwrap();
        assert_eq!(f.buffers[0], [9u8; 12]);

        let j =
            r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":13,"uri":"my%20data.bin"}]}"#;
        std::fs::write(&path, j).unwrap();
        let e = GltfFile::open(&path).unwrap_err();
        assert!(e.problem.contains("fewer than its byteLength 13"), "{e}");

        let j = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":"data:;base64,AAAAAA=="},
            {"byteLength":12,"uri":"scene.bin"}]}"#;
        std::fs::write(&path, j).unwrap();
        let e = GltfFile::open(&path).unwrap_err();
        assert_eq!(e.element, "buffer 1 (uri \"scene.bin\")");
        assert!(e.problem.contains("scene.bin"), "{e}");
        assert!(e
            .to_string()
            .contains("s.gltf: buffer 1 (uri \"scene.bin\"): cannot read"));

        let j = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":"https://x.org/a.bin"}]}"#;
        let e = GltfFile::from_slice(&path, j.as_bytes()).unwrap_err();
        assert!(e.problem.contains("scheme"), "{e}");
        let _ = data_uri(&[]);
    }

    #[test]
    fn helpers() {
        assert!(has_scheme("http://a"));
        assert!(!has_scheme("C:/x.bin"));
        assert!(!has_scheme("a.bin"));
        assert_eq!(percent_decode("%41%2x%"), b"A%2x%");
        assert_eq!(trim_json(b"\xEF\xBB\xBF {} \0\0"), b"{}");
        assert_eq!(describe("node", 3, Some("a\"b")), "node 3 (\"a\\\"b\")");
        assert_eq!(describe("node", 3, None), "node 3");
    }
}
