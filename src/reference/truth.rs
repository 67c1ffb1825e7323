//! Measuring a bake against the ground truth: random points on the baked receivers, the
//! baked value interpolated there, and the sampled visibility computed independently.

use glam::DVec3;
use serde::Serialize;

use super::{Irradiance, ReceiverPoint, Sampler};
use crate::accel::Bvh;
use crate::baked::BakedPrimitive;
use crate::geom::rng::SplitMix64;
use crate::geom::Tolerance;
use crate::scene::{Light, Scene};

#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ErrorReport {
    pub points: usize,
    /// Points the light cannot reach even unoccluded (outside a spot cone, behind an area
    /// light, edge-on): their value is a convention, not a measurement, so they are left out.
    pub unlit_points: usize,
    pub mean_abs_error: f64,
    pub p95_abs_error: f64,
    pub max_abs_error: f64,
    /// Hard lights: points whose baked value is on the wrong side of ½, among points with
    /// no boundary within `guard` (so the answer there is unambiguous).
    pub misclassified_far: usize,
    pub far_points: usize,
    /// Fraction of points (by area) whose baked value is on the wrong side of ½.
    pub misclassified_area: f64,
}

/// The truth's irradiance from `light` at a point of a surface of unit normal `normal`
/// whose orientation is not trusted (the measuring stick must not depend on the output's
/// winding): a two-sided point, as [`Sampler::irradiance`] treats it (a hard light seen from
/// the side facing it; of an area light, the side that sees more, as the analytic shading
/// takes it). The sampled bake uses the same rule on two-sided receivers.
pub fn truth_irradiance(
    sampler: &Sampler,
    position: DVec3,
    normal: DVec3,
    light: &Light,
    seed: u64,
) -> (Irradiance, bool) {
    let point = ReceiverPoint {
        position,
        normal,
        oriented: false,
    };
    sampler.irradiance(&point, light, seed)
}

/// Compares `baked` with the truth at `n` points drawn by area over the baked triangles
/// (seed fixed), for light `light` (index into `lights`). `guard` is the distance within
/// which a point is "near a boundary" (probed on three circles, of radius `guard` and 1/2
/// and 1/4 of it, in the triangle's plane).
#[allow(clippy::too_many_arguments)]
pub fn compare(
    scene: &Scene,
    baked: &[BakedPrimitive],
    lights: &[Light],
    light: usize,
    occluders: &Bvh,
    tolerance: &Tolerance,
    samples: u32,
    n: usize,
    guard: f64,
    seed: u64,
) -> ErrorReport {
    // Every baked triangle with its world corners and corner values.
    let mut tris: Vec<([DVec3; 3], [f64; 3], f64)> = Vec::new();
    let mut total_area = 0.0;
    for b in baked {
        let inst = &scene.instances[b.instance];
        let (verts, triangles) = b.geometry.mesh(&inst.triangles);
        for t in triangles {
            let p = t.map(|v| super::subdivide::eval(&inst.positions, &verts[v as usize]));
            let area = (p[1] - p[0]).cross(p[2] - p[0]).length() * 0.5;
            if area <= 0.0 {
                continue;
            }
            let v = t.map(|v| b.visibility[v as usize * b.light_count + light] as f64);
            total_area += area;
            tris.push((p, v, total_area));
        }
    }
    let mut report = ErrorReport::default();
    if tris.is_empty() {
        return report;
    }
    let sampler = Sampler {
        occluders,
        tolerance,
        area_samples: samples,
    };
    let the_light = &lights[light];
    let mut rng = SplitMix64::new(seed);
    let mut errors = Vec::with_capacity(n);
    let mut wrong = 0usize;
    for k in 0..n {
        let x = rng.next_f64() * total_area;
        let i = tris.partition_point(|t| t.2 < x).min(tris.len() - 1);
        let (p, v, _) = &tris[i];
        let (mut a, mut b) = (rng.next_f64(), rng.next_f64());
        if a + b > 1.0 {
            (a, b) = (1.0 - a, 1.0 - b);
        }
        let w = [1.0 - a - b, a, b];
        let pos = p[0] * w[0] + p[1] * w[1] + p[2] * w[2];
        let baked_value = v[0] * w[0] + v[1] * w[1] + v[2] * w[2];
        let normal = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
        let irradiance_at = |q: DVec3| {
            let seed = SplitMix64::seed_from(&[seed, k as u64]);
            truth_irradiance(&sampler, q, normal, the_light, seed)
        };
        let at = |q: DVec3| {
            let (irr, away) = irradiance_at(q);
            irr.visibility(away)
        };
        let (irr, away) = irradiance_at(pos);
        if irr.unoccluded <= 0.0 {
            report.unlit_points += 1;
            continue;
        }
        let truth = irr.visibility(away);
        let err = (baked_value - truth).abs();
        if the_light.kind.is_area()
            && err > 0.25
            && std::env::var_os("EPSBAKE_DEBUG_TRUTH").is_some()
        {
            eprintln!("area light error {err} at {pos} (+origin {}): baked {baked_value} truth {truth} normal {normal}", scene.origin);
        }
        errors.push(err);
        let misclassified = (baked_value >= 0.5) != (truth >= 0.5);
        wrong += misclassified as usize;
        if !the_light.kind.is_area() {
            let (t1, t2) = normal.any_orthonormal_pair();
            // A face edge-on to the light (within the guard over its size) is a terminator:
            // either answer is right there.
            let toward = match the_light.kind {
                crate::scene::LightKind::Directional => -the_light.direction,
                _ => (the_light.position - pos).normalize_or_zero(),
            };
            let grazing = normal.dot(toward).abs()
                * (p[1] - p[0]).length().max((p[2] - p[0]).length())
                <= guard;
            // Probed on three rings (guard / 4, / 2, 1), 8 points each: on a sliver narrower
            // than the guard the outer ring leaves the surface (inside a closed mesh: all
            // shadow) and alone misses a boundary crossing the sliver beside the point
            // (cactus_short at ε_rel 1e-3: 3 points 0.06–0.34ε from one counted far).
            let near = grazing
                || [0.25, 0.5, 1.0].iter().any(|&r| {
                    (0..8).any(|j| {
                        let phi = j as f64 * std::f64::consts::FRAC_PI_4;
                        let q = pos + (t1 * phi.cos() + t2 * phi.sin()) * (r * guard);
                        (at(q) >= 0.5) != (truth >= 0.5)
                    })
                });
            if !near && misclassified && std::env::var_os("EPSBAKE_DEBUG_TRUTH").is_some() {
                eprintln!("misclassified at {pos} (+origin {}): baked {baked_value} truth {truth} normal {normal}", scene.origin);
            }
            if !near {
                report.far_points += 1;
                report.misclassified_far += misclassified as usize;
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let m = errors.len();
    report.points = m;
    if m == 0 {
        return report;
    }
    report.mean_abs_error = errors.iter().sum::<f64>() / m as f64;
    report.p95_abs_error = errors[(m * 95 / 100).min(m - 1)];
    report.max_abs_error = errors[m - 1];
    report.misclassified_area = wrong as f64 / m as f64;
    report
}
