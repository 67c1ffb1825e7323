//! Refinement of penumbrae: inside a soft shadow the exact value varies non-linearly, so
//! output triangles are split until linear interpolation is within `--tolerance` of it.
//!
//! One level: for every triangle made by the previous level (all at the start) whose values
//! may vary, the exact value is evaluated at its edge midpoints and its centroid; an edge is
//! marked when its midpoint is off the interpolation of its ends by more than the tolerance,
//! and all three when the centroid is. Edges are identified by their endpoints' positions
//! (bit patterns), so the neighbour across an edge — even one holding duplicated vertices
//! where a hard shadow jumps — sees the same mark and splits at the bit-identical midpoint:
//! the output stays crack-free, with no T-junctions; the value at that midpoint is each
//! side's own where the sides hold their own vertices (a crease, a hard shadow's jump, a
//! contact or intersection line: sides told apart by their region), and
//! points on a triangle's boundary are evaluated just inside it ([`inset`]). Each triangle
//! is re-triangulated by its number of marked edges (1: two triangles, 2: three, 3: four).
//! Levels repeat up to a depth, and edges shorter than 2ε or a thousandth of the scene
//! diagonal × tolerance / 0.01 are never split. A triangle longer than 1% of the diagonal is probed whatever its corners say,
//! and split outright while an occluder shorter than it meets its shaft to an emitter (a
//! shadow could hide between its probes).
//! Evaluations of a level run in parallel; their order, and so the output, is fixed.

use std::collections::HashMap;

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use super::soft::{Shaft, SoftShader};
use crate::baked::VertexRecipe;
use crate::reference::subdivide::eval;
use crate::reference::ReceiverPoint;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    /// Largest interpolation error accepted (`--tolerance`).
    pub tolerance: f64,
    /// Edges shorter than this are not split (scene units).
    pub min_edge: f64,
    /// Triangles whose corner values agree within `tolerance / 8` and whose longest edge is
    /// shorter than this are taken as uniform and not probed; longer ones are probed, and
    /// split while a shorter occluder is in their shaft (scene units).
    pub probe_size: f64,
    pub max_depth: u32,
    /// Points on a triangle's boundary (its corners, its edges' midpoints) are evaluated
    /// this far inside it (scene units; see [`inset`]).
    pub inset: f64,
    /// Stop refining an instance once it has this many triangles.
    pub max_triangles: usize,
}

impl RefineOptions {
    pub const DEFAULT_TOLERANCE: f64 = 0.01;
    pub const MAX_DEPTH: u32 = 10;
    /// Shortest edge split at the default tolerance, as a fraction of the scene diagonal (and
    /// at least 2ε), in proportion to the tolerance: where penumbrae close to nothing
    /// (creases whose two faces share vertices but see the light differently; contact lines
    /// have their own edge and vertices, see [`ReceivingSide`])
    /// the value jumps at any scale, so interpolation misses it by more than any tolerance in
    /// a strip along the jump as wide as the shortest edges; the error it leaves is in
    /// proportion to that width, so the width follows the tolerance (at a fixed floor, a
    /// closed room's box edges cost the same 50,000 triangles at every tolerance).
    pub const MIN_EDGE_REL: f64 = 1e-3;
    /// `probe_size` as a fraction of the scene diagonal.
    pub const PROBE_REL: f64 = 0.01;
    /// `inset` as a fraction of ε: far below any feature the bake resolves, far above the
    /// shadow-ray offset.
    pub const INSET_EPS: f64 = 0.01;

    pub fn new(tolerance: f64, eps: f64, scene_diagonal: f64) -> RefineOptions {
        RefineOptions {
            tolerance,
            min_edge: (2.0 * eps)
                .max(Self::MIN_EDGE_REL * (tolerance / Self::DEFAULT_TOLERANCE) * scene_diagonal),
            probe_size: Self::PROBE_REL * scene_diagonal,
            inset: Self::INSET_EPS * eps,
            max_depth: Self::MAX_DEPTH,
            max_triangles: 4_000_000,
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct RefineStats {
    /// Exact evaluations at probe points (midpoints and centroids).
    pub evaluations: u64,
    /// Edges split.
    pub edges_split: u64,
    /// Triangles added by refinement.
    pub triangles_added: u64,
    /// Deepest level that split anything.
    pub depth: u32,
}

impl std::ops::AddAssign for RefineStats {
    fn add_assign(&mut self, o: RefineStats) {
        self.evaluations += o.evaluations;
        self.edges_split += o.edges_split;
        self.triangles_added += o.triangles_added;
        self.depth = self.depth.max(o.depth);
    }
}

/// An instance's output mesh as the analytic bake builds it, per vertex and light its value
/// and its (occluded, unoccluded) irradiance, per triangle its receiving side.
pub struct RefineMesh<'a> {
    pub positions: &'a [DVec3],
    pub recipes: &'a mut Vec<VertexRecipe>,
    pub triangles: &'a mut Vec<[u32; 3]>,
    pub faces: &'a mut Vec<ReceivingSide>,
    pub values: &'a mut Vec<Vec<f32>>,
    pub irradiance: &'a mut Vec<Vec<(f64, f64)>>,
}

/// `p`, a point on the boundary of a triangle, moved `step` toward `inner` (a point inside
/// it: its centroid), at most halfway. The value interpolated across a triangle must be the
/// limit of its interior's, and exactly on an edge it need not be: a point on a crease sees
/// past the neighbour face lying in its plane (that face is at depth 0 from it and hides
/// nothing), so the top edge of a box's side, seen from inside (a two-sided face picks the
/// side that sees more), is fully lit while the whole face below it is dark; that jump of
/// no width was chased down to the shortest edges all along the crease.
pub fn inset(p: DVec3, inner: DVec3, step: f64) -> DVec3 {
    let d = inner - p;
    let len = d.length();
    if !(len > 0.0) {
        return p;
    }
    p + d * (step / len).min(0.5)
}

type PosKey = [u64; 3];
type EdgeKey = (PosKey, PosKey);

fn pos_key(p: DVec3) -> PosKey {
    p.to_array().map(f64::to_bits)
}

/// Per soft light: (value, unoccluded irradiance).
type SoftValues = Vec<(f32, f64)>;

/// The side a triangle receives light on: the receiving point's normal, whether it is
/// oriented, and its region: where an intersection or contact line runs through a face
/// (a box resting on it), the value jumps across the line, so the triangles on its two
/// sides are in different regions and an edge on the line takes each side's own midpoint
/// value (with one side's value, the other was refined along the line down to its
/// shortest edges).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceivingSide {
    pub normal: DVec3,
    pub oriented: bool,
    pub region: u32,
}

/// A receiving side (normal bits, oriented, region): the exact value at a point depends on
/// it.
type SideKey = ([u64; 3], bool, u32);

fn side_key(side: ReceivingSide) -> SideKey {
    (pos_key(side.normal), side.oriented, side.region)
}

/// Per edge (by its ends' positions): whether it splits, and where the midpoint values of
/// each receiving side evaluated on it are in a list of values. Most edges have one side,
/// kept inline; sides are numbered as first seen.
#[derive(Default)]
struct Edges {
    state: HashMap<EdgeKey, EdgeState>,
    more: HashMap<(EdgeKey, u32), u32>,
    sides: HashMap<SideKey, u32>,
}

struct EdgeState {
    split: bool,
    side: u32,
    at: u32,
}

impl Edges {
    fn side(&mut self, face: ReceivingSide) -> u32 {
        let next = self.sides.len() as u32;
        *self.sides.entry(side_key(face)).or_insert(next)
    }

    fn find(&self, key: &EdgeKey, side: u32) -> Option<u32> {
        match self.state.get(key) {
            Some(e) if e.side == side => Some(e.at),
            Some(_) => self.more.get(&(*key, side)).copied(),
            None => None,
        }
    }

    fn store(&mut self, key: EdgeKey, side: u32, at: u32) {
        match self.state.entry(key) {
            std::collections::hash_map::Entry::Vacant(v) => {
                v.insert(EdgeState {
                    split: false,
                    side,
                    at,
                });
            }
            std::collections::hash_map::Entry::Occupied(_) => {
                self.more.insert((key, side), at);
            }
        }
    }

    /// Marks an edge that has values to split.
    fn mark(&mut self, key: &EdgeKey) {
        if let Some(e) = self.state.get_mut(key) {
            e.split = true;
        }
    }

    fn splits(&self, key: &EdgeKey) -> bool {
        self.state.get(key).is_some_and(|e| e.split)
    }
}

/// An edge by its two vertex ids (low, high): the triangles holding these same vertices
/// interpolate the same values along it.
type IdEdge = (u32, u32);

fn id_edge(a: u32, b: u32) -> IdEdge {
    (a.min(b), a.max(b))
}

/// The midpoint of two recipes of the same original triangle, sources in order of first
/// appearance (`a` first): callers pass the ends in a canonical order so that both sides of
/// an edge build the same recipe.
fn mid_recipe(a: &VertexRecipe, b: &VertexRecipe) -> VertexRecipe {
    let mut src: Vec<(u32, f64)> = Vec::with_capacity(6);
    for r in [a, b] {
        for k in 0..3 {
            let w = r.weight[k] * 0.5;
            if w == 0.0 {
                continue;
            }
            match src.iter_mut().find(|(s, _)| *s == r.src[k]) {
                Some(e) => e.1 += w,
                None => src.push((r.src[k], w)),
            }
        }
    }
    if src.len() > 3 {
        // Not one original triangle (never made by the analytic bake): keep the three
        // heaviest, renormalized, so that the point stays near the midpoint.
        src.sort_by(|x, y| y.1.total_cmp(&x.1));
        src.truncate(3);
        let total: f64 = src.iter().map(|s| s.1).sum();
        src.iter_mut().for_each(|s| s.1 /= total);
    }
    let first = src.first().map_or(a.src[0], |s| s.0);
    let mut r = VertexRecipe {
        src: [first; 3],
        weight: [0.0; 3],
    };
    for (k, (s, w)) in src.into_iter().enumerate() {
        r.src[k] = s;
        r.weight[k] = w;
    }
    r
}

/// Refines `mesh` for the soft lights `soft_lights` (indices into the lights). Returns the
/// statistics; the mesh grows in place (existing vertices and their order are kept).
pub fn refine(
    mesh: RefineMesh,
    shader: &SoftShader,
    soft_lights: &[usize],
    opts: &RefineOptions,
) -> RefineStats {
    let mut stats = RefineStats::default();
    if soft_lights.is_empty() || mesh.triangles.is_empty() {
        return stats;
    }
    let positions = mesh.positions;
    let mut pos: Vec<DVec3> = mesh.recipes.iter().map(|r| eval(positions, r)).collect();
    let evaluate = |p: DVec3, side: ReceivingSide| -> SoftValues {
        let point = ReceiverPoint {
            position: p,
            normal: side.normal,
            oriented: side.oriented,
        };
        soft_lights
            .iter()
            .map(|&l| {
                let (irr, away) = shader.irradiance(&point, l);
                (irr.visibility(away) as f32, irr.unoccluded)
            })
            .collect()
    };
    let tol = opts.tolerance as f32;
    // Whether an edge splits, by its ends' positions: the triangles on both sides split it
    // at the same point (crack-free) even where they hold their own copies of its vertices.
    let mut edges = Edges::default();
    // The exact values at an edge's midpoint, per pair of vertex ids: triangles that hold
    // their own copies of the ends (duplicated at a crease, or where a hard shadow jumps)
    // interpolate their own values, so each gets the midpoint's value on its own receiving
    // side (a crease's two faces see the light differently; the value of the first would
    // be off for the second all along the crease, which was then split down to its
    // shortest edges). Evaluations are shared by position and side; `id_values` and
    // `edges` index `evaluated` (one value per soft light, flat).
    let ns = soft_lights.len();
    let mut evaluated: Vec<(f32, f64)> = Vec::new();
    let mut id_values: HashMap<IdEdge, u32> = HashMap::new();
    let mut mids: HashMap<(u32, u32), u32> = HashMap::new();
    let mut active: Vec<usize> = (0..mesh.triangles.len()).collect();
    // Centroid values carried to the middle triangle of a four-way split, whose centroid is
    // its parent's (the same point up to rounding): by triangle index.
    let mut carried: HashMap<usize, SoftValues> = HashMap::new();

    for depth in 1..=opts.max_depth {
        if active.is_empty() || mesh.triangles.len() >= opts.max_triangles {
            break;
        }
        // 1. Probe points of the active triangles that may vary.
        enum Probe {
            Edge { key: EdgeKey, side: u32 },
            Centroid { t: usize },
        }
        let mut probes: Vec<(Probe, DVec3, ReceivingSide)> = Vec::new();
        let mut forced: Vec<usize> = Vec::new();
        let mut known: Vec<(usize, SoftValues)> = Vec::new();
        // The edges (by vertex ids) probed at this level: their ends, position key and side.
        // Per edge: its ends and where its values are, in `evaluated` (Ok) or to come from a
        // probe of this level (Err).
        let mut id_probes: Vec<(u32, u32, Result<u32, u32>)> = Vec::new();
        let mut pending: std::collections::HashSet<IdEdge> = Default::default();
        let mut pending_side: HashMap<(EdgeKey, u32), u32> = HashMap::new();
        for &t in &active {
            let tri = mesh.triangles[t];
            let p = tri.map(|v| pos[v as usize]);
            let longest = (0..3)
                .map(|k| (p[(k + 1) % 3] - p[k]).length())
                .fold(0.0, f64::max);
            if longest < opts.min_edge {
                continue;
            }
            let face = mesh.faces[t];
            let side = edges.side(face);
            let centroid = (p[0] + p[1] + p[2]) / 3.0;
            // Large: probes could miss a whole shadow inside it, cast by something smaller
            // than it between it and an emitter: split while there is one; leave it when
            // nothing can come between. (The shadow of a larger caster reaches past its
            // edges, where the probes look: in a closed room of big walls nothing is forced.)
            let shaft = if longest >= opts.probe_size {
                soft_lights
                    .iter()
                    .map(|&l| shader.shaft(&p, l, longest))
                    .max()
                    .unwrap_or(Shaft::Clear)
            } else {
                Shaft::LargeCasters
            };
            match shaft {
                Shaft::Clear => continue,
                Shaft::SmallCaster => forced.push(t),
                // Small triangles whose corners agree are uniform; large ones are probed.
                Shaft::LargeCasters if longest < opts.probe_size => {
                    let uniform = (0..soft_lights.len()).all(|s| {
                        let v = tri.map(|c| mesh.values[c as usize][soft_lights[s]]);
                        let (lo, hi) = (v[0].min(v[1]).min(v[2]), v[0].max(v[1]).max(v[2]));
                        hi - lo <= tol / 8.0
                    });
                    if uniform {
                        continue;
                    }
                }
                Shaft::LargeCasters => {}
            }
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                // Never split, so its midpoint's value would never be used.
                if (p[(k + 1) % 3] - p[k]).length() < opts.min_edge {
                    continue;
                }
                let ids = id_edge(a, b);
                if id_values.contains_key(&ids) || !pending.insert(ids) {
                    continue;
                }
                let (ka, kb) = (pos_key(pos[a as usize]), pos_key(pos[b as usize]));
                let key = if ka <= kb { (ka, kb) } else { (kb, ka) };
                if let Some(at) = edges.find(&key, side) {
                    id_probes.push((a, b, Ok(at)));
                    continue;
                }
                if let Some(&i) = pending_side.get(&(key, side)) {
                    id_probes.push((a, b, Err(i)));
                    continue;
                }
                pending_side.insert((key, side), probes.len() as u32);
                id_probes.push((a, b, Err(probes.len() as u32)));
                let (lo, hi) = if ka <= kb { (a, b) } else { (b, a) };
                let r = mid_recipe(&mesh.recipes[lo as usize], &mesh.recipes[hi as usize]);
                let at = inset(eval(positions, &r), centroid, opts.inset);
                probes.push((Probe::Edge { key, side }, at, face));
            }
            match carried.remove(&t) {
                Some(vals) => known.push((t, vals)),
                None => probes.push((Probe::Centroid { t }, centroid, face)),
            }
        }
        carried.clear();
        if probes.is_empty() && known.is_empty() && id_probes.is_empty() {
            break;
        }
        // 2. Exact values there, in parallel, in a fixed order.
        let results: Vec<SoftValues> = probes
            .par_iter()
            .map(|(_, p, face)| evaluate(*p, *face))
            .collect();
        stats.evaluations += results.len() as u64;
        // 3. Marks.
        let len_ok = |a: u32, b: u32| (pos[a as usize] - pos[b as usize]).length() >= opts.min_edge;
        let centroid_off = |t: usize, vals: &SoftValues| {
            let tri = mesh.triangles[t];
            (0..soft_lights.len()).any(|s| {
                let l = soft_lights[s];
                let mean = tri.iter().map(|&c| mesh.values[c as usize][l]).sum::<f32>() / 3.0;
                (vals[s].0 - mean).abs() > tol
            })
        };
        let mut centroids: HashMap<usize, SoftValues> = HashMap::new();
        for (t, vals) in known {
            if centroid_off(t, &vals) {
                forced.push(t);
            }
            centroids.insert(t, vals);
        }
        // Per probe, where its values went in `evaluated` (edge probes).
        let mut stored = vec![u32::MAX; probes.len()];
        for (i, ((probe, _, _), vals)) in probes.into_iter().zip(results).enumerate() {
            match probe {
                Probe::Edge { key, side } => {
                    stored[i] = (evaluated.len() / ns) as u32;
                    edges.store(key, side, stored[i]);
                    evaluated.extend_from_slice(&vals);
                }
                Probe::Centroid { t } => {
                    if centroid_off(t, &vals) {
                        forced.push(t);
                    }
                    centroids.insert(t, vals);
                }
            }
        }
        let edge_key = |a: u32, b: u32, pos: &[DVec3]| {
            let (ka, kb) = (pos_key(pos[a as usize]), pos_key(pos[b as usize]));
            if ka <= kb {
                (ka, kb)
            } else {
                (kb, ka)
            }
        };
        for (a, b, at) in id_probes {
            let at = at.unwrap_or_else(|i| stored[i as usize]);
            let vals = &evaluated[at as usize * ns..][..ns];
            let off = (0..soft_lights.len()).any(|s| {
                let l = soft_lights[s];
                let lerp = 0.5 * (mesh.values[a as usize][l] + mesh.values[b as usize][l]);
                (vals[s].0 - lerp).abs() > tol
            });
            if off && len_ok(a, b) {
                edges.mark(&edge_key(a, b, &pos));
            }
            id_values.insert(id_edge(a, b), at);
        }
        for t in forced {
            let tri = mesh.triangles[t];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                if len_ok(a, b) {
                    edges.mark(&edge_key(a, b, &pos));
                }
            }
        }
        // 4. Split every triangle with marked edges (not only the active ones: a neighbour
        // of a marked edge splits too).
        let n_before = mesh.triangles.len();
        let marks: Vec<[bool; 3]> = mesh
            .triangles
            .iter()
            .map(|tri| {
                std::array::from_fn(|k| edges.splits(&edge_key(tri[k], tri[(k + 1) % 3], &pos)))
            })
            .collect();
        // A triangle that never probed an edge split from the other side (it was skipped
        // as uniform, or holds its own copies of the ends): its side's midpoint value, in
        // parallel, in triangle order.
        let mut missing: Vec<(IdEdge, DVec3, ReceivingSide)> = Vec::new();
        let mut seen: std::collections::HashSet<IdEdge> = Default::default();
        for (t, marked) in marks.iter().enumerate() {
            let tri = mesh.triangles[t];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let ids = id_edge(a, b);
                if !marked[k] || id_values.contains_key(&ids) || !seen.insert(ids) {
                    continue;
                }
                let key = edge_key(a, b, &pos);
                let face = mesh.faces[t];
                let side = edges.sides.get(&side_key(face));
                if let Some(at) = side.and_then(|&s| edges.find(&key, s)) {
                    id_values.insert(ids, at);
                    continue;
                }
                let (pa, pb) = (pos_key(pos[a as usize]), pos_key(pos[b as usize]));
                let (lo, hi) = if pa <= pb { (a, b) } else { (b, a) };
                let r = mid_recipe(&mesh.recipes[lo as usize], &mesh.recipes[hi as usize]);
                let centroid = tri.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / 3.0;
                missing.push((ids, inset(eval(positions, &r), centroid, opts.inset), face));
            }
        }
        let found: Vec<SoftValues> = missing
            .par_iter()
            .map(|(_, p, face)| evaluate(*p, *face))
            .collect();
        stats.evaluations += found.len() as u64;
        for ((ids, _, _), vals) in missing.into_iter().zip(found) {
            id_values.insert(ids, (evaluated.len() / ns) as u32);
            evaluated.extend_from_slice(&vals);
        }
        let mut next_active = Vec::new();
        let mut replaced: Vec<Option<Vec<[u32; 3]>>> = vec![None; n_before];
        for (t, slot) in replaced.iter_mut().enumerate() {
            let tri = mesh.triangles[t];
            let marked = marks[t];
            let count = marked.iter().filter(|&&m| m).count();
            if count == 0 {
                continue;
            }
            // Midpoint vertex of edge k.
            let mut m = [u32::MAX; 3];
            for k in 0..3 {
                if !marked[k] {
                    continue;
                }
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let vkey = (a.min(b), a.max(b));
                m[k] = match mids.get(&vkey) {
                    Some(&v) => v,
                    None => {
                        let (pa, pb) = (pos_key(pos[a as usize]), pos_key(pos[b as usize]));
                        let (lo, hi) = if pa <= pb { (a, b) } else { (b, a) };
                        let r = mid_recipe(&mesh.recipes[lo as usize], &mesh.recipes[hi as usize]);
                        let soft = &evaluated[id_values[&vkey] as usize * ns..][..ns];
                        let (ua, ub) = (a as usize, b as usize);
                        let mut vals = mesh.values[ua].clone();
                        let mut irrs: Vec<(f64, f64)> = mesh.irradiance[ua]
                            .iter()
                            .zip(&mesh.irradiance[ub])
                            .map(|(x, y)| (0.5 * (x.0 + y.0), 0.5 * (x.1 + y.1)))
                            .collect();
                        for (s, &l) in soft_lights.iter().enumerate() {
                            let (v, unocc) = soft[s];
                            vals[l] = v;
                            irrs[l] = (unocc * v as f64, unocc);
                        }
                        let id = mesh.recipes.len() as u32;
                        pos.push(eval(positions, &r));
                        mesh.recipes.push(r);
                        mesh.values.push(vals);
                        mesh.irradiance.push(irrs);
                        mids.insert(vkey, id);
                        stats.edges_split += 1;
                        id
                    }
                };
            }
            let [a, b, c] = tri;
            let new: Vec<[u32; 3]> = match marked {
                [true, true, true] => vec![
                    [a, m[0], m[2]],
                    [m[0], b, m[1]],
                    [m[2], m[1], c],
                    [m[0], m[1], m[2]],
                ],
                [true, false, false] => vec![[a, m[0], c], [m[0], b, c]],
                [false, true, false] => vec![[b, m[1], a], [m[1], c, a]],
                [false, false, true] => vec![[c, m[2], b], [m[2], a, b]],
                // Two marked edges around corner `x` (edges x→y and w→x marked, with
                // midpoints mxy, mwx): the corner's triangle, and the rest as two.
                _ => {
                    let k = (0..3)
                        .find(|&k| marked[k] && marked[(k + 2) % 3])
                        .unwrap_or(0);
                    let (x, y, w) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
                    let (mxy, mwx) = (m[k], m[(k + 2) % 3]);
                    vec![[x, mxy, mwx], [mxy, y, w], [mxy, w, mwx]]
                }
            };
            *slot = Some(new);
        }
        let mut split_any = false;
        for (t, new) in replaced.into_iter().enumerate() {
            let Some(new) = new else { continue };
            split_any = true;
            let face = mesh.faces[t];
            let four_way = new.len() == 4;
            let mut it = new.into_iter();
            if let Some(first) = it.next() {
                mesh.triangles[t] = first;
                next_active.push(t);
            }
            for (k, tri) in it.enumerate() {
                // The fourth of a four-way split is the middle one.
                if four_way && k == 2 {
                    if let Some(vals) = centroids.remove(&t) {
                        carried.insert(mesh.triangles.len(), vals);
                    }
                }
                next_active.push(mesh.triangles.len());
                mesh.triangles.push(tri);
                mesh.faces.push(face);
            }
        }
        if !split_any {
            break;
        }
        stats.depth = depth;
        stats.triangles_added += (mesh.triangles.len() - n_before) as u64;
        next_active.sort_unstable();
        active = next_active;
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Refines `receiver` (triangles, two-sided) under a 0.5 × 0.4 light just below the
    /// ceiling of [`closed_room`] holding `inside`; the triangle count after.
    fn refine_in_room(receiver: &[[DVec3; 3]], inside: &[[DVec3; 3]], tolerance: f64) -> usize {
        let normal = |t: &[DVec3; 3]| (t[1] - t[0]).cross(t[2] - t[0]).normalize();
        let sided: Vec<([DVec3; 3], (DVec3, bool))> =
            receiver.iter().map(|t| (*t, (normal(t), false))).collect();
        refine_sides(&sided, inside, tolerance).len()
    }

    /// [`refine_in_room`] of triangles with their receiving sides (each with its own
    /// vertices, shaded as the bake shades them: a little inside their triangle); per output
    /// triangle, its input triangle and its corners' values.
    fn refine_sides(
        receiver: &[([DVec3; 3], (DVec3, bool))],
        inside: &[[DVec3; 3]],
        tolerance: f64,
    ) -> Vec<(usize, [f32; 3])> {
        use crate::geom::{EpsilonSpec, Tolerance};
        use crate::scene::testutil::closed_room;
        let occluders = closed_room(inside);
        let bvh = crate::accel::Bvh::build(&occluders);
        let tol = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 12f64.sqrt());
        let light = crate::scene::testutil::downward_area_light(
            crate::scene::LightKind::Rect {
                width: 0.5,
                height: 0.4,
            },
            DVec3::new(0.0, 1.98, 0.0),
        );
        let shader = SoftShader::new(std::slice::from_ref(&light), &occluders, &bvh, &tol);
        let positions: Vec<DVec3> = receiver.iter().flat_map(|(t, _)| *t).collect();
        let mut recipes: Vec<VertexRecipe> = (0..positions.len() as u32)
            .map(VertexRecipe::original)
            .collect();
        let mut triangles: Vec<[u32; 3]> = (0..receiver.len() as u32)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect();
        let mut faces: Vec<ReceivingSide> = receiver
            .iter()
            .map(|r| ReceivingSide {
                normal: r.1 .0,
                oriented: r.1 .1,
                region: 0,
            })
            .collect();
        let mut values: Vec<Vec<f32>> = Vec::new();
        let mut irradiance: Vec<Vec<(f64, f64)>> = Vec::new();
        let opts = RefineOptions::new(tolerance, tol.eps, tol.scene_diagonal);
        for (v, &position) in positions.iter().enumerate() {
            let (t, (normal, oriented)) = receiver[v / 3];
            let centroid = (t[0] + t[1] + t[2]) / 3.0;
            let point = ReceiverPoint {
                position: inset(position, centroid, opts.inset),
                normal,
                oriented,
            };
            let (irr, away) = shader.irradiance(&point, 0);
            let value = irr.visibility(away);
            values.push(vec![value as f32]);
            irradiance.push(vec![(irr.unoccluded * value, irr.unoccluded)]);
        }
        let mesh = RefineMesh {
            positions: &positions,
            recipes: &mut recipes,
            triangles: &mut triangles,
            faces: &mut faces,
            values: &mut values,
            irradiance: &mut irradiance,
        };
        refine(mesh, &shader, &[0], &opts);
        // Every vertex made by refinement comes from the corners of one input triangle.
        let input = |v: u32| recipes[v as usize].src[0] as usize / 3;
        triangles
            .iter()
            .map(|t| (input(t[0]), t.map(|v| values[v as usize][0])))
            .collect()
    }

    #[test]
    fn a_crease_gives_each_face_its_own_values() {
        // Two faces meeting at a crease along z = 0, each with its own vertices: on top
        // (facing up) the penumbra of a shelf over x < 0 crosses the crease, so the crease
        // is split there; the face below it faces away from the light, dark all over. Its
        // own midpoints on the crease must be dark too (they took the top face's values,
        // and its triangles were then split toward the crease, down to its shortest edges).
        let c = DVec3::new;
        let (a, b) = (c(-0.5, 0.5, 0.0), c(0.5, 0.5, 0.0));
        let top = [a, b, c(0.0, 0.5, -0.6)];
        let below = [a, b, c(0.0, 0.0, 0.3)];
        let away = (below[1] - below[0]).cross(below[2] - below[0]).normalize();
        assert!(away.y < 0.0);
        let shelf = crate::scene::testutil::quad_of([
            c(-1.0, 1.0, -1.0),
            c(0.0, 1.0, -1.0),
            c(0.0, 1.0, 1.0),
            c(-1.0, 1.0, 1.0),
        ]);
        let out = refine_sides(
            &[(top, (DVec3::Y, true)), (below, (away, true))],
            &shelf,
            0.02,
        );
        let on = |f: usize| out.iter().filter(move |t| t.0 == f);
        assert!(on(0).count() > 8, "the top face's penumbra is refined");
        assert!(on(0).any(|t| t.1.iter().any(|&v| v > 0.2 && v < 0.8)));
        let below_values: Vec<[f32; 3]> = on(1).map(|t| t.1).collect();
        assert!(below_values.len() > 1, "the crease is split on both sides");
        let lit = below_values.iter().flatten().filter(|&&v| v != 0.0).count();
        assert_eq!(lit, 0, "lit corners on the dark face");
        // Linear (constant) on its own: split only where the crease is, not toward it.
        assert!(
            below_values.len() <= 1 + on(0).count() / 4,
            "{}",
            below_values.len()
        );
    }

    #[test]
    fn the_side_of_a_block_is_shaded_inside_its_top_edge() {
        // The side of a 0.6 × 0.4 × 0.6 block facing away from the light (two-sided: it
        // takes its inner side, dark under the block's top). A point exactly on its top edge
        // is in the plane of the block's top, which then hides nothing from it: lit. The
        // face is dark right up to that edge, so it must stay two triangles.
        let c = DVec3::new;
        let (x, h, z) = (0.3, 0.4, 0.3);
        let corners = [c(-x, 0.0, -z), c(x, 0.0, -z), c(x, 0.0, z), c(-x, 0.0, z)];
        let mut block: Vec<[DVec3; 3]> = Vec::new();
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let up = DVec3::Y * h;
            block.extend(crate::scene::testutil::quad_of([a, b, b + up, a + up]));
        }
        block.extend(crate::scene::testutil::quad_of(
            corners.map(|p| p + DVec3::Y * h),
        ));
        let side =
            crate::scene::testutil::quad_of([c(-x, 0.0, z), c(x, 0.0, z), c(x, h, z), c(-x, h, z)]);
        let sided: Vec<([DVec3; 3], (DVec3, bool))> =
            side.iter().map(|t| (*t, (DVec3::Z, false))).collect();
        let out = refine_sides(&sided, &block, 0.04);
        assert_eq!(out.len(), 2, "split toward its top edge");
        assert!(out.iter().all(|t| t.1 == [0.0; 3]), "{out:?}");
    }

    #[test]
    fn walls_of_a_closed_room_force_no_split() {
        // The floor and a wall, 2.8 m triangles: every wall meets the hull of each of them
        // and the light, but none can come between; lit without a shadow, they stay whole
        // (they were split down to 1% of the diagonal: 2 × 4⁷ triangles each).
        let room = crate::scene::testutil::closed_room(&[]);
        let (floor, wall) = (&room[0..2], &room[4..6]);
        for receiver in [floor, wall] {
            assert_eq!(refine_in_room(receiver, &[], 0.01), 2);
        }
    }

    #[test]
    fn a_jump_costs_triangles_in_proportion_to_the_tolerance() {
        // The floor around a 0.4 m block standing on it: under the block the floor sees
        // nothing, beside it half the light. Interpolation misses such a jump by more than
        // any tolerance, so its strip of shortest edges decides the count, and that strip
        // narrows as the tolerance tightens.
        let c = DVec3::new;
        let mut block: Vec<[DVec3; 3]> = Vec::new();
        let corners = [
            c(-0.2, 0.0, -0.2),
            c(0.2, 0.0, -0.2),
            c(0.2, 0.0, 0.2),
            c(-0.2, 0.0, 0.2),
        ];
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let up = DVec3::Y * 0.4;
            block.extend(crate::scene::testutil::quad_of([a, b, b + up, a + up]));
        }
        block.extend(crate::scene::testutil::quad_of(
            corners.map(|p| p + DVec3::Y * 0.4),
        ));
        let floor = &crate::scene::testutil::closed_room(&[])[0..2];
        let loose = refine_in_room(floor, &block, 0.04);
        let tight = refine_in_room(floor, &block, 0.01);
        assert!(loose > 2, "the block's shadow is refined: {loose}");
        assert!(2 * loose < tight, "0.04: {loose} triangles, 0.01: {tight}");
    }

    #[test]
    fn mid_recipe_merges_sources() {
        let a = VertexRecipe {
            src: [4, 7, 4],
            weight: [0.75, 0.25, 0.0],
        };
        let b = VertexRecipe::original(7);
        let m = mid_recipe(&a, &b);
        assert_eq!(m.src[..2], [4, 7]);
        assert_eq!(m.weight, [0.375, 0.625, 0.0]);
        let c = VertexRecipe::original(9);
        let m = mid_recipe(&a, &c);
        assert_eq!(m.src, [4, 7, 9]);
        assert_eq!(m.weight.iter().sum::<f64>(), 1.0);
    }
}
