//! glTF file → [`Scene`]: hierarchy traversal, f64 world transforms, triangle expansion,
//! materials, local origin.

use std::collections::HashMap;
use std::path::Path;

use glam::{DMat4, DQuat, DVec3};
use gltf_json::mesh::{Mode, Semantic};
use gltf_json::validation::Checked;

use super::accessor::{read_accessor, read_indices};
use super::file::describe;
use super::{json, lights, GltfFile, Instance, LoadError, Scene};
use crate::geom::Aabb;

/// The most vertices, and triangles, all instances together may hold: instancing lets a
/// small file place one mesh many times, and each instance gets its own world-space copy.
/// 2^26 (67 M) is far beyond what a bake finishes in reasonable time, and bounds the
/// loader's memory to a few GB whatever the file says.
pub const MAX_SCENE_VERTICES: usize = 1 << 26;
pub const MAX_SCENE_TRIANGLES: usize = 1 << 26;

/// The most bytes the instances' ancestor-name lists ([`Instance::node_path`]) may take: a
/// deep chain of nodes that each place a mesh makes them grow with depth × instances.
pub const MAX_NODE_PATH_BYTES: usize = 1 << 27;

/// Loads a `.gltf` / `.glb` file into a [`Scene`].
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    load_file(GltfFile::open(path)?)
}

/// Builds the [`Scene`] of an already parsed file: the default scene (`scene`, else scene 0,
/// else every parentless node), traversed depth-first in child order.
pub fn load_file(file: GltfFile) -> Result<Scene, LoadError> {
    let mut warnings = Vec::new();
    let parents = parents(&file)?;
    check_cycles(&file, &parents)?;
    let roots = scene_roots(&file, &parents)?;
    let placed = traverse(&file, &roots, &mut warnings)?;

    let mut geometry: HashMap<(usize, usize), Option<Geometry>> = HashMap::new();
    let mut materials: HashMap<usize, (DVec3, bool)> = HashMap::new();
    let mut instances = Vec::new();
    let mut world_bounds = Aabb::EMPTY;
    // Bytes of each placed node's ancestor-name list; parents come first in `placed`.
    let mut path_bytes = vec![0usize; file.root.nodes.len()];
    for &(i, _) in &placed {
        let own =
            std::mem::size_of::<String>() + file.root.nodes[i].name.as_ref().map_or(0, String::len);
        let above = parents[i].map_or(0, |p| path_bytes[p]);
        path_bytes[i] = above.saturating_add(own);
    }
    // First pass: every primitive's geometry (bounded by the file's size) and the totals the
    // instances will hold, checked before any per-instance copy is made.
    let (mut total_vertices, mut total_triangles, mut total_path) = (0usize, 0usize, 0usize);
    for &(node_index, _) in &placed {
        let Some(mesh_index) = file
            .root
            .nodes
            .get(node_index)
            .and_then(|n| n.mesh)
            .map(|m| m.value())
        else {
            continue;
        };
        let mesh = file.root.meshes.get(mesh_index).ok_or_else(|| {
            file.error(
                file.node_element(node_index),
                format!(
                    "mesh {mesh_index} does not exist (the file has {} meshes)",
                    file.root.meshes.len()
                ),
            )
        })?;
        for p in 0..mesh.primitives.len() {
            if let std::collections::hash_map::Entry::Vacant(slot) = geometry.entry((mesh_index, p))
            {
                slot.insert(primitive_geometry(&file, mesh_index, p, &mut warnings)?);
            }
            let Some(Some(g)) = geometry.get(&(mesh_index, p)) else {
                continue;
            };
            total_vertices = total_vertices.saturating_add(g.local.len());
            total_triangles = total_triangles.saturating_add(g.triangles.len());
            total_path = total_path.saturating_add(path_bytes[node_index]);
            let too_many = |what: &str, n: usize, limit: usize| {
                file.error(
                    file.node_element(node_index),
                    format!(
                        "placing {} makes the scene's instances hold more than {limit} {what} \
                         ({n} so far): epsbake refuses scenes that large",
                        file.primitive_element(mesh_index, p)
                    ),
                )
            };
            if total_vertices > MAX_SCENE_VERTICES {
                return Err(too_many("vertices", total_vertices, MAX_SCENE_VERTICES));
            }
            if total_triangles > MAX_SCENE_TRIANGLES {
                return Err(too_many("triangles", total_triangles, MAX_SCENE_TRIANGLES));
            }
            if total_path > MAX_NODE_PATH_BYTES {
                return Err(file.error(
                    file.node_element(node_index),
                    format!(
                        "the node hierarchy is too deep for its number of instances: the \
                         ancestor names of all instances would take more than \
                         {MAX_NODE_PATH_BYTES} bytes"
                    ),
                ));
            }
        }
    }

    for &(node_index, world) in &placed {
        let Some(node) = file.root.nodes.get(node_index) else {
            continue;
        };
        let Some(mesh_ref) = node.mesh else {
            continue;
        };
        let mesh_index = mesh_ref.value();
        let Some(mesh) = file.root.meshes.get(mesh_index) else {
            continue;
        };
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let Some(Some(g)) = geometry.get(&(mesh_index, p)) else {
                continue;
            };
            let mut positions = Vec::with_capacity(g.local.len());
            for (v, &local) in g.local.iter().enumerate() {
                let w = world.transform_point3(local);
                if !w.is_finite() {
                    return Err(file.error(
                        file.node_element(node_index),
                        format!(
                            "vertex {v} of {} (POSITION of {}) is not finite in world space: {w}",
                            file.accessor_element(g.position_accessor),
                            file.primitive_element(mesh_index, p)
                        ),
                    ));
                }
                world_bounds.extend(w);
                positions.push(w);
            }
            let material = primitive.material.map(|m| m.value());
            let (emission, double_sided) = match material {
                None => (DVec3::ZERO, false),
                Some(m) => match materials.get(&m) {
                    Some(&info) => info,
                    None => {
                        let info = material_info(&file, m, mesh_index, p)?;
                        materials.insert(m, info);
                        info
                    }
                },
            };
            instances.push(Instance {
                node: node_index,
                node_name: node.name.clone().unwrap_or_default(),
                node_path: node_path(&file, &parents, node_index),
                mesh: mesh_index,
                mesh_name: mesh.name.clone().unwrap_or_default(),
                primitive: p,
                world,
                positions,
                triangles: g.triangles.clone(),
                material,
                emission,
                double_sided,
                skinned: node.skin.is_some(),
                morphed: primitive.targets.as_ref().is_some_and(|t| !t.is_empty()),
            });
        }
    }

    let origin = if world_bounds.is_empty() {
        DVec3::ZERO
    } else {
        world_bounds.center()
    };
    let mut bounds = Aabb::EMPTY;
    for instance in &mut instances {
        for p in &mut instance.positions {
            *p -= origin;
            bounds.extend(*p);
        }
    }
    if instances.is_empty() {
        warnings.push("the scene has no triangle geometry".to_string());
    }
    let lights = lights::collect_lights(&file, &placed, origin, &mut warnings)?;
    Ok(Scene {
        file,
        origin,
        instances,
        lights,
        bounds,
        warnings,
    })
}

/// Each node's parent; two parents (or a child listed twice) and missing children are errors.
fn parents(file: &GltfFile) -> Result<Vec<Option<usize>>, LoadError> {
    let n = file.root.nodes.len();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for (i, node) in file.root.nodes.iter().enumerate() {
        for c in node.children.iter().flatten() {
            let c = c.value();
            let Some(slot) = parent.get_mut(c) else {
                return Err(file.error(
                    file.node_element(i),
                    format!("child {c} does not exist (the file has {n} nodes)"),
                ));
            };
            match *slot {
                Some(p) if p == i => {
                    return Err(file.error(
                        file.node_element(c),
                        format!(
                            "is listed twice among the children of {}",
                            file.node_element(i)
                        ),
                    ))
                }
                Some(p) => {
                    return Err(file.error(
                        file.node_element(c),
                        format!(
                            "has two parents: {} and {}",
                            file.node_element(p),
                            file.node_element(i)
                        ),
                    ))
                }
                None => *slot = Some(i),
            }
        }
    }
    Ok(parent)
}

/// With at most one parent per node, a cycle is a parent chain that comes back to itself.
fn check_cycles(file: &GltfFile, parents: &[Option<usize>]) -> Result<(), LoadError> {
    const NEW: u8 = 0;
    const ON_CHAIN: u8 = 1;
    const DONE: u8 = 2;
    let mut state = vec![NEW; parents.len()];
    let mut chain = Vec::new();
    for start in 0..parents.len() {
        chain.clear();
        let mut cur = start;
        loop {
            match state.get(cur).copied() {
                Some(NEW) => {}
                Some(ON_CHAIN) => {
                    let from = chain.iter().position(|&c| c == cur).unwrap_or(0);
                    let mut names: Vec<String> = chain[from..]
                        .iter()
                        .take(8)
                        .map(|&c| file.node_element(c))
                        .collect();
                    if chain.len() - from > 8 {
                        names.push("…".into());
                    }
                    names.push(file.node_element(cur));
                    return Err(file.error(
                        file.node_element(cur),
                        format!(
                            "is its own ancestor: the node hierarchy has a cycle (each a child \
                             of the next): {}",
                            names.join(" → ")
                        ),
                    ));
                }
                _ => break,
            }
            state[cur] = ON_CHAIN;
            chain.push(cur);
            match parents.get(cur).copied().flatten() {
                Some(p) => cur = p,
                None => break,
            }
        }
        for &c in &chain {
            state[c] = DONE;
        }
    }
    Ok(())
}

/// The root nodes of the default scene.
fn scene_roots(file: &GltfFile, parents: &[Option<usize>]) -> Result<Vec<usize>, LoadError> {
    let n = file.root.nodes.len();
    let scenes = &file.root.scenes;
    let scene = match file.root.scene {
        Some(s) => {
            let s = s.value();
            if s >= scenes.len() {
                return Err(file.error(
                    describe("scene", s, None),
                    format!(
                        "is the default scene (`scene`) but does not exist (the file has {} scenes)",
                        scenes.len()
                    ),
                ));
            }
            Some(s)
        }
        None if !scenes.is_empty() => Some(0),
        None => None,
    };
    let Some(s) = scene else {
        return Ok((0..n).filter(|&i| parents[i].is_none()).collect());
    };
    let element = file.scene_element(s);
    let mut seen = vec![false; n];
    let mut roots = Vec::new();
    for r in scenes.get(s).map(|s| s.nodes.as_slice()).unwrap_or(&[]) {
        let i = r.value();
        if i >= n {
            return Err(file.error(
                element,
                format!("node {i} does not exist (the file has {n} nodes)"),
            ));
        }
        if let Some(p) = parents[i] {
            return Err(file.error(
                file.node_element(i),
                format!(
                    "is a root node of {element} but also a child of {}",
                    file.node_element(p)
                ),
            ));
        }
        if std::mem::replace(&mut seen[i], true) {
            return Err(file.error(
                file.node_element(i),
                format!("is listed twice in {element}"),
            ));
        }
        roots.push(i);
    }
    Ok(roots)
}

/// Depth-first pre-order (children in listed order) with an explicit stack: each visited
/// node with its f64 world matrix.
fn traverse(
    file: &GltfFile,
    roots: &[usize],
    warnings: &mut Vec<String>,
) -> Result<Vec<(usize, DMat4)>, LoadError> {
    let nodes = &file.root.nodes;
    let mut visited = vec![false; nodes.len()];
    let mut out = Vec::new();
    let mut stack: Vec<(usize, DMat4)> =
        roots.iter().rev().map(|&r| (r, DMat4::IDENTITY)).collect();
    while let Some((i, parent)) = stack.pop() {
        let (Some(node), Some(seen)) = (nodes.get(i), visited.get_mut(i)) else {
            return Err(file.error(describe("node", i, None), "does not exist"));
        };
        if std::mem::replace(seen, true) {
            return Err(file.error(
                file.node_element(i),
                "is reached twice in the node hierarchy",
            ));
        }
        let world = parent * local_matrix(file, i, warnings)?;
        if !world.is_finite() {
            return Err(file.error(
                file.node_element(i),
                "its world transform is not finite (overflow in the composed transforms)",
            ));
        }
        out.push((i, world));
        for c in node.children.iter().flatten().rev() {
            stack.push((c.value(), world));
        }
    }
    Ok(out)
}

/// The node's local transform in f64: its `matrix`, else translation × rotation × scale.
fn local_matrix(file: &GltfFile, i: usize, warnings: &mut Vec<String>) -> Result<DMat4, LoadError> {
    let Some(node) = file.root.nodes.get(i) else {
        return Ok(DMat4::IDENTITY);
    };
    let m = if let Some(m) = node.matrix {
        DMat4::from_cols_array(&m.map(f64::from))
    } else {
        let t = node
            .translation
            .map_or(DVec3::ZERO, |t| DVec3::from_array(t.map(f64::from)));
        let s = node
            .scale
            .map_or(DVec3::ONE, |s| DVec3::from_array(s.map(f64::from)));
        let r = match node.rotation {
            None => DQuat::IDENTITY,
            Some(q) => {
                let q = DQuat::from_array(q.0.map(f64::from));
                let len = q.length();
                if !(len.is_finite() && len > 1e-6) {
                    return Err(file.error(
                        file.node_element(i),
                        format!("rotation {:?} is not a unit quaternion", q.to_array()),
                    ));
                }
                if (len - 1.0).abs() > 1e-3 {
                    warnings.push(format!(
                        "{}: rotation has length {len}, not 1; normalized",
                        file.node_element(i)
                    ));
                }
                q / len
            }
        };
        DMat4::from_scale_rotation_translation(s, r, t)
    };
    if !m.is_finite() {
        return Err(file.error(
            file.node_element(i),
            "its transform is not finite (a value overflows f32)",
        ));
    }
    Ok(m)
}

/// Names from the scene root down to and including `node`.
fn node_path(file: &GltfFile, parents: &[Option<usize>], node: usize) -> Vec<String> {
    let mut path = Vec::new();
    let mut cur = Some(node);
    // Parent chains are acyclic (checked); the bound is a second guard.
    while let Some(i) = cur {
        if path.len() > parents.len() {
            break;
        }
        let name = file.root.nodes.get(i).and_then(|n| n.name.clone());
        path.push(name.unwrap_or_default());
        cur = parents.get(i).copied().flatten();
    }
    path.reverse();
    path
}

/// A primitive's vertices in its mesh's local space and its triangle list.
struct Geometry {
    position_accessor: usize,
    local: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
}

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Points => "POINTS",
        Mode::Lines => "LINES",
        Mode::LineLoop => "LINE_LOOP",
        Mode::LineStrip => "LINE_STRIP",
        Mode::Triangles => "TRIANGLES",
        Mode::TriangleStrip => "TRIANGLE_STRIP",
        Mode::TriangleFan => "TRIANGLE_FAN",
    }
}

/// `None` for primitives that are not drawn as triangles (skipped with a warning).
fn primitive_geometry(
    file: &GltfFile,
    mesh: usize,
    p: usize,
    warnings: &mut Vec<String>,
) -> Result<Option<Geometry>, LoadError> {
    let element = file.primitive_element(mesh, p);
    let Some(primitive) = file.root.meshes.get(mesh).and_then(|m| m.primitives.get(p)) else {
        return Ok(None);
    };
    let Checked::Valid(mode) = primitive.mode else {
        let raw = json::path(&file.json, &["meshes"])
            .and_then(|m| m.get(mesh))
            .and_then(|m| m.get("primitives"))
            .and_then(|ps| ps.get(p))
            .and_then(|p| p.get("mode"))
            .map(json::short)
            .unwrap_or_default();
        return Err(file.error(element, format!("unknown mode {raw}")));
    };
    if matches!(
        mode,
        Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip
    ) {
        warnings.push(format!(
            "{element}: {} primitive skipped (no surface to bake)",
            mode_name(mode)
        ));
        return Ok(None);
    }
    let position_accessor = primitive
        .attributes
        .get(&Checked::Valid(Semantic::Positions))
        .ok_or_else(|| file.error(&element, "has no POSITION attribute"))?
        .value();
    let draco = json::path(&file.json, &["meshes"])
        .and_then(|m| m.get(mesh))
        .and_then(|m| m.get("primitives"))
        .and_then(|ps| ps.get(p))
        .and_then(|p| json::path(p, &["extensions", "KHR_draco_mesh_compression"]))
        .is_some();
    let unbacked = file
        .root
        .accessors
        .get(position_accessor)
        .is_some_and(|a| a.buffer_view.is_none() && a.sparse.is_none());
    if draco && unbacked {
        return Err(file.error(
            &element,
            "is Draco-compressed (KHR_draco_mesh_compression) without uncompressed fallback \
             data: decompress the file first (e.g. `gltf-transform copy in.glb out.glb`)",
        ));
    }
    let data = read_accessor(file, position_accessor)?;
    let acc_element = || file.accessor_element(position_accessor);
    if data.components != 3 {
        return Err(file.error(
            acc_element(),
            format!(
                "is the POSITION of {element} but has {} components, not 3 (VEC3)",
                data.components
            ),
        ));
    }
    let count = data.count;
    check_attribute_counts(file, mesh, p, position_accessor, count)?;
    if count as u64 > u32::MAX as u64 + 1 {
        return Err(file.error(
            acc_element(),
            format!("{count} vertices is more than 32-bit indices can address"),
        ));
    }
    let mut local = Vec::with_capacity(count);
    for (v, xyz) in data.values.chunks_exact(3).enumerate() {
        let p = DVec3::new(xyz[0], xyz[1], xyz[2]);
        if !p.is_finite() {
            return Err(file.error(
                acc_element(),
                format!(
                    "vertex {v} is not finite: ({}, {}, {}) (POSITION of {element})",
                    xyz[0], xyz[1], xyz[2]
                ),
            ));
        }
        local.push(p);
    }
    let triangles = match primitive.indices {
        Some(ix) => {
            let ix = ix.value();
            let indices = read_indices(file, ix)?;
            if let Some((k, &bad)) = indices
                .iter()
                .enumerate()
                .find(|&(_, &i)| i as usize >= count)
            {
                return Err(file.error(
                    file.accessor_element(ix),
                    format!(
                        "index {k} is {bad}, but the POSITION {} has only {count} vertices \
                         (indices of {element})",
                        acc_element()
                    ),
                ));
            }
            expand(mode, indices.len(), |k| indices[k], &element, warnings)
        }
        None => expand(mode, count, |k| k as u32, &element, warnings),
    };
    Ok(Some(Geometry {
        position_accessor,
        local,
        triangles,
    }))
}

/// Every vertex attribute and morph-target attribute of a primitive has as many elements as
/// its POSITION (the glTF spec requires it; the writer interpolates them all per vertex).
fn check_attribute_counts(
    file: &GltfFile,
    mesh: usize,
    p: usize,
    position_accessor: usize,
    count: usize,
) -> Result<(), LoadError> {
    let Some(raw) = json::path(&file.json, &["meshes"])
        .and_then(|m| m.get(mesh))
        .and_then(|m| m.get("primitives"))
        .and_then(|ps| ps.get(p))
    else {
        return Ok(());
    };
    let element = file.primitive_element(mesh, p);
    let mut sets: Vec<(String, &serde_json::Value)> = Vec::new();
    if let Some(a) = json::field(raw, "attributes") {
        sets.push((String::new(), a));
    }
    if let Some(targets) = json::field(raw, "targets").and_then(|t| t.as_array()) {
        for (t, target) in targets.iter().enumerate() {
            sets.push((format!("morph target {t} "), target));
        }
    }
    for (prefix, set) in sets {
        let Some(map) = set.as_object() else {
            continue;
        };
        for (name, v) in map {
            let Some(a) = v.as_u64().and_then(|a| usize::try_from(a).ok()) else {
                continue;
            };
            let Some(acc) = file.root.accessors.get(a) else {
                return Err(file.error(
                    &element,
                    format!(
                        "{prefix}attribute {name}: accessor {a} does not exist (the file has {})",
                        file.root.accessors.len()
                    ),
                ));
            };
            // The writer renormalizes interpolated normals and tangents.
            let want = match name.as_str() {
                "NORMAL" => Some((gltf_json::accessor::Type::Vec3, "VEC3")),
                "TANGENT" if prefix.is_empty() => Some((gltf_json::accessor::Type::Vec4, "VEC4")),
                "TANGENT" => Some((gltf_json::accessor::Type::Vec3, "VEC3")),
                _ => None,
            };
            if let Some((ty, ty_name)) = want {
                if acc.type_ != Checked::Valid(ty) {
                    return Err(file.error(
                        file.accessor_element(a),
                        format!("is the {prefix}{name} of {element} but is not {ty_name}"),
                    ));
                }
            }
            if acc.count.0 != count as u64 {
                return Err(file.error(
                    file.accessor_element(a),
                    format!(
                        "is the {prefix}{name} of {element} with {} elements, but its POSITION \
                         {} has {count} (all attributes of a primitive have one element per \
                         vertex)",
                        acc.count.0,
                        file.accessor_element(position_accessor)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Triangle lists from `n` indices `idx(0..n)` drawn with `mode`: strips alternate winding per
/// the glTF spec (`{v_i, v_i+1+i%2, v_i+2-i%2}`), fans are `{v_i+1, v_i+2, v_0}`; strip and fan
/// triangles with a repeated index (degenerate joins) are dropped.
fn expand(
    mode: Mode,
    n: usize,
    idx: impl Fn(usize) -> u32,
    element: &str,
    warnings: &mut Vec<String>,
) -> Vec<[u32; 3]> {
    let degenerate = |t: &[u32; 3]| t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
    match mode {
        Mode::Triangles => {
            if !n.is_multiple_of(3) {
                warnings.push(format!(
                    "{element}: {n} vertices/indices is not a multiple of 3; the last {} are ignored",
                    n % 3
                ));
            }
            (0..n / 3)
                .map(|t| [idx(3 * t), idx(3 * t + 1), idx(3 * t + 2)])
                .collect()
        }
        Mode::TriangleStrip => (0..n.saturating_sub(2))
            .map(|i| {
                if i % 2 == 0 {
                    [idx(i), idx(i + 1), idx(i + 2)]
                } else {
                    [idx(i), idx(i + 2), idx(i + 1)]
                }
            })
            .filter(|t| !degenerate(t))
            .collect(),
        Mode::TriangleFan => (0..n.saturating_sub(2))
            .map(|i| [idx(i + 1), idx(i + 2), idx(0)])
            .filter(|t| !degenerate(t))
            .collect(),
        _ => Vec::new(),
    }
}

/// Emission (`emissiveFactor` × `KHR_materials_emissive_strength`) and `doubleSided`.
fn material_info(
    file: &GltfFile,
    m: usize,
    mesh: usize,
    p: usize,
) -> Result<(DVec3, bool), LoadError> {
    let Some(material) = file.root.materials.get(m) else {
        return Err(file.error(
            file.primitive_element(mesh, p),
            format!(
                "material {m} does not exist (the file has {} materials)",
                file.root.materials.len()
            ),
        ));
    };
    let err = |problem: String| file.error(file.material_element(m), problem);
    let raw = json::path(&file.json, &["materials"])
        .and_then(|a| a.get(m))
        .unwrap_or(&serde_json::Value::Null);
    let factor = json::vec3(raw, "emissiveFactor", DVec3::ZERO).map_err(err)?;
    if factor.min_element() < 0.0 {
        return Err(err(format!("emissiveFactor {factor} is negative")));
    }
    let strength = match json::path(raw, &["extensions", "KHR_materials_emissive_strength"]) {
        Some(ext) => json::number(ext, "emissiveStrength", 1.0)
            .map_err(|p| err(format!("KHR_materials_emissive_strength: {p}")))?,
        None => 1.0,
    };
    if strength < 0.0 {
        return Err(err(format!("emissiveStrength {strength} is negative")));
    }
    Ok((factor * strength, material.double_sided))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::testutil::*;
    use serde_json::{json, Value};

    const TRI: [f32; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

    /// One mesh (one primitive per entry of `prims`) over `positions`, placed by `nodes`.
    fn scene_json(bin: &mut Bin, prims: Value, nodes: Value) -> Value {
        bin.gltf(json!({
            "scenes": [{"nodes": [0]}],
            "nodes": nodes,
            "meshes": [{"name": "m", "primitives": prims}],
        }))
    }

    fn approx(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-9
    }

    #[test]
    fn strips_and_fans_expand_to_lists() {
        let mut bin = Bin::default();
        let pos = bin.f32s(
            &[0., 0., 0., 0., 1., 0., 1., 0., 0., 1., 1., 0., 2., 0., 0.],
            "VEC3",
        );
        let strip = bin.u16s(&[0, 1, 2, 2, 3, 4]);
        let seven = bin.u16s(&[0, 1, 2, 2, 3, 4, 4]);
        let j = scene_json(
            &mut bin,
            json!([
                {"attributes": {"POSITION": pos}, "mode": 5},
                {"attributes": {"POSITION": pos}, "mode": 6},
                {"attributes": {"POSITION": pos}, "mode": 5, "indices": strip},
                {"attributes": {"POSITION": pos}, "indices": seven},
                {"attributes": {"POSITION": pos}, "mode": 1},
                {"attributes": {"POSITION": pos}, "mode": 0}
            ]),
            json!([{"mesh": 0}]),
        );
        let s = load_json(&j).unwrap();
        assert_eq!(s.instances.len(), 4);
        let t: Vec<_> = s.instances.iter().map(|i| i.triangles.clone()).collect();
        assert_eq!(t[0], vec![[0, 1, 2], [1, 3, 2], [2, 3, 4]]);
        assert_eq!(t[1], vec![[1, 2, 0], [2, 3, 0], [3, 4, 0]]);
        assert_eq!(t[2], vec![[0, 1, 2], [2, 4, 3]]);
        assert_eq!(t[3], vec![[0, 1, 2], [2, 3, 4]]);
        // A planar zigzag strip keeps one winding.
        let p = &s.instances[0].positions;
        for tri in &t[0] {
            let [a, b, c] = tri.map(|i| p[i as usize]);
            assert!((b - a).cross(c - a).z < 0.0, "{tri:?}");
        }
        assert_eq!(s.warnings.len(), 3, "{:?}", s.warnings);
        assert!(s.warnings[0].contains("not a multiple of 3"));
        assert!(s.warnings[1].contains("mesh 0 (\"m\") primitive 4: LINES primitive skipped"));
        assert!(s.warnings[2].contains("POINTS"));
    }

    #[test]
    fn trs_matrix_and_hierarchy_compose_in_f64() {
        let mut bin = Bin::default();
        let pos = bin.f32s(&TRI, "VEC3");
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let trs = DMat4::from_scale_rotation_translation(
            DVec3::splat(2.0),
            DQuat::from_array([0.0, 0.0, h as f64, h as f64]).normalize(),
            DVec3::new(1.0, 2.0, 3.0),
        );
        let matrix: Vec<f32> = trs.to_cols_array().iter().map(|&x| x as f32).collect();
        let j = bin.gltf(json!({
            "scene": 0,
            "scenes": [{"nodes": [0, 1, 2]}],
            "nodes": [
                {"name": "trs", "mesh": 0, "translation": [1, 2, 3], "rotation": [0, 0, h, h], "scale": [2, 2, 2]},
                {"name": "mat", "mesh": 0, "matrix": matrix},
                {"name": "parent", "translation": [10, 0, 0], "children": [3]},
                {"name": "child", "mesh": 0, "scale": [1, 1, 3]}
            ],
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}],
        }));
        let s = load_json(&j).unwrap();
        assert_eq!(s.instances.len(), 3);
        let [a, b, c] = [&s.instances[0], &s.instances[1], &s.instances[2]];
        assert!(a.world.abs_diff_eq(trs, 1e-6));
        assert!(a.world.abs_diff_eq(b.world, 1e-6));
        assert!(approx(a.positions[0] + s.origin, DVec3::new(1.0, 4.0, 3.0)));
        assert!((b.positions[0] + s.origin - DVec3::new(1.0, 4.0, 3.0)).length() < 1e-5);
        assert_eq!(c.node, 3);
        assert_eq!(c.node_name, "child");
        assert_eq!(c.node_path, vec!["parent".to_string(), "child".to_string()]);
        assert!(approx(
            c.positions[2] + s.origin,
            DVec3::new(10.0, 0.0, 3.0)
        ));
        assert!(approx(
            c.positions[0] + s.origin,
            DVec3::new(11.0, 0.0, 0.0)
        ));
        // Origin at the centre of the world bounds, bounds relative to it.
        assert!(approx(s.bounds.min, -s.bounds.max));
        let mut world = Aabb::EMPTY;
        for i in &s.instances {
            for p in &i.positions {
                world.extend(*p + s.origin);
            }
        }
        assert!(approx(s.origin, world.center()));
        assert_eq!(a.mesh_name, "");
        assert!(!a.double_sided);
        assert_eq!(a.emission, DVec3::ZERO);
    }

    #[test]
    fn far_offsets_keep_precision() {
        let mut bin = Bin::default();
        let pos = bin.f32s(&[0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.001, 0.0], "VEC3");
        let j = scene_json(
            &mut bin,
            json!([{"attributes": {"POSITION": pos}}]),
            json!([{"mesh": 0, "translation": [1.0e7, 0, 0]}]),
        );
        let s = load_json(&j).unwrap();
        let p = &s.instances[0].positions;
        assert!((p[1].x - p[0].x - 0.001f32 as f64).abs() < 1e-8);
        assert!((s.origin.x - 1.0e7 - 0.0005f32 as f64).abs() < 1e-6);
    }

    #[test]
    fn default_scene_selection_and_flags() {
        let mut bin = Bin::default();
        let pos = bin.f32s(&TRI, "VEC3");
        let base = json!({
            "nodes": [{"mesh": 0, "children": [1]}, {"mesh": 0, "skin": 0}, {"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}, "material": 0,
                "targets": [{"POSITION": pos}]}]}],
            "materials": [{"name": "glow", "emissiveFactor": [1, 0.5, 0], "doubleSided": true,
                "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}}],
            "skins": [{"joints": [2]}],
        });
        // No scenes: every parentless node, in node order.
        let s = load_json(&bin.gltf(base.clone())).unwrap();
        assert_eq!(
            s.instances.iter().map(|i| i.node).collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
        let i = &s.instances[1];
        assert!(i.skinned && i.morphed && i.double_sided);
        assert!(!s.instances[0].skinned);
        assert_eq!(i.emission, DVec3::new(4.0, 2.0, 0.0));
        assert_eq!(i.material, Some(0));
        // `scene` picks the scene.
        let mut j = base.clone();
        j["scenes"] = json!([{"nodes": [0]}, {"nodes": [2]}]);
        j["scene"] = json!(1);
        let s = load_json(&bin.gltf(j.clone())).unwrap();
        assert_eq!(
            s.instances.iter().map(|i| i.node).collect::<Vec<_>>(),
            vec![2]
        );
        j["scene"] = json!(7);
        let e = load_json(&bin.gltf(j.clone())).unwrap_err();
        assert_eq!(e.element, "scene 7");
        j["scene"] = json!(0);
        j["scenes"] = json!([{"nodes": [1]}]);
        let e = load_json(&bin.gltf(j.clone())).unwrap_err();
        assert!(e.problem.contains("also a child of node 0"), "{e}");
        j["materials"][0]["emissiveFactor"] = json!([1, -1, 0]);
        j["scenes"] = json!([{"nodes": [0]}]);
        let e = load_json(&bin.gltf(j.clone())).unwrap_err();
        assert_eq!(e.element, "material 0 (\"glow\")");
    }

    #[test]
    fn bad_geometry_is_an_error_naming_the_element() {
        let mut bin = Bin::default();
        let nan = bin.f32s(&[0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 1.0, 1.0, 1.0], "VEC3");
        bin.accessors[nan]["name"] = json!("bad");
        let pos = bin.f32s(&TRI, "VEC3");
        let idx = bin.u16s(&[0, 1, 3]);
        let v = bin.view(&[0; 12]);
        let huge = bin.accessor(
            json!({"bufferView": v, "componentType": 5125, "count": 1_000_000_000u64, "type": "SCALAR", "name": "huge"}),
        );
        let uv = bin.f32s(&[0.0; 6], "VEC2");
        let cases = [
            (
                json!({"attributes": {"POSITION": nan}}),
                "accessor 0 (\"bad\")",
                "vertex 1 is not finite",
            ),
            (
                json!({"attributes": {"NORMAL": pos}}),
                "mesh 0 (\"m\") primitive 0",
                "has no POSITION",
            ),
            (
                json!({"attributes": {"POSITION": pos}, "indices": idx}),
                "accessor 2",
                "index 2 is 3",
            ),
            (
                json!({"attributes": {"POSITION": pos}, "indices": huge}),
                "accessor 3 (\"huge\")",
                "1000000000",
            ),
            (
                json!({"attributes": {"POSITION": uv}}),
                "accessor 4",
                "not 3",
            ),
            (
                json!({"attributes": {"POSITION": pos}, "mode": 9}),
                "mesh 0 (\"m\") primitive 0",
                "unknown mode 9",
            ),
            (
                json!({"attributes": {"POSITION": pos}, "material": 3}),
                "mesh 0 (\"m\") primitive 0",
                "material 3",
            ),
        ];
        for (prim, element, problem) in cases {
            let j = scene_json(&mut bin, json!([prim]), json!([{"mesh": 0}]));
            let e = load_json(&j).unwrap_err();
            assert_eq!(e.element, element, "{e}");
            assert!(e.problem.contains(problem), "{e}");
            assert!(e.to_string().starts_with("test.gltf: "), "{e}");
        }
        let j = scene_json(
            &mut bin,
            json!([{"attributes": {"POSITION": pos}}]),
            json!([{"mesh": 4}]),
        );
        assert_eq!(load_json(&j).unwrap_err().element, "node 0");
        let j = scene_json(
            &mut bin,
            json!([{"attributes": {"POSITION": pos}}]),
            json!([{"mesh": 0, "rotation": [0, 0, 0, 0]}]),
        );
        assert!(load_json(&j)
            .unwrap_err()
            .problem
            .contains("unit quaternion"));
        let j = scene_json(
            &mut bin,
            json!([{"attributes": {"POSITION": pos}}]),
            json!([{"mesh": 0, "scale": [1e39, 1, 1]}]),
        );
        assert!(load_json(&j).unwrap_err().problem.contains("not finite"));
    }

    #[test]
    fn quantized_strided_positions_and_draco_without_fallback() {
        let mut bin = Bin::default();
        // SHORT normalized VEC3 with byteStride 8 (2 bytes padding per vertex).
        let mut bytes = Vec::new();
        for v in [[0i16, 0, 0], [32767, 0, 0], [0, -32767, 0]] {
            for c in v {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
            bytes.extend_from_slice(&[0xFF, 0xFF]);
        }
        let view = bin.view(&bytes);
        bin.views[view]["byteStride"] = json!(8);
        let pos = bin.accessor(
            json!({"bufferView": view, "componentType": 5122, "normalized": true,
            "count": 3, "type": "VEC3"}),
        );
        let unbacked = bin.accessor(json!({"componentType": 5126, "count": 3, "type": "VEC3"}));
        let mut j = scene_json(
            &mut bin,
            json!([{"attributes": {"POSITION": pos}}]),
            json!([{"mesh": 0}]),
        );
        j["extensionsRequired"] = json!(["KHR_mesh_quantization"]);
        let s = load_json(&j).unwrap();
        let p: Vec<DVec3> = s.instances[0]
            .positions
            .iter()
            .map(|&p| p + s.origin)
            .collect();
        assert_eq!(p, vec![DVec3::ZERO, DVec3::X, DVec3::NEG_Y]);
        j["meshes"][0]["primitives"][0] = json!({"attributes": {"POSITION": unbacked},
            "extensions": {"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}}});
        let e = load_json(&j).unwrap_err();
        assert_eq!(e.element, "mesh 0 (\"m\") primitive 0");
        assert!(e.problem.contains("Draco"), "{e}");
    }

    #[test]
    fn hierarchy_errors() {
        let mut bin = Bin::default();
        let pos = bin.f32s(&TRI, "VEC3");
        let prims = json!([{"attributes": {"POSITION": pos}}]);
        let cycle =
            json!([{"name": "a", "children": [1]}, {"name": "b", "children": [0], "mesh": 0}]);
        let e = load_json(&scene_json(&mut bin, prims.clone(), cycle)).unwrap_err();
        assert_eq!(e.element, "node 0 (\"a\")");
        assert!(e.problem.contains("cycle"), "{e}");
        assert!(e.problem.contains("node 1 (\"b\")"), "{e}");
        let selfloop = json!([{"children": [0]}]);
        let e = load_json(&scene_json(&mut bin, prims.clone(), selfloop)).unwrap_err();
        assert!(e.problem.contains("cycle"), "{e}");
        let two = json!([{"children": [1, 2]}, {"children": [2]}, {"name": "x"}]);
        let e = load_json(&scene_json(&mut bin, prims.clone(), two)).unwrap_err();
        assert_eq!(e.element, "node 2 (\"x\")");
        assert!(e.problem.contains("two parents: node 0 and node 1"), "{e}");
        let twice = json!([{"children": [1, 1]}, {}]);
        let e = load_json(&scene_json(&mut bin, prims.clone(), twice)).unwrap_err();
        assert!(e.problem.contains("listed twice"), "{e}");
        let missing = json!([{"children": [5]}]);
        let e = load_json(&scene_json(&mut bin, prims.clone(), missing)).unwrap_err();
        assert!(e.problem.contains("child 5 does not exist"), "{e}");
    }

    #[test]
    fn absurd_depth_does_not_overflow_the_stack() {
        let mut bin = Bin::default();
        let pos = bin.f32s(&TRI, "VEC3");
        let n = 200_000;
        let mut nodes: Vec<Value> = (1..n)
            .map(|i| json!({"children": [i], "translation": [1, 0, 0]}))
            .collect();
        nodes.push(json!({"mesh": 0, "name": "leaf"}));
        let j = scene_json(
            &mut bin,
            json!([{"attributes": {"POSITION": pos}}]),
            Value::Array(nodes),
        );
        let s = load_json(&j).unwrap();
        let i = &s.instances[0];
        assert_eq!(i.node_path.len(), n);
        assert_eq!(i.node_path.last().map(String::as_str), Some("leaf"));
        assert!(approx(
            i.world.w_axis.truncate(),
            DVec3::new((n - 1) as f64, 0.0, 0.0)
        ));
    }

    fn scene_file(rel: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/scenes")
            .join(rel)
    }

    fn triangles(s: &Scene) -> usize {
        s.instances.iter().map(|i| i.triangles.len()).sum()
    }

    #[test]
    fn real_files_load() {
        let s = load(&scene_file("Box-legacy/Box.gltf")).unwrap();
        assert_eq!(triangles(&s), 12);
        assert_eq!(s.instances[0].positions.len(), 24);
        assert_eq!(s.instances[0].node_path.len(), 2);
        let s = load(&scene_file("2CylinderEngine/2CylinderEngine.glb")).unwrap();
        assert!(s.file.is_glb);
        assert_eq!(triangles(&s), 121_496);
        let s = load(&scene_file("polyhaven-dandelion_01/dandelion_01.gltf")).unwrap();
        assert_eq!(triangles(&s), 54_764);
        let s = load(&scene_file("blenderio-04_lights/04_lights.glb")).unwrap();
        assert_eq!(s.lights.len(), 7);
        assert_eq!(triangles(&s), 2);
        for i in s.instances.iter().chain(&[]) {
            for t in &i.triangles {
                assert!(t.iter().all(|&v| (v as usize) < i.positions.len()));
            }
        }
    }

    fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
        match v {
            Value::Object(o) => {
                for (k, x) in o {
                    if k != "uri" {
                        pointers(x, format!("{at}/{k}"), out);
                    }
                }
            }
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    pointers(x, format!("{at}/{i}"), out);
                }
            }
            _ => {}
        }
        out.push(at);
    }

    /// Random structural and byte-level damage to real files: every outcome is a Result.
    #[test]
    fn mutated_files_never_panic() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let values = [
            json!(0),
            json!(1),
            json!(-1),
            json!(2),
            json!(3),
            json!(5),
            json!(6),
            json!(255),
            json!(5120),
            json!(5121),
            json!(5122),
            json!(5123),
            json!(5125),
            json!(5126),
            json!(65535),
            json!(1_000_000_000u64),
            json!(4294967295u64),
            json!(u64::MAX),
            json!(1e39),
            json!(-1e39),
            json!(0.5),
            json!(1.6),
            json!("VEC2"),
            json!("MAT3"),
            json!("spot"),
            json!("x"),
            json!(null),
            json!([]),
            json!([0]),
            json!([0, 0, 0, 0]),
            json!({}),
            json!(true),
        ];
        for rel in [
            "Box-legacy/Box.gltf",
            "blenderio-04_lights/04_lights.glb",
            "BoxTextured/BoxTextured.glb",
        ] {
            let path = scene_file(rel);
            let f = GltfFile::open(&path).unwrap();
            let bin = if f.is_glb {
                f.buffers.first().cloned()
            } else {
                None
            };
            let mut ptrs = Vec::new();
            pointers(&f.json, String::new(), &mut ptrs);
            for _ in 0..400 {
                let mut j = f.json.clone();
                for _ in 0..1 + next() % 3 {
                    let p = &ptrs[(next() % ptrs.len() as u64) as usize];
                    if let Some(slot) = j.pointer_mut(p) {
                        *slot = values[(next() % values.len() as u64) as usize].clone();
                    }
                }
                let text = j.to_string();
                let bytes = match &bin {
                    Some(b) => glb(&text, Some(b)),
                    None => text.into_bytes(),
                };
                let _ = GltfFile::from_slice(&path, &bytes).and_then(load_file);
            }
            let raw = std::fs::read(&path).unwrap();
            for _ in 0..300 {
                let mut b = raw.clone();
                for _ in 0..1 + next() % 4 {
                    let i = (next() % b.len() as u64) as usize;
                    b[i] = next() as u8;
                }
                if next() % 4 == 0 {
                    b.truncate((next() % b.len() as u64) as usize);
                }
                let _ = GltfFile::from_slice(&path, &b).and_then(load_file);
            }
        }
    }
}
