//! Accessor decoding with every offset and length checked before use.

use gltf_json::accessor::{ComponentType, Type};
use gltf_json::validation::Checked;

use super::{GltfFile, LoadError};

/// An accessor's elements decoded to f64 (normalized integers dequantized per the glTF
/// spec, sparse substitution applied): `values.len() == count * components`.
#[derive(Debug, Clone, PartialEq)]
pub struct AccessorData {
    pub count: usize,
    pub components: usize,
    pub values: Vec<f64>,
}

impl AccessorData {
    /// Element `i` (its `components` values), `None` past the end.
    pub fn get(&self, i: usize) -> Option<&[f64]> {
        let start = i.checked_mul(self.components)?;
        self.values.get(start..start.checked_add(self.components)?)
    }
}

/// The most values an accessor may hold that are not backed by buffer bytes (an accessor
/// without `bufferView`, zeros plus sparse substitution): 2^24 values (5.6 M VEC3
/// elements), 128 MiB of f64. Backed accessors are bounded by the file's own size; this
/// bounds what a few bytes of JSON can make the loader allocate.
pub const MAX_UNBACKED_VALUES: u64 = 1 << 24;

/// Decodes accessor `index` to f64: all component types, `normalized` dequantized per the
/// glTF spec (`max(c/127, -1)`, `c/255`, `max(c/32767, -1)`, `c/65535`), non-normalized
/// integers as their plain values (KHR_mesh_quantization), byteStride, accessors without
/// bufferView (zeros) and sparse substitution.
pub fn read_accessor(file: &GltfFile, index: usize) -> Result<AccessorData, LoadError> {
    let (count, components, values) = read_generic(file, index, decode_f64, |_| Ok(()))?;
    Ok(AccessorData {
        count,
        components,
        values,
    })
}

/// Reads an index accessor: SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT. The
/// values are not checked against a vertex count here.
pub fn read_indices(file: &GltfFile, index: usize) -> Result<Vec<u32>, LoadError> {
    let (_, _, values) = read_generic(file, index, decode_u32, |layout| {
        if layout.components != 1 {
            return Err("an index accessor must be SCALAR".to_string());
        }
        match layout.component {
            ComponentType::U8 | ComponentType::U16 | ComponentType::U32 => Ok(()),
            c => Err(format!(
                "an index accessor must be UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT, not {}",
                component_name(c)
            )),
        }
    })?;
    Ok(values)
}

fn component_name(c: ComponentType) -> &'static str {
    match c {
        ComponentType::I8 => "BYTE",
        ComponentType::U8 => "UNSIGNED_BYTE",
        ComponentType::I16 => "SHORT",
        ComponentType::U16 => "UNSIGNED_SHORT",
        ComponentType::U32 => "UNSIGNED_INT",
        ComponentType::F32 => "FLOAT",
    }
}

/// How one element is laid out in memory.
#[derive(Debug, Clone, Copy)]
struct Layout {
    component: ComponentType,
    normalized: bool,
    /// Values per element.
    components: usize,
    /// Matrix columns (1 for scalars and vectors).
    columns: usize,
    /// Bytes from one column's start to the next (matrix columns are 4-byte aligned).
    column_stride: usize,
    /// Bytes of one element, padding included.
    size: usize,
}

impl Layout {
    fn new(component: ComponentType, ty: Type, normalized: bool) -> Layout {
        let (rows, columns) = match ty {
            Type::Scalar => (1, 1),
            Type::Vec2 => (2, 1),
            Type::Vec3 => (3, 1),
            Type::Vec4 => (4, 1),
            Type::Mat2 => (2, 2),
            Type::Mat3 => (3, 3),
            Type::Mat4 => (4, 4),
        };
        let csize = component.size();
        let column_stride = if columns > 1 {
            (rows * csize).div_ceil(4) * 4
        } else {
            rows * csize
        };
        Layout {
            component,
            normalized,
            components: rows * columns,
            columns,
            column_stride,
            size: column_stride * columns,
        }
    }

    /// Decodes one element from `bytes` (at least `self.size` long) into `out`.
    fn decode<T>(
        &self,
        bytes: &[u8],
        decode: fn(ComponentType, bool, &[u8]) -> T,
        out: &mut Vec<T>,
    ) {
        let csize = self.component.size();
        let rows = self.components / self.columns;
        for c in 0..self.columns {
            for r in 0..rows {
                let at = c * self.column_stride + r * csize;
                match bytes.get(at..at + csize) {
                    Some(b) => out.push(decode(self.component, self.normalized, b)),
                    // Unreachable when the caller checked the element's span.
                    None => out.push(decode(self.component, self.normalized, &[0; 4])),
                }
            }
        }
    }
}

fn decode_f64(c: ComponentType, normalized: bool, b: &[u8]) -> f64 {
    let b4 = |b: &[u8]| [b[0], b[1], b[2], b[3]];
    match (c, normalized) {
        (ComponentType::F32, _) => f32::from_le_bytes(b4(b)) as f64,
        (ComponentType::I8, false) => b[0] as i8 as f64,
        (ComponentType::I8, true) => (b[0] as i8 as f64 / 127.0).max(-1.0),
        (ComponentType::U8, false) => b[0] as f64,
        (ComponentType::U8, true) => b[0] as f64 / 255.0,
        (ComponentType::I16, false) => i16::from_le_bytes([b[0], b[1]]) as f64,
        (ComponentType::I16, true) => (i16::from_le_bytes([b[0], b[1]]) as f64 / 32767.0).max(-1.0),
        (ComponentType::U16, false) => u16::from_le_bytes([b[0], b[1]]) as f64,
        (ComponentType::U16, true) => u16::from_le_bytes([b[0], b[1]]) as f64 / 65535.0,
        (ComponentType::U32, false) => u32::from_le_bytes(b4(b)) as f64,
        // Not allowed by the spec; dequantized the obvious way.
        (ComponentType::U32, true) => u32::from_le_bytes(b4(b)) as f64 / u32::MAX as f64,
    }
}

/// Only called for U8/U16/U32 components (checked by the caller's layout check).
fn decode_u32(c: ComponentType, _normalized: bool, b: &[u8]) -> u32 {
    match c {
        ComponentType::U8 | ComponentType::I8 => b[0] as u32,
        ComponentType::U16 | ComponentType::I16 => u16::from_le_bytes([b[0], b[1]]) as u32,
        ComponentType::U32 | ComponentType::F32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

/// The bytes of buffer view `view` (checked against its buffer), for messages named `what`.
fn view_bytes<'a>(
    file: &'a GltfFile,
    view: usize,
    what: &str,
) -> Result<(&'a [u8], Option<usize>), String> {
    let v = file.root.buffer_views.get(view).ok_or_else(|| {
        format!(
            "{what}: bufferView {view} does not exist (the file has {})",
            file.root.buffer_views.len()
        )
    })?;
    let b = v.buffer.value();
    let (Some(buffer), Some(data)) = (file.root.buffers.get(b), file.buffers.get(b)) else {
        return Err(format!(
            "{what}: bufferView {view} refers to buffer {b}, which does not exist (the file has {})",
            file.root.buffers.len()
        ));
    };
    let offset = v.byte_offset.map_or(0, |o| o.0);
    let length = v.byte_length.0;
    let limit = buffer.byte_length.0.min(data.len() as u64);
    let end = offset
        .checked_add(length)
        .filter(|&e| e <= limit)
        .ok_or_else(|| {
            format!(
            "{what}: bufferView {view} (byteOffset {offset}, byteLength {length}) runs past the \
             end of buffer {b} ({limit} bytes)"
        )
        })?;
    // Both bounds are ≤ data.len(), so they fit in usize.
    let bytes = data
        .get(offset as usize..end as usize)
        .ok_or_else(|| format!("{what}: bufferView {view} is out of range"))?;
    Ok((bytes, v.byte_stride.map(|s| s.0)))
}

/// Checks that `count` elements of `size` bytes, `stride` apart, starting `offset` bytes into
/// a view of `view_len` bytes, fit in it (all arithmetic checked).
fn check_span(
    count: u64,
    size: u64,
    stride: u64,
    offset: u64,
    view_len: u64,
) -> Result<(), String> {
    if count == 0 {
        return Ok(());
    }
    let span = (count - 1)
        .checked_mul(stride)
        .and_then(|x| x.checked_add(size))
        .ok_or_else(|| format!("count {count} × byteStride {stride} overflows"))?;
    match offset.checked_add(span) {
        Some(end) if end <= view_len => Ok(()),
        _ => Err(format!(
            "{count} elements of {size} bytes (stride {stride}) from byteOffset {offset} need \
             {} bytes, but the bufferView has {view_len}",
            offset as u128 + span as u128
        )),
    }
}

fn read_generic<T: Copy + Default>(
    file: &GltfFile,
    index: usize,
    decode: fn(ComponentType, bool, &[u8]) -> T,
    check: impl Fn(&Layout) -> Result<(), String>,
) -> Result<(usize, usize, Vec<T>), LoadError> {
    let element = file.accessor_element(index);
    let err = |p: String| file.error(&element, p);
    let acc = file.root.accessors.get(index).ok_or_else(|| {
        err(format!(
            "does not exist (the file has {} accessors)",
            file.root.accessors.len()
        ))
    })?;
    let Checked::Valid(component) = acc.component_type else {
        let raw = super::json::path(&file.json, &["accessors"])
            .and_then(|a| a.get(index))
            .and_then(|a| a.get("componentType"))
            .map(super::json::short)
            .unwrap_or_default();
        return Err(err(format!("unknown componentType {raw}")));
    };
    let Checked::Valid(ty) = acc.type_ else {
        return Err(err("unknown type".into()));
    };
    let layout = Layout::new(component.0, ty, acc.normalized);
    check(&layout).map_err(&err)?;
    let count64 = acc.count.0;
    let comps = layout.components;
    let total64 = count64
        .checked_mul(comps as u64)
        .ok_or_else(|| err(format!("count {count64} overflows")))?;

    let mut values: Vec<T>;
    match acc.buffer_view {
        Some(view) => {
            let (bytes, stride) = view_bytes(file, view.value(), "data").map_err(&err)?;
            let size = layout.size;
            let stride = match stride {
                None => size,
                Some(s) if s >= size => s,
                Some(s) => {
                    return Err(err(format!(
                        "bufferView {} has byteStride {s}, less than the {size}-byte element",
                        view.value()
                    )))
                }
            };
            let offset = acc.byte_offset.map_or(0, |o| o.0);
            check_span(
                count64,
                size as u64,
                stride as u64,
                offset,
                bytes.len() as u64,
            )
            .map_err(|p| err(format!("bufferView {}: {p}", view.value())))?;
            // Backed by checked bytes: count ≤ bytes.len(), so these fit in usize.
            let count = count64 as usize;
            let offset = offset as usize;
            values = Vec::with_capacity(count * comps);
            for i in 0..count {
                let at = offset + i * stride;
                let e = bytes
                    .get(at..at + size)
                    .ok_or_else(|| err(format!("element {i} is out of range")))?;
                layout.decode(e, decode, &mut values);
            }
        }
        None => {
            // Without sparse this breaks the spec; read as zeros, as other loaders do.
            if total64 > MAX_UNBACKED_VALUES {
                return Err(err(format!(
                    "count {count64} without a bufferView would need {total64} values not backed \
                     by buffer data (limit {MAX_UNBACKED_VALUES})"
                )));
            }
            values = vec![T::default(); total64 as usize];
        }
    }
    let count = count64 as usize;

    if let Some(sparse) = &acc.sparse {
        let n = sparse.count.0;
        if n > count64 {
            return Err(err(format!(
                "sparse count {n} is larger than the accessor count {count64}"
            )));
        }
        let Checked::Valid(ict) = sparse.indices.component_type else {
            return Err(err("sparse indices have an unknown componentType".into()));
        };
        let ict = ict.0;
        let isize = ict.size();
        let (ibytes, _) =
            view_bytes(file, sparse.indices.buffer_view.value(), "sparse indices").map_err(&err)?;
        let ioff = sparse.indices.byte_offset.0;
        check_span(n, isize as u64, isize as u64, ioff, ibytes.len() as u64)
            .map_err(|p| err(format!("sparse indices: {p}")))?;
        let (vbytes, _) =
            view_bytes(file, sparse.values.buffer_view.value(), "sparse values").map_err(&err)?;
        let voff = sparse.values.byte_offset.0;
        let vsize = layout.size;
        check_span(n, vsize as u64, vsize as u64, voff, vbytes.len() as u64)
            .map_err(|p| err(format!("sparse values: {p}")))?;
        // n ≤ the bytes of a view, so it fits in usize; so do the offsets.
        let (ioff, voff) = (ioff as usize, voff as usize);
        let mut element = Vec::with_capacity(comps);
        for k in 0..n as usize {
            let ib = ibytes
                .get(ioff + k * isize..ioff + (k + 1) * isize)
                .ok_or_else(|| err(format!("sparse index {k} is out of range")))?;
            let target = decode_u32(ict, false, ib) as usize;
            if target >= count {
                return Err(err(format!(
                    "sparse index {k} is {target}, but the accessor count is {count}"
                )));
            }
            let vb = vbytes
                .get(voff + k * vsize..voff + (k + 1) * vsize)
                .ok_or_else(|| err(format!("sparse value {k} is out of range")))?;
            element.clear();
            layout.decode(vb, decode, &mut element);
            if let Some(dst) = values.get_mut(target * comps..(target + 1) * comps) {
                dst.copy_from_slice(&element);
            }
        }
    }
    Ok((count, comps, values))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::testutil::*;
    use serde_json::json;

    fn file_with(bin: &[u8], views: serde_json::Value, accessors: serde_json::Value) -> GltfFile {
        let j = json!({
            "asset": {"version": "2.0"},
            "buffers": [{"byteLength": bin.len(), "uri": data_uri(bin)}],
            "bufferViews": views,
            "accessors": accessors,
        });
        parse(&j).unwrap()
    }

    #[test]
    fn floats_with_stride_and_offsets() {
        // 3 VEC2 floats with stride 12 (4 bytes padding), view offset 4, accessor offset 4.
        let mut bin = vec![0xAAu8; 8];
        for i in 0..3 {
            bin.extend_from_slice(&(i as f32).to_le_bytes());
            bin.extend_from_slice(&(10.0 + i as f32).to_le_bytes());
            bin.extend_from_slice(&[0xEE; 4]);
        }
        let f = file_with(
            &bin,
            json!([{"buffer": 0, "byteOffset": 4, "byteLength": 40, "byteStride": 12}]),
            json!([{"bufferView": 0, "byteOffset": 4, "componentType": 5126, "count": 3, "type": "VEC2", "name": "uv"}]),
        );
        let a = read_accessor(&f, 0).unwrap();
        assert_eq!(a.count, 3);
        assert_eq!(a.components, 2);
        assert_eq!(a.values, vec![0.0, 10.0, 1.0, 11.0, 2.0, 12.0]);
        assert_eq!(a.get(2), Some(&[2.0, 12.0][..]));
        assert_eq!(a.get(3), None);
    }

    #[test]
    fn normalized_and_plain_integers() {
        let mut bin = vec![0u8, 128, 255, 127, 0x81, 0x80, 0, 0];
        for s in [i16::MIN, -32767, 0, 32767] {
            bin.extend_from_slice(&s.to_le_bytes());
        }
        let f = file_with(
            &bin,
            json!([{"buffer": 0, "byteLength": 8}, {"buffer": 0, "byteOffset": 8, "byteLength": 8}]),
            json!([
                {"bufferView": 0, "componentType": 5121, "count": 3, "type": "SCALAR", "normalized": true},
                {"bufferView": 0, "byteOffset": 3, "componentType": 5120, "count": 3, "type": "SCALAR", "normalized": true},
                {"bufferView": 1, "componentType": 5122, "count": 4, "type": "SCALAR", "normalized": true},
                {"bufferView": 1, "componentType": 5122, "count": 4, "type": "SCALAR"},
                {"bufferView": 1, "componentType": 5123, "count": 2, "type": "SCALAR", "normalized": true},
                {"bufferView": 0, "componentType": 5120, "count": 2, "type": "VEC3"}
            ]),
        );
        assert_eq!(
            read_accessor(&f, 0).unwrap().values,
            vec![0.0, 128.0 / 255.0, 1.0]
        );
        assert_eq!(read_accessor(&f, 1).unwrap().values, vec![1.0, -1.0, -1.0]);
        assert_eq!(
            read_accessor(&f, 2).unwrap().values,
            vec![-1.0, -1.0, 0.0, 1.0]
        );
        assert_eq!(
            read_accessor(&f, 3).unwrap().values,
            vec![-32768.0, -32767.0, 0.0, 32767.0]
        );
        assert_eq!(
            read_accessor(&f, 4).unwrap().values,
            vec![32768.0 / 65535.0, 32769.0 / 65535.0]
        );
        assert_eq!(
            read_accessor(&f, 5).unwrap().values,
            vec![0.0, -128.0, -1.0, 127.0, -127.0, -128.0]
        );
    }

    #[test]
    fn sparse_and_no_buffer_view() {
        let mut bin = Vec::new();
        bin.extend_from_slice(&[1u16, 3u16].map(u16::to_le_bytes).concat());
        for x in [5.0f32, 6.0, 7.0, 8.0] {
            bin.extend_from_slice(&x.to_le_bytes());
        }
        let base: Vec<u8> = (0..8).flat_map(|i| (i as f32).to_le_bytes()).collect();
        bin.extend_from_slice(&base);
        let sparse = json!({"count": 2,
            "indices": {"bufferView": 0, "componentType": 5123},
            "values": {"bufferView": 1}});
        let f = file_with(
            &bin,
            json!([{"buffer": 0, "byteLength": 4}, {"buffer": 0, "byteOffset": 4, "byteLength": 16},
                   {"buffer": 0, "byteOffset": 20, "byteLength": 32}]),
            json!([
                {"componentType": 5126, "count": 4, "type": "VEC2", "sparse": sparse},
                {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2", "sparse": sparse},
                {"componentType": 5126, "count": 1_000_000_000u64, "type": "VEC3"},
                {"componentType": 5126, "count": 3, "type": "SCALAR", "sparse":
                    {"count": 2, "indices": {"bufferView": 0, "componentType": 5123}, "values": {"bufferView": 1}}}
            ]),
        );
        assert_eq!(
            read_accessor(&f, 0).unwrap().values,
            vec![0.0, 0.0, 5.0, 6.0, 0.0, 0.0, 7.0, 8.0]
        );
        assert_eq!(
            read_accessor(&f, 1).unwrap().values,
            vec![0.0, 1.0, 5.0, 6.0, 4.0, 5.0, 7.0, 8.0]
        );
        let e = read_accessor(&f, 2).unwrap_err();
        assert_eq!(e.element, "accessor 2");
        assert!(e.problem.contains("not backed"), "{e}");
        let e = read_accessor(&f, 3).unwrap_err();
        assert!(e.problem.contains("sparse index 1 is 3"), "{e}");
    }

    #[test]
    fn out_of_range_accessors_are_errors() {
        let bin = vec![0u8; 36];
        let f = file_with(
            &bin,
            json!([{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 30, "byteLength": 10},
                   {"buffer": 0, "byteLength": 36, "byteStride": 8}, {"buffer": 3, "byteLength": 4}]),
            json!([
                {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "name": "positions"},
                {"bufferView": 0, "componentType": 5125, "count": 1_000_000_000u64, "type": "SCALAR", "name": "idx"},
                {"bufferView": 0, "byteOffset": 18446744073709551615u64, "componentType": 5126, "count": 1, "type": "VEC3"},
                {"bufferView": 0, "componentType": 5126, "count": 18446744073709551615u64, "type": "MAT4"},
                {"bufferView": 1, "componentType": 5126, "count": 1, "type": "SCALAR"},
                {"bufferView": 2, "componentType": 5126, "count": 1, "type": "VEC3"},
                {"bufferView": 3, "componentType": 5126, "count": 1, "type": "SCALAR"},
                {"bufferView": 9, "componentType": 5126, "count": 1, "type": "SCALAR"},
                {"bufferView": 0, "componentType": 5130, "count": 1, "type": "SCALAR"},
                {"bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC3", "byteOffset": 1,
                 "sparse": {"count": 5, "indices": {"bufferView": 0, "componentType": 5125}, "values": {"bufferView": 0}}}
            ]),
        );
        let e = read_accessor(&f, 0).unwrap_err();
        assert_eq!(e.element, "accessor 0 (\"positions\")");
        assert!(
            e.problem
                .contains("need 48 bytes, but the bufferView has 36"),
            "{e}"
        );
        let e = read_indices(&f, 1).unwrap_err();
        assert_eq!(e.element, "accessor 1 (\"idx\")");
        let e = read_accessor(&f, 2).unwrap_err();
        assert!(e.problem.contains("bufferView 0"), "{e}");
        let e = read_accessor(&f, 3).unwrap_err();
        assert!(e.problem.contains("overflows"), "{e}");
        let e = read_accessor(&f, 4).unwrap_err();
        assert!(e.problem.contains("runs past the end of buffer 0"), "{e}");
        let e = read_accessor(&f, 5).unwrap_err();
        assert!(e.problem.contains("byteStride 8"), "{e}");
        let e = read_accessor(&f, 6).unwrap_err();
        assert!(e.problem.contains("buffer 3, which does not exist"), "{e}");
        let e = read_accessor(&f, 7).unwrap_err();
        assert!(e.problem.contains("bufferView 9 does not exist"), "{e}");
        let e = read_accessor(&f, 8).unwrap_err();
        assert!(e.problem.contains("unknown componentType 5130"), "{e}");
        let e = read_accessor(&f, 9).unwrap_err();
        assert!(e.problem.contains("sparse count 5"), "{e}");
        let e = read_accessor(&f, 10).unwrap_err();
        assert!(
            e.problem
                .contains("does not exist (the file has 10 accessors)"),
            "{e}"
        );
        let e = read_indices(&f, 0).unwrap_err();
        assert!(e.problem.contains("SCALAR"), "{e}");
    }

    #[test]
    fn indices_and_matrix_padding() {
        let mut bin = vec![0u8, 1, 2, 255];
        bin.extend_from_slice(&[7u16, 65535].map(u16::to_le_bytes).concat());
        bin.extend_from_slice(&70000u32.to_le_bytes());
        // MAT2 of bytes: each 2-byte column padded to 4.
        bin.extend_from_slice(&[1, 2, 0, 0, 3, 4, 0, 0]);
        let f = file_with(
            &bin,
            json!([{"buffer": 0, "byteLength": 20}]),
            json!([
                {"bufferView": 0, "componentType": 5121, "count": 4, "type": "SCALAR"},
                {"bufferView": 0, "byteOffset": 4, "componentType": 5123, "count": 2, "type": "SCALAR"},
                {"bufferView": 0, "byteOffset": 8, "componentType": 5125, "count": 1, "type": "SCALAR"},
                {"bufferView": 0, "byteOffset": 12, "componentType": 5121, "count": 1, "type": "MAT2"},
                {"bufferView": 0, "componentType": 5126, "count": 1, "type": "SCALAR"}
            ]),
        );
        assert_eq!(read_indices(&f, 0).unwrap(), vec![0, 1, 2, 255]);
        assert_eq!(read_indices(&f, 1).unwrap(), vec![7, 65535]);
        assert_eq!(read_indices(&f, 2).unwrap(), vec![70000]);
        assert_eq!(
            read_accessor(&f, 3).unwrap().values,
            vec![1.0, 2.0, 3.0, 4.0]
        );
        let e = read_indices(&f, 4).unwrap_err();
        assert!(e.problem.contains("not FLOAT"), "{e}");
    }
}
