//! The sweep's ground truth: points drawn once per input on the receivers' input triangles
//! (by area, fixed seed), each with the sampled shadow factor computed independently of any
//! bake, so every setting is judged on the same points; and the same for the cells of the
//! error map.

use glam::DVec3;
use rayon::prelude::*;

use crate::accel::Bvh;
use crate::geom::rng::SplitMix64;
use crate::geom::Tolerance;
use crate::reference::truth::truth_irradiance;
use crate::reference::{sampler, subdivide, Irradiance, Sampler};
use crate::scene::{Light, Scene};

/// One truth point.
#[derive(Debug, Clone)]
pub struct TruthPoint {
    /// Index into `scene.instances`.
    pub instance: usize,
    pub position: DVec3,
    /// The input face's unit normal.
    pub normal: DVec3,
    /// Per light, the sampled irradiance (occluded and unoccluded).
    pub irradiance: Vec<Irradiance>,
    /// The shadow factor the bake writes to `COLOR_0`: Σ lum·E(occluded) ÷ Σ lum·E(unoccluded);
    /// `None` where no light arrives even unoccluded (a convention there, not a measurement).
    pub factor: Option<f64>,
}

#[derive(Debug, Clone, Copy)]
pub struct TruthSettings {
    /// Random points on the receivers.
    pub points: usize,
    /// Rays per point for area lights (hard lights need one).
    pub rays: u32,
    pub seed: u64,
}

/// Samples the combined shadow factor at `position` (normal `normal`, each light seen from
/// the side [`truth_irradiance`] takes, as in the truth comparison of `reference::truth`).
pub fn factor_at(
    sampler: &Sampler,
    lights: &[Light],
    position: DVec3,
    normal: DVec3,
    seed: u64,
) -> (Vec<Irradiance>, Option<f64>) {
    let (mut occluded, mut unoccluded) = (0.0, 0.0);
    let irradiance: Vec<Irradiance> = lights
        .iter()
        .enumerate()
        .map(|(l, light)| {
            let (irr, _) = truth_irradiance(
                sampler,
                position,
                normal,
                light,
                SplitMix64::seed_from(&[seed, l as u64]),
            );
            let w = sampler::luminance(light);
            occluded += w * irr.occluded;
            unoccluded += w * irr.unoccluded;
            irr
        })
        .collect();
    let factor = (unoccluded > 0.0).then(|| (occluded / unoccluded).clamp(0.0, 1.0));
    (irradiance, factor)
}

/// Every receiving input triangle with its area, as (instance, corners).
fn receiver_triangles(scene: &Scene, receivers: &[usize]) -> Vec<(usize, [DVec3; 3], f64)> {
    let mut out = Vec::new();
    for &i in receivers {
        let inst = &scene.instances[i];
        for t in &inst.triangles {
            let p = t.map(|v| inst.positions[v as usize]);
            let area = (p[1] - p[0]).cross(p[2] - p[0]).length() * 0.5;
            if area > 0.0 && area.is_finite() {
                out.push((i, p, area));
            }
        }
    }
    out
}

/// Draws `settings.points` points by area over the receivers and samples the truth there.
pub fn draw_points(
    scene: &Scene,
    receivers: &[usize],
    lights: &[Light],
    occluders: &Bvh,
    tolerance: &Tolerance,
    settings: &TruthSettings,
) -> Vec<TruthPoint> {
    let tris = receiver_triangles(scene, receivers);
    if tris.is_empty() {
        return Vec::new();
    }
    let mut cumulative = Vec::with_capacity(tris.len());
    let mut total = 0.0;
    for t in &tris {
        total += t.2;
        cumulative.push(total);
    }
    let mut rng = SplitMix64::new(settings.seed);
    let placed: Vec<(usize, DVec3, DVec3)> = (0..settings.points)
        .map(|_| {
            let x = rng.next_f64() * total;
            let k = cumulative.partition_point(|&c| c < x).min(tris.len() - 1);
            let (inst, p, _) = &tris[k];
            let (mut a, mut b) = (rng.next_f64(), rng.next_f64());
            if a + b > 1.0 {
                (a, b) = (1.0 - a, 1.0 - b);
            }
            let pos = p[0] * (1.0 - a - b) + p[1] * a + p[2] * b;
            let normal = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
            (*inst, pos, normal)
        })
        .collect();
    let sampler = Sampler {
        occluders,
        tolerance,
        area_samples: settings.rays,
    };
    placed
        .par_iter()
        .enumerate()
        .map(|(k, &(instance, position, normal))| {
            let (irradiance, factor) = factor_at(
                &sampler,
                lights,
                position,
                normal,
                SplitMix64::seed_from(&[settings.seed, k as u64]),
            );
            TruthPoint {
                instance,
                position,
                normal,
                irradiance,
                factor,
            }
        })
        .collect()
}

/// The error map's cells: the receivers uniformly subdivided, one truth sample at each
/// cell's centroid.
#[derive(Debug, Clone)]
pub struct TruthGrid {
    pub cells: Vec<TruthPoint>,
    pub corners: Vec<[DVec3; 3]>,
}

/// Subdivides each receiving instance so the map has about `max_cells` cells, shared by
/// area (a large ground gets fine cells even beside a dense asset), then samples the truth at
/// the centroids.
pub fn draw_grid(
    scene: &Scene,
    receivers: &[usize],
    lights: &[Light],
    occluders: &Bvh,
    tolerance: &Tolerance,
    settings: &TruthSettings,
    max_cells: usize,
) -> TruthGrid {
    let area = |i: usize| -> f64 {
        let inst = &scene.instances[i];
        inst.triangles
            .iter()
            .map(|t| {
                let p = t.map(|v| inst.positions[v as usize]);
                (p[1] - p[0]).cross(p[2] - p[0]).length() * 0.5
            })
            .filter(|a| a.is_finite())
            .sum()
    };
    let areas: Vec<f64> = receivers.iter().map(|&i| area(i)).collect();
    let total_area: f64 = areas.iter().sum();
    let mut placed = Vec::new();
    let mut corners = Vec::new();
    for (&i, &a) in receivers.iter().zip(&areas) {
        let inst = &scene.instances[i];
        let budget = if total_area > 0.0 {
            max_cells as f64 * a / total_area
        } else {
            0.0
        };
        let mut level = 0;
        while level < 6 && (inst.triangles.len() * 4usize.pow(level + 1)) as f64 <= budget {
            level += 1;
        }
        let s = subdivide::subdivide(&inst.positions, &inst.triangles, level);
        let pos: Vec<DVec3> = s
            .vertices
            .iter()
            .map(|r| subdivide::eval(&inst.positions, r))
            .collect();
        for t in &s.triangles {
            let p = t.map(|v| pos[v as usize]);
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            if !(n.length() > 0.0) {
                continue;
            }
            placed.push((i, (p[0] + p[1] + p[2]) / 3.0, n.normalize()));
            corners.push(p);
        }
    }
    let sampler = Sampler {
        occluders,
        tolerance,
        area_samples: settings.rays,
    };
    let cells = placed
        .par_iter()
        .enumerate()
        .map(|(k, &(instance, position, normal))| {
            let (irradiance, factor) = factor_at(
                &sampler,
                lights,
                position,
                normal,
                SplitMix64::seed_from(&[settings.seed, 1 << 40, k as u64]),
            );
            TruthPoint {
                instance,
                position,
                normal,
                irradiance,
                factor,
            }
        })
        .collect();
    TruthGrid { cells, corners }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::EpsilonSpec;
    use crate::scene::LightKind;

    /// The 12 triangles of the cube [−h, h]³, wound outward.
    fn cube(h: f64) -> Vec<[DVec3; 3]> {
        let (p, t) = crate::mesh::topology::tests::cube(DVec3::splat(-h), 2.0 * h);
        t.iter().map(|t| t.map(|v| p[v as usize])).collect()
    }

    #[test]
    fn an_emitter_straddling_a_face_lights_its_outer_side() {
        // A 1 × 1 light at height 1 whose centre (x = 0.45) lies behind the plane of the
        // cube's +x face (x = 0.5): the face still sees the part of the light beyond x = 0.5,
        // unoccluded. Taking the side facing the light's centre would look into the cube.
        let light = crate::scene::testutil::downward_area_light(
            LightKind::Rect {
                width: 1.0,
                height: 1.0,
            },
            DVec3::new(0.45, 1.0, 0.0),
        );
        let tris = cube(0.5);
        let bvh = Bvh::build(&tris);
        let tolerance = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 3.0);
        let sampler = Sampler {
            occluders: &bvh,
            tolerance: &tolerance,
            area_samples: 256,
        };
        for normal in [DVec3::X, DVec3::NEG_X] {
            let (irr, factor) = factor_at(
                &sampler,
                std::slice::from_ref(&light),
                DVec3::new(0.5, 0.1, 0.2),
                normal,
                3,
            );
            assert!(irr[0].unoccluded > 0.0);
            assert_eq!(factor, Some(1.0), "normal {normal}: {irr:?}");
        }
    }
}
