//! The sampled bake (`--method sampled`): per output vertex and light, the visible fraction
//! of the light by ray casting. It is the method users would otherwise run, and the ground
//! truth the analytic bake is measured against, so it never uses the analytic stages.

pub mod sampler;
pub mod subdivide;
pub mod truth;

use glam::DVec3;
use rayon::prelude::*;

use crate::accel::Bvh;
use crate::baked::{BakedGeometry, BakedPrimitive, VertexRecipe};
use crate::geom::rng::SplitMix64;
use crate::geom::Tolerance;
use crate::mesh::InstanceMesh;
use crate::scene::{Instance, Light};
use crate::Progress;
pub use sampler::{Irradiance, ReceiverPoint, Sampler};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledOptions {
    /// Subdivision levels per receiving triangle (each level ×4 triangles).
    pub subdivide: u32,
    /// Rays per vertex for area lights.
    pub samples: u32,
    /// Trust the winding: faces turned away from a light are in shadow.
    pub one_sided: bool,
}

/// Per welded vertex of a prepared instance: a unit normal and whether it is trusted
/// (closed, consistently wound component after outward orientation, or `one_sided`).
pub struct VertexNormals {
    pub normal: Vec<DVec3>,
    pub oriented: Vec<bool>,
}

pub fn vertex_normals(mesh: &InstanceMesh, one_sided: bool) -> VertexNormals {
    let nv = mesh.weld.positions.len();
    let mut sum = vec![DVec3::ZERO; nv];
    let mut oriented = vec![one_sided; nv];
    for (f, tri) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = tri.map(|i| mesh.weld.positions[i as usize]);
        let mut n = (b - a).cross(c - a);
        let closed = mesh.closed[f];
        if !one_sided && closed && mesh.flip[f] {
            n = -n;
        }
        for &v in tri {
            let v = v as usize;
            // Open sheets may be wound inconsistently: align before summing so that normals
            // of neighbouring faces do not cancel.
            if !closed && !one_sided && sum[v].dot(n) < 0.0 {
                sum[v] -= n;
            } else {
                sum[v] += n;
            }
            oriented[v] |= closed;
        }
    }
    VertexNormals {
        normal: sum.into_iter().map(|n| n.normalize_or_zero()).collect(),
        oriented,
    }
}

/// The output vertices of a receiving instance: the input's, or a uniform subdivision.
pub fn output_geometry(
    instance: &Instance,
    opts: &SampledOptions,
) -> (BakedGeometry, Vec<VertexRecipe>) {
    if opts.subdivide == 0 {
        let n = instance.positions.len();
        (
            BakedGeometry::Original { vertex_count: n },
            (0..n as u32).map(VertexRecipe::original).collect(),
        )
    } else {
        let s = subdivide::subdivide(&instance.positions, &instance.triangles, opts.subdivide);
        let recipes = s.vertices.clone();
        (
            BakedGeometry::Refaceted {
                vertices: s.vertices,
                triangles: s.triangles,
            },
            recipes,
        )
    }
}

/// The normal a sampled vertex of recipe `r` is shaded with, given its interpolated vertex
/// normal `smooth`. A vertex inside one input triangle (made by `--subdivide`) lies on that
/// triangle's plane and takes its normal (turned as `smooth`), as the truth takes the baked
/// triangle's: interpolated vertex normals tilt the horizon across a flat face (on a box, the
/// lower half of a side face turned from a light overhead would see it). The input's own
/// vertices and those on its edges are shared by faces and keep `smooth`.
fn sampling_normal(positions: &[DVec3], r: &VertexRecipe, smooth: DVec3) -> DVec3 {
    let inside = r.weight.iter().all(|&w| w > 0.0);
    let [a, b, c] = r.src.map(|s| positions[s as usize]);
    let face = (b - a).cross(c - a).normalize_or_zero();
    match (inside, face.dot(smooth)) {
        (true, d) if d < 0.0 => -face,
        (true, d) if d > 0.0 => face,
        _ => smooth,
    }
}

/// Shades the output vertices (`recipes`) of one receiving instance.
#[allow(clippy::too_many_arguments)]
pub fn bake_instance(
    index: usize,
    instance: &Instance,
    mesh: &InstanceMesh,
    (geometry, recipes): (BakedGeometry, Vec<VertexRecipe>),
    lights: &[Light],
    occluders: &Bvh,
    tolerance: &Tolerance,
    opts: &SampledOptions,
    progress: &dyn Progress,
) -> BakedPrimitive {
    let normals = vertex_normals(mesh, opts.one_sided);
    let sampler = Sampler {
        occluders,
        tolerance,
        area_samples: opts.samples,
    };
    let weights: Vec<f64> = lights.iter().map(sampler::luminance).collect();
    let per_vertex: Vec<(Vec<f32>, f32, u64)> = recipes
        .par_iter()
        .enumerate()
        .map(|(v, r)| {
            let position = subdivide::eval(&instance.positions, r);
            let welded = r.src.map(|s| mesh.weld.map[s as usize] as usize);
            let mut smooth = DVec3::ZERO;
            for (w, weight) in welded.iter().zip(r.weight) {
                smooth += normals.normal[*w] * weight;
            }
            let normal = sampling_normal(&instance.positions, r, smooth.normalize_or_zero());
            let point = ReceiverPoint {
                position,
                normal,
                oriented: welded.iter().any(|&w| normals.oriented[w]),
            };
            let mut vis = Vec::with_capacity(lights.len());
            let (mut occluded, mut unoccluded) = (0.0, 0.0);
            let mut any_facing_away = false;
            let mut rays = 0;
            for (l, light) in lights.iter().enumerate() {
                let seed = SplitMix64::seed_from(&[index as u64, v as u64, l as u64]);
                let (irr, facing_away) = sampler.irradiance(&point, light, seed);
                vis.push(irr.visibility(facing_away) as f32);
                occluded += weights[l] * irr.occluded;
                unoccluded += weights[l] * irr.unoccluded;
                any_facing_away |= facing_away;
                rays += irr.rays;
            }
            let factor = Irradiance {
                occluded,
                unoccluded,
                rays,
            }
            .visibility(any_facing_away) as f32;
            if v % 1024 == 1023 {
                progress.inc(1024);
            }
            (vis, factor, rays)
        })
        .collect();
    progress.inc((recipes.len() % 1024) as u64);
    let mut visibility = Vec::with_capacity(per_vertex.len() * lights.len());
    let mut factor = Vec::with_capacity(per_vertex.len());
    let mut rays = 0;
    for (v, f, r) in per_vertex {
        visibility.extend(v);
        factor.push(f);
        rays += r;
    }
    BakedPrimitive {
        instance: index,
        geometry,
        visibility,
        factor,
        light_count: lights.len(),
        shadow_rays: rays,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vertex_inside_an_input_triangle_takes_its_plane() {
        // A box's side face (the plane x = 0, outward −X) whose corners carry normals averaged
        // with the top and bottom faces, tilted up and down.
        let positions = [
            DVec3::ZERO,
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
        ];
        let smooth = DVec3::new(-1.0, -0.4, 0.1).normalize();
        let inside = VertexRecipe {
            src: [0, 1, 2],
            weight: [0.5, 0.25, 0.25],
        };
        assert_eq!(sampling_normal(&positions, &inside, smooth), DVec3::NEG_X);
        assert_eq!(sampling_normal(&positions, &inside, -smooth), DVec3::X);
        // On an input edge, or an input vertex: shared by faces, the average stays.
        let edge = VertexRecipe {
            src: [0, 1, 2],
            weight: [0.5, 0.5, 0.0],
        };
        assert_eq!(sampling_normal(&positions, &edge, smooth), smooth);
        assert_eq!(
            sampling_normal(&positions, &VertexRecipe::original(1), smooth),
            smooth
        );
    }
}
