//! The analytic bake of hard lights: faces crossed by shadow boundaries are re-facetized
//! along them ([`crate::refacet`]); every output triangle is then wholly lit or wholly in
//! shadow of each hard light, so its value is decided once (at its centroid) and vertices are
//! duplicated where neighbouring triangles disagree, which keeps the jump sharp — along cast
//! shadows and along the terminator of curved models alike. Area lights and soft suns get
//! their exact value per output vertex ([`super::soft`]), and the triangles are then refined
//! where interpolation misses it by more than the tolerance ([`super::refine`]); along
//! intersection and contact lines (graded first, `super::grade`) their vertices are split
//! per side, each shaded inside its own side (`split_at_cuts`).

use std::collections::BTreeMap;

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::accel::Bvh;
use crate::baked::{BakedGeometry, BakedPrimitive, VertexRecipe};
use crate::geom::rng::SplitMix64;
use crate::geom::Tolerance;
use crate::mesh::weld::{fast_map, FastMap};
use crate::mesh::{InstanceMesh, Prepared};
use crate::plan::Plan;
use crate::refacet::{self, FaceFrame, FaceInput, RefacetStats, Segment2};
use crate::reference::{sampler, Irradiance, ReceiverPoint, Sampler};
use crate::scene::{Instance, Light, Scene};
use crate::visibility::{self, Discontinuity, FaceRef, SceneFaces, TracePoint, VisibilityStats};
use crate::Progress;

use super::grade;
use super::refine::{self, ReceivingSide, RefineMesh, RefineOptions, RefineStats};
use super::soft::SoftShader;

#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct AnalyticStats {
    pub visibility: VisibilityStats,
    pub refacet: RefacetStats,
    pub faces_split: u64,
    pub faces_refacet_failed: u64,
    /// Penumbra refinement (area lights and soft suns).
    pub refine: RefineStats,
    pub visibility_s: f64,
    pub refacet_shade_s: f64,
}

/// Splits of one welded edge: canonical parameters (low id → high id), sorted, merged.
type EdgeSplits = BTreeMap<(u32, u32), Vec<f64>>;

/// The edge splits of the boundaries' ends on welded edges, with `extra` ones (unsorted).
fn collect_edge_splits(
    discs: &[Discontinuity],
    extra: EdgeSplits,
    prepared: &Prepared,
    merge_tol: f64,
) -> EdgeSplits {
    let mut splits: EdgeSplits = extra;
    for d in discs {
        for p in [&d.a, &d.b] {
            if let TracePoint::Edge {
                instance, edge, t, ..
            } = p
            {
                if *t > 0.0 && *t < 1.0 {
                    splits.entry((*instance, *edge)).or_default().push(*t);
                }
            }
        }
    }
    for ((instance, edge), ts) in splits.iter_mut() {
        let mesh = &prepared.instances[*instance as usize];
        let e = &mesh.topology.edges[*edge as usize];
        let len =
            (mesh.weld.positions[e.v[1] as usize] - mesh.weld.positions[e.v[0] as usize]).length();
        merge_splits(ts, if len > 0.0 { merge_tol / len } else { 1.0 });
    }
    splits
}

/// Sorts an edge's split parameters and merges those within `t_tol` of a corner or of each
/// other into one point.
fn merge_splits(ts: &mut Vec<f64>, t_tol: f64) {
    ts.sort_by(f64::total_cmp);
    let mut merged: Vec<f64> = Vec::with_capacity(ts.len());
    for &t in ts.iter() {
        if t <= t_tol || t >= 1.0 - t_tol {
            continue;
        }
        match merged.last() {
            Some(&last) if t - last <= t_tol => {}
            _ => merged.push(t),
        }
    }
    *ts = merged;
}

/// Splits of the welded vertex pairs that only faces collapsed by the weld hold (so no
/// welded edge, no boundary and no edge split reaches them): (instance, low id, high id) →
/// canonical parameters (low → high), sorted, merged. Pairs with none are left out.
type PairSplits = BTreeMap<(u32, u32, u32), Vec<f64>>;

/// A face collapsed by the weld whose long sides are a welded pair (`lo`, `hi`) that no
/// welded face holds: a facet under ε wide but several ε long, for which visibility finds
/// nothing (no welded edge to split, no area to land on). Each such pair is split once,
/// where a hard light's value changes along it, so every face holding it splits its long
/// edges at the same parameters (no T-junction) and [`refacet::ladder_face`] shades it band
/// by band. The value is sampled along the median of each face holding the pair (its own
/// input triangle, the surface shaded: around a tube thinner than ε, collapsed to one pair,
/// the faces turned from the light are shadowed by those turned to it) every ε/2, each
/// change bisected to `merge_tol`, and the pair takes the union: across a facet (under ε)
/// and along it between samples ε-visibility resolves nothing, so a shadow missed lies
/// within ε of a boundary (no far point). Changes within ε/2 of each other along the pair
/// (one shadow edge crossing the faces around a tube a little apart) are one split, at
/// their middle: each face's band edge then moves by at most ε/4, and the tube's faces are
/// not all cut at every face's changes. Faces at most [`SHORT_FACET`] ε long are not
/// sampled (they still take the pair's splits): every point of one lies within 2ε of any
/// change on it, so one value is within the contract (no far point), and a part under ε
/// across, welded to two vertices (the dandelion's seeds at ε_rel 1e-2, 322 faces on one
/// pair), is not cut into bands for nothing.
fn collapsed_pair_splits(
    scene: &Scene,
    prepared: &Prepared,
    receivers: &[usize],
    lights: &[Light],
    sampler: &Sampler,
    eps: f64,
    merge_tol: f64,
) -> PairSplits {
    let hard: Vec<usize> = (0..lights.len())
        .filter(|&l| !lights[l].kind.is_area())
        .collect();
    // Per pair: its faces, and each one's corner where the weld joined two corners.
    let mut pairs: BTreeMap<(u32, u32, u32), Vec<(usize, usize)>> = BTreeMap::new();
    if !hard.is_empty() && eps > 0.0 {
        for &i in receivers {
            let mesh = &prepared.instances[i];
            for &f in &mesh.topology.zero_area_faces {
                let w = mesh.triangles[f as usize];
                let Some(k) = collapsed_corner(w) else {
                    continue;
                };
                let (lo, hi) = (w[k].min(w[(k + 2) % 3]), w[k].max(w[(k + 2) % 3]));
                if mesh.topology.find_edge(lo, hi).is_none() {
                    pairs
                        .entry((i as u32, lo, hi))
                        .or_default()
                        .push((f as usize, k));
                }
            }
        }
    }
    let pairs: Vec<_> = pairs.into_iter().collect();
    let split: Vec<((u32, u32, u32), Vec<f64>)> = pairs
        .into_par_iter()
        .map(|((i, lo, hi), faces)| {
            let instance = &scene.instances[i as usize];
            let mesh = &prepared.instances[i as usize];
            let pos = &mesh.weld.positions;
            let len = (pos[hi as usize] - pos[lo as usize]).length();
            let mut ts = Vec::new();
            for (f, k) in faces {
                let c = instance.triangles[f].map(|v| instance.positions[v as usize]);
                let long = c[k]
                    .distance(c[(k + 2) % 3])
                    .max(c[(k + 1) % 3].distance(c[(k + 2) % 3]));
                if long <= SHORT_FACET * eps {
                    continue;
                }
                let (normal, oriented) = receiving_side(instance, mesh, f);
                // The median from the middle of the welded corners to the apex, from the
                // pair's low end.
                let (base, apex) = ((c[k] + c[(k + 1) % 3]) * 0.5, c[(k + 2) % 3]);
                let (from, to) = if mesh.triangles[f][k] == lo {
                    (base, apex)
                } else {
                    (apex, base)
                };
                for &l in &hard {
                    let lit = |t: f64| {
                        let point = ReceiverPoint {
                            position: from.lerp(to, t),
                            normal,
                            oriented,
                        };
                        let (irr, away) = sampler.irradiance(&point, &lights[l], l as u64);
                        irr.visibility(away) >= 0.5
                    };
                    changes_along(lit, from.distance(to), eps, merge_tol, &mut ts);
                }
            }
            ts.sort_by(f64::total_cmp);
            let mut clustered: Vec<f64> = Vec::new();
            let span = if len > 0.0 { 0.5 * eps / len } else { 1.0 };
            let mut rest = ts.as_slice();
            while let Some(&first) = rest.first() {
                let n = rest.iter().take_while(|&&t| t - first <= span).count();
                clustered.push(0.5 * (first + rest[n - 1]));
                rest = &rest[n..];
            }
            merge_splits(
                &mut clustered,
                if len > 0.0 { merge_tol / len } else { 1.0 },
            );
            ((i, lo, hi), clustered)
        })
        .collect();
    split.into_iter().filter(|(_, ts)| !ts.is_empty()).collect()
}

/// Longest edge, in ε, up to which a face collapsed onto a welded pair is not sampled for
/// the pair's splits (see [`collapsed_pair_splits`]).
const SHORT_FACET: f64 = 2.0;

/// Pushes onto `out` the parameters t ∈ (0, 1) where `lit(t)` changes along a segment `len`
/// long: sampled every ε/2 (at most a million steps), each change bisected to `tol`.
fn changes_along(lit: impl Fn(f64) -> bool, len: f64, eps: f64, tol: f64, out: &mut Vec<f64>) {
    let steps = (len / (0.5 * eps)).ceil().clamp(1.0, 1e6) as usize;
    let mut prev = lit(0.0);
    for s in 1..=steps {
        let (mut a, mut b) = ((s - 1) as f64 / steps as f64, s as f64 / steps as f64);
        let now = lit(b);
        if now != prev {
            while (b - a) * len > tol {
                let m = 0.5 * (a + b);
                if lit(m) == prev {
                    a = m;
                } else {
                    b = m;
                }
            }
            out.push(0.5 * (a + b));
        }
        prev = now;
    }
}

/// The corner k of a face over welded ids whose corners k and k + 1 were welded together
/// while the third was not (a facet narrower than ε).
fn collapsed_corner(w: [u32; 3]) -> Option<usize> {
    (0..3).find(|&k| w[k] == w[(k + 1) % 3] && w[k] != w[(k + 2) % 3])
}

/// Every canonical split a face's edges may take.
struct Splits {
    edges: EdgeSplits,
    pairs: PairSplits,
}

/// Where an output vertex comes from, for sharing between faces of an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum PointKey {
    Corner(u32),
    /// Original vertex pair (low, high), welded edge (`NONE` for a collapsed pair: the
    /// original pair names it), canonical split index.
    Edge(u32, u32, u32, u32),
    Interior(u32, u32),
}

/// Bakes every receiver with the analytic method.
///
/// Two BVHs serve it, never at once: the visibility stage's over the welded faces of every
/// receiver and occluder (`SceneFaces`), dropped when the boundaries are found, then the
/// shading stage's over the occluders' input triangles (`occluders`, built only then; its
/// rays and soft shadows see the same triangles as the sampled bake's). Holding both was a
/// tenth of the bunny's peak memory.
#[allow(clippy::too_many_arguments)]
pub fn bake_analytic(
    scene: &Scene,
    prepared: &Prepared,
    plan: &Plan,
    lights: &[Light],
    occluders: impl FnOnce() -> Bvh,
    tolerance: &Tolerance,
    area_samples: u32,
    area_events: visibility::area::AreaEvents,
    progress: &dyn Progress,
) -> (Vec<BakedPrimitive>, AnalyticStats) {
    let t0 = std::time::Instant::now();
    let faces = SceneFaces::new(
        prepared,
        &plan.receivers,
        &plan.occluders,
        tolerance.scene_diagonal,
    );
    let (mut discs, mut vstats) =
        visibility::hard_boundaries(&faces, &plan.occluders, lights, tolerance.eps);
    if lights.iter().any(|l| l.kind.is_area()) {
        let (events, estats) = visibility::area::area_boundaries(
            &faces,
            &plan.occluders,
            lights,
            area_events,
            tolerance.eps,
        );
        discs.extend(events);
        vstats += estats;
    }
    // Intersection and contact lines: the value jumps across them for every kind of light
    // (under a box resting on the floor: dark; beside it: lit).
    if !lights.is_empty() {
        let (pierced, pstats) = visibility::intersection_boundaries(&faces, tolerance.eps);
        discs.extend(pierced);
        vstats += pstats;
    }
    drop(faces);
    let visibility_s = t0.elapsed().as_secs_f64();
    // Split points closer than this merge (well under ε, so features ε apart stay apart).
    let merge_tol = tolerance.eps * 0.01;
    let refine_options =
        RefineOptions::new(tolerance.shade, tolerance.eps, tolerance.scene_diagonal);
    let graded = if lights.iter().any(|l| l.kind.is_area()) {
        grade::grade_cuts(&mut discs, prepared, refine_options.min_edge)
    } else {
        EdgeSplits::new()
    };
    let edge_splits = collect_edge_splits(&discs, graded, prepared, merge_tol);
    let mut by_face: BTreeMap<FaceRef, Vec<&Discontinuity>> = BTreeMap::new();
    for d in &discs {
        by_face.entry(d.receiver).or_default().push(d);
    }

    let t1 = std::time::Instant::now();
    let occluders = &occluders();
    let total: u64 = plan
        .receivers
        .iter()
        .map(|&i| scene.instances[i].triangles.len() as u64)
        .sum();
    progress.start("shading", total);
    let sampler = Sampler {
        occluders,
        tolerance,
        area_samples,
    };
    let weights: Vec<f64> = lights.iter().map(sampler::luminance).collect();
    // The soft shader clips occluder triangles; they are only gathered when a light needs them.
    let occluder_triangles = if lights.iter().any(|l| l.kind.is_area()) {
        plan.occluder_triangles(scene)
    } else {
        Vec::new()
    };
    let soft = SoftShader::new(lights, &occluder_triangles, occluders, tolerance);
    let splits = Splits {
        edges: edge_splits,
        pairs: collapsed_pair_splits(
            scene,
            prepared,
            &plan.receivers,
            lights,
            &sampler,
            tolerance.eps,
            merge_tol,
        ),
    };
    let shaders = Shaders {
        sampler: &sampler,
        soft: &soft,
        refine: refine_options,
    };
    let results: Vec<(BakedPrimitive, RefacetStats, u64, u64, RefineStats)> = plan
        .receivers
        .par_iter()
        .map(|&i| {
            let r = bake_instance(
                i, scene, prepared, lights, &weights, &shaders, &splits, &by_face, merge_tol,
            );
            progress.inc(scene.instances[i].triangles.len() as u64);
            r
        })
        .collect();
    progress.finish();
    let mut stats = AnalyticStats {
        visibility: vstats,
        visibility_s,
        ..Default::default()
    };
    let mut prims = Vec::with_capacity(results.len());
    for (p, r, split, failed, refined) in results {
        stats.refacet += r;
        stats.refine += refined;
        stats.faces_split += split;
        stats.faces_refacet_failed += failed;
        prims.push(p);
    }
    stats.refacet_shade_s = t1.elapsed().as_secs_f64();
    (prims, stats)
}

/// One input face's output triangles before vertices are shared between faces.
#[derive(Default)]
struct FacePieces {
    /// Per output triangle: its corners' recipes and keys.
    triangles: Vec<([VertexRecipe; 3], [PointKey; 3])>,
    /// Per output triangle, per light: the hard light's value over the whole triangle (f32
    /// bits), `u32::MAX` for area lights.
    values: Vec<u32>,
    /// Output edges on intersection or contact lines, by their ends' keys.
    cuts: Vec<[PointKey; 2]>,
    rstats: RefacetStats,
    split: bool,
    failed: bool,
}

/// How vertices are shaded: hard lights by rays, soft lights exactly, then refined.
struct Shaders<'a> {
    sampler: &'a Sampler<'a>,
    soft: &'a SoftShader<'a>,
    refine: RefineOptions,
}

/// Faces refacetized in parallel at a time: bounds the pieces held before their vertices
/// are shared.
const FACE_CHUNK: usize = 1024;

#[allow(clippy::too_many_arguments)]
fn bake_instance(
    index: usize,
    scene: &Scene,
    prepared: &Prepared,
    lights: &[Light],
    weights: &[f64],
    shaders: &Shaders,
    splits: &Splits,
    by_face: &BTreeMap<FaceRef, Vec<&Discontinuity>>,
    merge_tol: f64,
) -> (BakedPrimitive, RefacetStats, u64, u64, RefineStats) {
    let sampler = shaders.sampler;
    let instance = &scene.instances[index];
    let mesh = &prepared.instances[index];
    let n_lights = lights.len();
    let mut rstats = RefacetStats::default();
    let (mut faces_split, mut failed) = (0u64, 0u64);
    let mut recipes: Vec<VertexRecipe> = Vec::new();
    // Per output vertex: the face that made it and its triangle's hard-light values.
    let mut vertex_face: Vec<u32> = Vec::new();
    let mut vertex_values: Vec<u32> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    // Distinct per-triangle hard-light values (few), so a vertex key is two small parts.
    let mut value_sets: Vec<u32> = Vec::new();
    let mut value_set_of: FastMap<Vec<u32>, u32> = fast_map(4);
    let mut index_of: FastMap<(PointKey, u32), u32> = fast_map(instance.positions.len());
    // Soft lights refine the triangles afterwards; they need each triangle's receiving side.
    let soft_lights: Vec<usize> = (0..n_lights).filter(|&l| shaders.soft.is_soft(l)).collect();
    let refining = !soft_lights.is_empty();
    let mut tri_faces: Vec<ReceivingSide> = Vec::new();
    // Soft lights are shaded per vertex, so where an intersection or contact line runs
    // through a face, its vertices are split apart (see `split_at_cuts`); hard lights
    // decide each triangle at its centroid, and their values already split them.
    let first_face = |face| FaceRef {
        instance: index as u32,
        face,
    };
    let cutting = refining
        && by_face
            .range(first_face(0)..=first_face(u32::MAX))
            .any(|(_, ds)| ds.iter().any(|d| d.light == visibility::INTERSECTION));
    // When cutting: per vertex its point key, per triangle its face, the cut edges' keys.
    let mut vertex_keys: Vec<PointKey> = Vec::new();
    let mut triangle_face: Vec<u32> = Vec::new();
    let mut cut_keys: Vec<[PointKey; 2]> = Vec::new();

    // Faces are split and shaded in parallel, a chunk at a time; their pieces are merged in
    // face order, so vertex ids do not depend on the thread count.
    let n_faces = instance.triangles.len();
    for first in (0..n_faces).step_by(FACE_CHUNK) {
        let pieces: Vec<FacePieces> = (first..(first + FACE_CHUNK).min(n_faces))
            .into_par_iter()
            .map(|f| {
                face_pieces(
                    index, f, scene, prepared, lights, sampler, splits, by_face, merge_tol,
                )
            })
            .collect();
        for (i, face) in pieces.into_iter().enumerate() {
            let f = first + i;
            rstats += face.rstats;
            faces_split += face.split as u64;
            failed += face.failed as u64;
            if cutting {
                cut_keys.extend_from_slice(&face.cuts);
            }
            for (t, (recipe, keys)) in face.triangles.into_iter().enumerate() {
                let tri_values = &face.values[t * n_lights..(t + 1) * n_lights];
                let set = match value_set_of.get(tri_values) {
                    Some(&s) => s,
                    None => {
                        let s = value_set_of.len() as u32;
                        value_set_of.insert(tri_values.to_vec(), s);
                        value_sets.extend_from_slice(tri_values);
                        s
                    }
                };
                let mut ids = [0u32; 3];
                for c in 0..3 {
                    let next = recipes.len() as u32;
                    let id = *index_of.entry((keys[c], set)).or_insert(next);
                    if id == next {
                        recipes.push(recipe[c]);
                        vertex_face.push(f as u32);
                        vertex_values.push(set);
                        if cutting {
                            vertex_keys.push(keys[c]);
                        }
                    }
                    ids[c] = id;
                }
                triangles.push(ids);
                if refining {
                    let (normal, oriented) = receiving_side(instance, mesh, f);
                    tri_faces.push(ReceivingSide {
                        normal,
                        oriented,
                        region: 0,
                    });
                }
                if cutting {
                    triangle_face.push(f as u32);
                }
            }
        }
    }
    drop(index_of);
    // Per vertex split at a cut (each copy): the point it is shaded next to, inside the
    // first triangle of its region that holds it.
    let mut shade_toward: FastMap<u32, DVec3> = fast_map(0);
    if cutting {
        let (regions, inside) = split_at_cuts(&mut triangles, &vertex_keys, &cut_keys, |v, t| {
            let id = recipes.len() as u32;
            recipes.push(recipes[v as usize]);
            vertex_face.push(triangle_face[t]);
            vertex_values.push(vertex_values[v as usize]);
            id
        });
        for (side, region) in tri_faces.iter_mut().zip(regions) {
            side.region = region;
        }
        for (v, t) in inside {
            let corners = triangles[t].map(|c| {
                crate::reference::subdivide::eval(&instance.positions, &recipes[c as usize])
            });
            shade_toward.insert(v, (corners[0] + corners[1] + corners[2]) / 3.0);
        }
    }
    drop((vertex_keys, triangle_face, cut_keys));

    // Each output vertex's values: the hard lights' from its triangle, area lights sampled
    // at the vertex (in parallel; seeded by vertex id, so independent of the thread count).
    let n = recipes.len();
    let vertex_shade = |v: usize, vals: &mut [f32], mut irrs: Option<&mut [(f64, f64)]>| -> f32 {
        let f = vertex_face[v] as usize;
        let (normal, oriented) = receiving_side(instance, mesh, f);
        let p = ReceiverPoint {
            position: crate::reference::subdivide::eval(&instance.positions, &recipes[v]),
            normal,
            oriented,
        };
        // Soft lights: the value of the face's interior next to the vertex (see
        // `refine::inset`), not of the point on its edge; at a cut, of its own side's.
        let centroid = shade_toward.get(&(v as u32)).copied().unwrap_or_else(|| {
            instance.triangles[f]
                .iter()
                .map(|&c| instance.positions[c as usize])
                .sum::<DVec3>()
                / 3.0
        });
        let inner = ReceiverPoint {
            position: refine::inset(p.position, centroid, shaders.refine.inset),
            ..p
        };
        let set = vertex_values[v] as usize;
        let tri_values = &value_sets[set * n_lights..(set + 1) * n_lights];
        let (mut occ, mut unocc) = (0.0, 0.0);
        for (l, light) in lights.iter().enumerate() {
            let seed = SplitMix64::seed_from(&[index as u64, v as u64, l as u64]);
            let (irr, away) = if shaders.soft.is_soft(l) {
                shaders.soft.irradiance(&inner, l)
            } else {
                sampler.irradiance(&p, light, seed)
            };
            let value = if light.kind.is_area() {
                irr.visibility(away) as f32
            } else {
                f32::from_bits(tri_values[l])
            };
            vals[l] = value;
            let lit = irr.unoccluded * value as f64;
            if let Some(irrs) = irrs.as_deref_mut() {
                irrs[l] = (lit, irr.unoccluded);
            }
            occ += weights[l] * lit;
            unocc += weights[l] * irr.unoccluded;
        }
        let away = vals.iter().all(|x| *x == 0.0);
        Irradiance {
            occluded: occ,
            unoccluded: unocc,
            rays: 0,
        }
        .visibility(away) as f32
    };
    let mut visibility = vec![0f32; n * n_lights];
    let mut factor = vec![0f32; n];
    let mut refined = RefineStats::default();
    if n_lights == 0 {
        for (v, x) in factor.iter_mut().enumerate() {
            *x = vertex_shade(v, &mut [], None);
        }
    } else if !refining {
        visibility
            .par_chunks_mut(n_lights)
            .zip(factor.par_iter_mut())
            .enumerate()
            .for_each(|(v, (vals, x))| *x = vertex_shade(v, vals, None));
    } else {
        // Per vertex and light: (lit, unoccluded) irradiance, which refinement extends to the
        // vertices it adds; the factors are recomputed from them afterwards.
        let mut irr_flat = vec![(0.0, 0.0); n * n_lights];
        visibility
            .par_chunks_mut(n_lights)
            .zip(irr_flat.par_chunks_mut(n_lights))
            .enumerate()
            .for_each(|(v, (vals, irrs))| {
                vertex_shade(v, vals, Some(irrs));
            });
        let mut values: Vec<Vec<f32>> = visibility.chunks(n_lights).map(<[f32]>::to_vec).collect();
        let mut irradiance: Vec<Vec<(f64, f64)>> = irr_flat
            .chunks(n_lights)
            .map(<[(f64, f64)]>::to_vec)
            .collect();
        drop(irr_flat);
        refined = refine::refine(
            RefineMesh {
                positions: &instance.positions,
                recipes: &mut recipes,
                triangles: &mut triangles,
                faces: &mut tri_faces,
                values: &mut values,
                irradiance: &mut irradiance,
            },
            shaders.soft,
            &soft_lights,
            &shaders.refine,
        );
        visibility = values.concat();
        factor = values
            .iter()
            .zip(&irradiance)
            .map(|(vals, irrs)| {
                let (mut occ, mut unocc) = (0.0, 0.0);
                for (l, (o, u)) in irrs.iter().enumerate() {
                    occ += weights[l] * o;
                    unocc += weights[l] * u;
                }
                let away = vals.iter().all(|x| *x == 0.0);
                Irradiance {
                    occluded: occ,
                    unoccluded: unocc,
                    rays: 0,
                }
                .visibility(away) as f32
            })
            .collect();
    }
    drop((vertex_face, vertex_values, tri_faces));
    let n = recipes.len();

    let untouched = faces_split == 0
        && failed == 0
        && recipes.len() == instance.positions.len()
        && recipes
            .iter()
            .enumerate()
            .all(|(v, r)| *r == VertexRecipe::original(v as u32));
    let geometry = if untouched && triangles == instance.triangles {
        BakedGeometry::Original { vertex_count: n }
    } else {
        BakedGeometry::Refaceted {
            vertices: recipes,
            triangles,
        }
    };
    (
        BakedPrimitive {
            instance: index,
            geometry,
            visibility,
            factor,
            light_count: n_lights,
            shadow_rays: 0,
        },
        rstats,
        faces_split,
        failed,
        refined,
    )
}

/// Splits an instance's output vertices where intersection or contact lines run (`cuts`:
/// output edges by their ends' keys; `keys`: per vertex its key). The triangles fall into
/// regions connected through edges that are not on a line (edges by their ends' keys, so
/// a hard shadow's duplicated vertices do not separate them), and a vertex held by several
/// regions gets a copy per region after the first (`copy(vertex, triangle)` makes one and
/// returns its id), so that each side of the line interpolates its own values. Returns per
/// triangle its region (numbered in triangle order), and per vertex held by several
/// regions, each copy with the first triangle of its region that holds it (its values are
/// that triangle's interior's).
fn split_at_cuts(
    triangles: &mut [[u32; 3]],
    keys: &[PointKey],
    cuts: &[[PointKey; 2]],
    mut copy: impl FnMut(u32, usize) -> u32,
) -> (Vec<u32>, Vec<(u32, usize)>) {
    let mut point_of: FastMap<PointKey, u32> = fast_map(keys.len());
    let point: Vec<u32> = keys
        .iter()
        .map(|k| {
            let next = point_of.len() as u32;
            *point_of.entry(*k).or_insert(next)
        })
        .collect();
    let edge = |a: u32, b: u32| (a.min(b), a.max(b));
    let cut: std::collections::HashSet<(u32, u32)> = cuts
        .iter()
        .filter_map(|[a, b]| Some(edge(*point_of.get(a)?, *point_of.get(b)?)))
        .collect();
    drop(point_of);
    // Union-find over triangles, each root the smallest triangle of its set.
    let mut parent: Vec<u32> = (0..triangles.len() as u32).collect();
    fn root(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let up = parent[parent[x as usize] as usize];
            parent[x as usize] = up;
            x = up;
        }
        x
    }
    let mut first_on: FastMap<(u32, u32), u32> = fast_map(triangles.len() * 2);
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let e = edge(point[tri[k] as usize], point[tri[(k + 1) % 3] as usize]);
            if cut.contains(&e) {
                continue;
            }
            let other = *first_on.entry(e).or_insert(t as u32);
            let (a, b) = (root(&mut parent, t as u32), root(&mut parent, other));
            parent[a.max(b) as usize] = a.min(b);
        }
    }
    drop(first_on);
    let mut number: FastMap<u32, u32> = fast_map(4);
    let regions: Vec<u32> = (0..triangles.len() as u32)
        .map(|t| {
            let r = root(&mut parent, t);
            let next = number.len() as u32;
            *number.entry(r).or_insert(next)
        })
        .collect();
    // Per vertex: the region and triangle that first hold it; copies by (vertex, region).
    let mut first: Vec<(u32, usize)> = vec![(u32::MAX, 0); keys.len()];
    let mut copies: FastMap<(u32, u32), u32> = fast_map(0);
    let mut split = vec![false; keys.len()];
    let mut inside = Vec::new();
    for (t, (tri, &r)) in triangles.iter_mut().zip(&regions).enumerate() {
        for corner in tri.iter_mut() {
            let v = *corner;
            let (held, by) = first[v as usize];
            if held == u32::MAX {
                first[v as usize] = (r, t);
                continue;
            }
            if held == r {
                continue;
            }
            let id = *copies.entry((v, r)).or_insert_with(|| {
                let id = copy(v, t);
                inside.push((id, t));
                if !split[v as usize] {
                    split[v as usize] = true;
                    inside.push((v, by));
                }
                id
            });
            *corner = id;
        }
    }
    (regions, inside)
}

/// The side face `f` receives light on: its welded normal, and whether its closed component
/// fixes that side. A face collapsed by the weld (a sliver narrower than ε) has no welded
/// normal, and a point with none sees no light (it would be baked lit, "nothing to shadow",
/// even in shadow): its own input triangle's normal decides, either side, as on an open
/// sheet (no welded topology says which side is out).
fn receiving_side(instance: &Instance, mesh: &InstanceMesh, f: usize) -> (DVec3, bool) {
    let welded = mesh.face_normals[f];
    if welded != DVec3::ZERO {
        return (welded, mesh.closed[f]);
    }
    let [a, b, c] = instance.triangles[f].map(|v| instance.positions[v as usize]);
    ((b - a).cross(c - a).normalize_or_zero(), false)
}

/// Splits face `f` of instance `index` along its boundaries (if any) and decides each
/// piece's hard-light values at its centroid.
#[allow(clippy::too_many_arguments)]
fn face_pieces(
    index: usize,
    f: usize,
    scene: &Scene,
    prepared: &Prepared,
    lights: &[Light],
    sampler: &Sampler,
    splits: &Splits,
    by_face: &BTreeMap<FaceRef, Vec<&Discontinuity>>,
    merge_tol: f64,
) -> FacePieces {
    let instance = &scene.instances[index];
    let mesh = &prepared.instances[index];
    let mut res = FacePieces::default();
    let orig = instance.triangles[f];
    let welded = mesh.triangles[f];
    let tri = mesh.face_positions(f);
    let (normal, oriented) = receiving_side(instance, mesh, f);
    let key = FaceRef {
        instance: index as u32,
        face: f as u32,
    };
    let discs: &[&Discontinuity] = by_face.get(&key).map_or(&[], Vec::as_slice);

    // The face's split points and segments, in its own frame.
    let mut edge_splits: [Vec<f64>; 3] = Default::default();
    // Per edge split: its welded edge, canonical index and canonical parameter.
    let mut split_ids: [Vec<(u32, u32, f64)>; 3] = Default::default();
    for k in 0..3 {
        let (a, b) = (welded[k], welded[(k + 1) % 3]);
        if a == b {
            continue;
        }
        // A collapsed face (two corners welded together) has no edges in the topology, but
        // its edge between distinct welded vertices is its neighbours' edge, or, if only
        // collapsed faces hold that pair, the pair's own.
        let edge = match mesh.topology.face_edges[f][k] {
            crate::mesh::NONE => mesh.topology.find_edge(a, b),
            e => Some(e),
        };
        let found = match edge {
            Some(e) => splits.edges.get(&(index as u32, e)).map(|ts| (e, ts)),
            None => splits
                .pairs
                .get(&(index as u32, a.min(b), a.max(b)))
                .map(|ts| (crate::mesh::NONE, ts)),
        };
        if let Some((edge, ts)) = found {
            let n = ts.len() as u32;
            if a < b {
                edge_splits[k] = ts.clone();
                split_ids[k] = (0..n).map(|j| (edge, j, ts[j as usize])).collect();
            } else {
                edge_splits[k] = ts.iter().rev().map(|t| 1.0 - t).collect();
                split_ids[k] = (0..n).rev().map(|j| (edge, j, ts[j as usize])).collect();
            }
        }
    }
    let frame = FaceFrame::new(tri);
    let mut pieces: Option<refacet::FaceOutput> = None;
    if let Some(frame) =
        frame.filter(|_| !discs.is_empty() || edge_splits.iter().any(|s| !s.is_empty()))
    {
        let input = FaceInput {
            corners: frame.corners_2d(tri),
            edge_splits: edge_splits.clone(),
            segments: discs
                .iter()
                .map(|d| Segment2 {
                    a: frame.to_2d(d.a.position()),
                    b: frame.to_2d(d.b.position()),
                    tag: d.light,
                })
                .collect(),
        };
        let mut result = refacet::refacet_face(&input, merge_tol, &mut res.rstats);
        if let Err(refacet::RefacetError::MissingSplit { .. }) = result {
            // A boundary reaching an edge where the neighbour has no split (a visibility
            // gap, not yet understood in every case): end every segment a few merge
            // tolerances inside the face instead. No crack or T-junction can result;
            // the boundary stops short of the edge by that much.
            res.rstats.retried_inside += 1;
            let c = input.corners;
            let centroid = (c[0] + c[1] + c[2]) / 3.0;
            // Endpoints that already meet a corner or split (within the far-snap reach) stay:
            // pulled along a thin face's edge they would miss it instead.
            let nodes: Vec<glam::DVec2> = (0..3)
                .flat_map(|k| {
                    let (a, b) = (c[k], c[(k + 1) % 3]);
                    std::iter::once(a).chain(
                        input.edge_splits[k]
                            .iter()
                            .map(move |&t| a * (1.0 - t) + b * t),
                    )
                })
                .collect();
            let pull = |p: glam::DVec2| {
                let d = centroid - p;
                let len = d.length();
                let meets = nodes.iter().any(|n| n.distance(p) <= 4.0 * merge_tol);
                if len > 8.0 * merge_tol && !meets {
                    p + d * (4.0 * merge_tol / len)
                } else {
                    p
                }
            };
            let mut inside = input.clone();
            for seg in &mut inside.segments {
                seg.a = pull(seg.a);
                seg.b = pull(seg.b);
            }
            result = refacet::refacet_face(&inside, merge_tol, &mut res.rstats);
            // Still missing (a thin face): leave that segment out, rather than the face.
            while let Err(refacet::RefacetError::MissingSplit { segment, .. }) = result {
                inside.segments.remove(segment);
                res.rstats.segments_dropped_missing_split += 1;
                result = refacet::refacet_face(&inside, merge_tol, &mut res.rstats);
            }
        }
        match result {
            Ok(pieces_out) => {
                res.split = pieces_out.triangles.len() > 1;
                pieces = Some(pieces_out);
            }
            Err(e) => {
                if std::env::var_os("EPSBAKE_DEBUG_REFACET").is_some() {
                    eprintln!("refacet instance {index} face {f}: {e}");
                }
                res.failed = true;
            }
        }
    }
    if pieces.is_none() && edge_splits.iter().any(|s| !s.is_empty()) {
        // No area to split (or a failed split), but its neighbours split its edges: fan the
        // polygon of corners and splits, so they are matched (no T-junction).
        let corners = frame.map_or([glam::DVec2::ZERO; 3], |fr| fr.corners_2d(tri));
        // Two corners welded together (a facet narrower than ε): bands between its long
        // edges' matching splits, so that each is shaded on its own.
        // (A face whose three corners weld together has no such splits: it is under ε in
        // both directions, so one value at its centroid is within ε-visibility's contract.)
        pieces = Some(match collapsed_corner(welded) {
            Some(k) => refacet::ladder_face(corners, &edge_splits, k),
            None => refacet::fan_face(corners, &edge_splits),
        });
    }

    // Each output triangle: (recipes and keys of its corners).
    let mut local: Vec<([VertexRecipe; 3], [PointKey; 3])> = Vec::new();
    match &pieces {
        Some(out) => {
            let split_offset = |k: usize| 3 + edge_splits[..k].iter().map(Vec::len).sum::<usize>();
            let point_key = |p: usize| -> PointKey {
                if p < 3 {
                    return PointKey::Corner(orig[p]);
                }
                for k in 0..3 {
                    let (lo, n) = (split_offset(k), edge_splits[k].len());
                    if p >= lo && p < lo + n {
                        let (edge, j, _) = split_ids[k][p - lo];
                        let (a, b) = (orig[k], orig[(k + 1) % 3]);
                        return PointKey::Edge(a.min(b), a.max(b), edge, j);
                    }
                }
                PointKey::Interior(f as u32, p as u32)
            };
            // Edge points take the canonical parameter of their welded edge, from its low
            // end, so both faces of the edge build bit-identical positions.
            let recipe_of = |p: usize| -> VertexRecipe {
                for k in 0..3 {
                    let (lo, n) = (split_offset(k), edge_splits[k].len());
                    if p >= lo && p < lo + n {
                        let t = split_ids[k][p - lo].2;
                        let (a, b) = (k, (k + 1) % 3);
                        let (from, to) = if welded[a] < welded[b] {
                            (a, b)
                        } else {
                            (b, a)
                        };
                        return VertexRecipe {
                            src: [orig[from], orig[to], orig[from]],
                            weight: [1.0 - t, t, 0.0],
                        };
                    }
                }
                out.points[p].recipe(orig)
            };
            for t in &out.triangles {
                let r = t.map(|p| recipe_of(p as usize));
                local.push((r, t.map(|p| point_key(p as usize))));
            }
            res.cuts = out
                .constrained
                .iter()
                .filter(|(_, tag)| *tag == visibility::INTERSECTION)
                .map(|(e, _)| e.map(|p| point_key(p as usize)))
                .collect();
        }
        None => {
            let r = [0, 1, 2].map(|k| VertexRecipe::original(orig[k]));
            local.push((r, [0, 1, 2].map(|k| PointKey::Corner(orig[k]))));
        }
    }

    for (recipe, _) in &local {
        let corners = recipe.map(|r| crate::reference::subdivide::eval(&instance.positions, &r));
        let point = ReceiverPoint {
            position: (corners[0] + corners[1] + corners[2]) / 3.0,
            normal,
            oriented,
        };
        // Hard lights: one value for the whole triangle.
        for (l, light) in lights.iter().enumerate() {
            if light.kind.is_area() {
                res.values.push(u32::MAX);
            } else {
                let (irr, away) = sampler.irradiance(&point, light, l as u64);
                res.values.push((irr.visibility(away) as f32).to_bits());
            }
        }
    }
    res.triangles = local;
    res
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::prepare_instance;

    fn instance(positions: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Instance {
        Instance {
            node: 0,
            node_name: String::new(),
            node_path: Vec::new(),
            mesh: 0,
            mesh_name: String::new(),
            primitive: 0,
            world: glam::DMat4::IDENTITY,
            positions,
            triangles,
            material: None,
            emission: DVec3::ZERO,
            double_sided: false,
            skinned: false,
            morphed: false,
        }
    }

    /// The baked value of the first light at `p` (scene coordinates) on instance `instance`,
    /// interpolated in the output triangle whose plane and inside hold it.
    fn value_at(scene: &Scene, bake: &crate::Bake, instance: usize, p: DVec3) -> f64 {
        let b = bake
            .primitives
            .iter()
            .find(|b| b.instance == instance)
            .expect("the instance is baked");
        let inst = &scene.instances[instance];
        let (verts, tris) = b.geometry.mesh(&inst.triangles);
        let p = p - scene.origin;
        for t in tris {
            let c =
                t.map(|v| crate::reference::subdivide::eval(&inst.positions, &verts[v as usize]));
            let n = (c[1] - c[0]).cross(c[2] - c[0]);
            let area2 = n.length_squared();
            let scale = (c[1] - c[0]).length() + (c[2] - c[0]).length();
            if area2 <= 0.0 || (p - c[0]).dot(n).abs() > 1e-9 * scale * area2.sqrt() {
                continue;
            }
            let w0 = (c[2] - c[1]).cross(p - c[1]).dot(n) / area2;
            let w1 = (c[0] - c[2]).cross(p - c[2]).dot(n) / area2;
            let w = [w0, w1, 1.0 - w0 - w1];
            if w.iter().all(|x| *x >= -1e-9) {
                let v = t.map(|v| b.visibility[v as usize * b.light_count] as f64);
                return w[0] * v[0] + w[1] * v[1] + w[2] * v[2];
            }
        }
        panic!("{p} is on no triangle of instance {instance}");
    }

    /// Welded boundary length of every refaceted primitive's output, and of its input, at
    /// ε/100 (a crack or T-junction turns interior edges into boundary).
    fn boundary_lengths(scene: &Scene, bake: &crate::Bake) -> Vec<(f64, f64)> {
        let weld = bake.tolerance.eps * 0.01;
        let open = |positions: &[DVec3], triangles: &[[u32; 3]]| -> f64 {
            let m = prepare_instance(positions, triangles, weld);
            (0..m.topology.edges.len() as u32)
                .filter(|&e| m.topology.faces_of_edge(e).len() == 1)
                .map(|e| {
                    let [a, b] = m.topology.edges[e as usize].v;
                    m.weld.positions[a as usize].distance(m.weld.positions[b as usize])
                })
                .sum()
        };
        bake.primitives
            .iter()
            .map(|b| {
                let inst = &scene.instances[b.instance];
                let (verts, tris) = b.geometry.mesh(&inst.triangles);
                let out: Vec<DVec3> = verts
                    .iter()
                    .map(|r| crate::reference::subdivide::eval(&inst.positions, r))
                    .collect();
                (open(&inst.positions, &inst.triangles), open(&out, tris))
            })
            .collect()
    }

    /// A mesh (`name`, positions, indices) and a square plate (four corners, `plate`) above
    /// it, baked analytically at absolute ε `eps` under a sun straight down (−y).
    fn bake_under_plate(
        (name, positions, indices): (&str, &[f32], &[u16]),
        plate: &[f32; 12],
        eps: f64,
    ) -> (Scene, crate::Bake) {
        use crate::scene::testutil::{load_json, Bin};
        let mut bin = Bin::default();
        let mut prims = Vec::new();
        for (pos, idx) in [(positions, indices), (&plate[..], &[0, 2, 1, 0, 3, 2][..])] {
            let p = bin.f32s(pos, "VEC3");
            let i = bin.u16s(idx);
            prims.push(
                serde_json::json!({"primitives": [{"attributes": {"POSITION": p}, "indices": i}]}),
            );
        }
        let scene = load_json(&bin.gltf(serde_json::json!({
            "scene": 0, "scenes": [{"nodes": [0, 1]}],
            "nodes": [{"mesh": 0, "name": name}, {"mesh": 1, "name": "Plate"}],
            "meshes": prims,
        })))
        .expect("scene");
        let opts = crate::BakeOptions {
            method: crate::Method::Analytic,
            epsilon: crate::geom::EpsilonSpec::Absolute(eps),
            suns: vec![DVec3::new(0.0, -1.0, 0.0)],
            scene_lights: false,
            ..Default::default()
        };
        let bake = crate::bake(&scene, &opts, &crate::NoProgress).expect("bake");
        (scene, bake)
    }

    /// A triangular tube 10 long along x, 0.1 across (a spider's leg), whose every ring the
    /// weld at ε = 0.2 joins into one vertex, so each of its 6 faces collapses onto the one
    /// welded pair (x = 0, x = 10) that no welded face holds; under a plate at y = 1 over
    /// x ∈ [1, 2] and a sun straight down. No boundary or edge split reached the tube, and
    /// each face took its centroid's value (lit, at x ≈ 3.3 or 6.7): the shadow was baked
    /// lit. The pair is now split where the value changes along its faces. At 1e-3 of the
    /// size too (ε alike).
    #[test]
    fn faces_collapsed_onto_a_pair_no_welded_face_holds_are_shaded_band_by_band() {
        for scale in [1.0, 1e-3f32] {
            let ring = [(0.05f32, 0.0f32), (-0.025, -0.0433), (-0.025, 0.0433)];
            let mut tube: Vec<f32> = Vec::new();
            for x in [0.0, 10.0f32] {
                for (y, z) in ring {
                    tube.extend([x, y, z].map(|c| c * scale));
                }
            }
            // Vertex r at x = 0, r + 3 at x = 10; a quad per side of the ring.
            let mut tube_idx: Vec<u16> = Vec::new();
            for r in 0..3u16 {
                let s = (r + 1) % 3;
                tube_idx.extend([r, r + 3, s + 3, r, s + 3, s]);
            }
            let plate = [
                1.0, 1.0, -1.0, 2.0, 1.0, -1.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0f32,
            ]
            .map(|c| c * scale);
            let (scene, bake) =
                bake_under_plate(("Tube", &tube, &tube_idx), &plate, 0.2 * scale as f64);
            let tube_instance = scene
                .instances
                .iter()
                .position(|i| i.node_name == "Tube")
                .expect("tube");
            for (input, output) in boundary_lengths(&scene, &bake) {
                assert!(
                    (output - input).abs() <= 1e-9 * input.max(1.0),
                    "scale {scale}: boundary length {input} -> {output}"
                );
            }
            let s = scale as f64;
            // The middle of the tube's two upper sides (the third, below, is in the tube's
            // own shadow).
            let upper = [(0.0125, -0.02165), (0.0125, 0.02165)];
            for (y, z) in upper {
                for x in [1.2, 1.5, 1.8] {
                    let v = value_at(&scene, &bake, tube_instance, DVec3::new(x, y, z) * s);
                    assert!(v < 1e-6, "scale {scale}: shadowed at x = {x}, z = {z}: {v}");
                }
                for x in [0.5, 2.5, 5.0, 9.0] {
                    let v = value_at(&scene, &bake, tube_instance, DVec3::new(x, y, z) * s);
                    assert!(
                        v > 1.0 - 1e-6,
                        "scale {scale}: lit at x = {x}, z = {z}: {v}"
                    );
                }
            }
        }
    }

    /// Three strips 10 long side by side on y = 0 (1, 0.1 and 1 wide; a weld at ε = 0.2
    /// collapses the middle one, as 2CylinderEngine's pipe facets at ε_rel 1e-3), under a
    /// plate at y = 1 over x ∈ [1, 2] and a sun straight down. The collapsed strip takes its
    /// neighbours' splits at x = 1 and 2; fanned from its centroid (x = 5) its triangle over
    /// the shadow had its centroid at x ≈ 2.7, lit, and baked the shadow lit.
    #[test]
    fn a_face_collapsed_by_the_weld_is_shaded_band_by_band() {
        let mut strip: Vec<f32> = Vec::new();
        for z in [0.0, 1.0, 1.1, 2.1f32] {
            strip.extend([0.0, 0.0, z, 10.0, 0.0, z]);
        }
        // Rows of two vertices (x = 0, 10) at each z; quads between consecutive rows.
        let mut strip_idx: Vec<u16> = Vec::new();
        for r in 0..3u16 {
            let (a, b, c, d) = (2 * r, 2 * r + 1, 2 * r + 3, 2 * r + 2);
            strip_idx.extend([a, c, b, a, d, c]);
        }
        let plate = [1.0, 1.0, -1.0, 2.0, 1.0, -1.0, 2.0, 1.0, 3.0, 1.0, 1.0, 3.0];
        let (scene, bake) = bake_under_plate(("Strip", &strip, &strip_idx), &plate, 0.2);
        let strip_instance = scene
            .instances
            .iter()
            .position(|i| i.node_name == "Strip")
            .expect("strip");
        let value_at = |p: DVec3| value_at(&scene, &bake, strip_instance, p);
        for x in [1.2, 1.5, 1.8] {
            let (sliver, wide) = (
                value_at(DVec3::new(x, 0.0, 1.05)),
                value_at(DVec3::new(x, 0.0, 0.5)),
            );
            assert!(sliver < 1e-6, "shadowed at x = {x}: {sliver}");
            assert!(wide < 1e-6, "the wide strip at x = {x}: {wide}");
        }
        for x in [0.5, 2.5, 5.0, 9.0] {
            let v = value_at(DVec3::new(x, 0.0, 1.05));
            assert!(v > 1.0 - 1e-6, "lit at x = {x}: {v}");
        }
    }

    /// A strip 10 long: a quad 1 wide, then a sliver 0.1 wide that a weld at 0.2 collapses
    /// (2CylinderEngine's face 313: baked lit in shadow, as a point with no normal sees no
    /// light).
    #[test]
    fn a_face_collapsed_by_the_weld_receives_on_its_input_normal() {
        let at = |x: f64, y: f64| DVec3::new(x, y, 0.0);
        let positions = vec![at(0.0, 0.0), at(1.0, 0.0), at(1.0, 10.0), at(0.0, 10.0)]
            .into_iter()
            .chain([at(1.1, 0.0), at(1.1, 10.0)])
            .collect();
        let triangles = vec![[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]];
        let inst = instance(positions, triangles);
        let mesh = prepare_instance(&inst.positions, &inst.triangles, 0.2);
        assert_eq!(mesh.face_normals[2], DVec3::ZERO, "the sliver collapses");
        let (normal, oriented) = receiving_side(&inst, &mesh, 2);
        assert!((normal - DVec3::Z).length() < 1e-12, "{normal}");
        assert!(!oriented);
        assert_eq!(
            receiving_side(&inst, &mesh, 0),
            (mesh.face_normals[0], false)
        );
        assert!((mesh.face_normals[0] - DVec3::Z).length() < 1e-12);
    }
}
