//! Point visibility by ray casting: the ground truth the analytic bake is measured against,
//! and the per-vertex sampled bake users would otherwise run.
//!
//! The value for a point and a light is occluded ÷ unoccluded direct irradiance: one ray for
//! directional, point and spot lights, N stratified rays over an area light weighted by the
//! emitter's and receiver's cosines over distance².

use glam::DVec3;

use crate::accel::{Bvh, Ray};
use crate::geom::rng::SplitMix64;
use crate::geom::Tolerance;
use crate::scene::{Light, LightKind};

/// A point on a receiver.
#[derive(Debug, Clone, Copy)]
pub struct ReceiverPoint {
    pub position: DVec3,
    /// Unit normal; outward for a closed component (or as wound, with `--one-sided`).
    pub normal: DVec3,
    /// The normal is trusted: the side it points away from is the receiver's own inside
    /// (closed, consistently wound component, or `--one-sided`). Otherwise the surface is a
    /// two-sided sheet, lit from whichever side faces the light.
    pub oriented: bool,
}

/// Relative irradiance at a point from one light, with and without occluders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Irradiance {
    pub occluded: f64,
    pub unoccluded: f64,
    /// Shadow rays cast for it.
    pub rays: u64,
}

impl Irradiance {
    pub const NONE: Irradiance = Irradiance {
        occluded: 0.0,
        unoccluded: 0.0,
        rays: 0,
    };

    /// The shadow value in [0, 1]. Where no light arrives even unoccluded: 0 on an oriented
    /// surface facing away (its own body blocks the light), 1 elsewhere (outside a spot cone,
    /// beyond range, behind an area light: nothing to shadow).
    pub fn visibility(&self, oriented_facing_away: bool) -> f64 {
        if self.unoccluded > 0.0 {
            (self.occluded / self.unoccluded).clamp(0.0, 1.0)
        } else if oriented_facing_away {
            0.0
        } else {
            1.0
        }
    }
}

/// What a sampler needs besides the point and the light.
pub struct Sampler<'a> {
    pub occluders: &'a Bvh,
    pub tolerance: &'a Tolerance,
    /// Rays per point for area lights.
    pub area_samples: u32,
}

/// The light's luminance weight (for combining lights into one factor).
pub fn luminance(light: &Light) -> f64 {
    (0.2126 * light.color.x + 0.7152 * light.color.y + 0.0722 * light.color.z) * light.intensity
}

impl Sampler<'_> {
    /// Visibility of `light` from `point`, and whether the point faces away on an oriented
    /// surface. `seed` fixes the area-light samples for this point.
    ///
    /// A two-sided (not oriented) point is lit from the side facing a hard light; an area
    /// light can straddle the surface's plane, so both sides are sampled and the one that
    /// sees more of it, by visible fraction, is taken: the rule of the analytic shading
    /// ([`crate::shade::soft`]) and of the truth, so that comparing them measures sampling
    /// error, not a different choice of side. The side facing away from all of the emitter
    /// casts no rays.
    pub fn irradiance(
        &self,
        point: &ReceiverPoint,
        light: &Light,
        seed: u64,
    ) -> (Irradiance, bool) {
        if !point.oriented && light.kind.is_area() {
            let [a, b] = [point.normal, -point.normal].map(|normal| {
                let side = ReceiverPoint {
                    normal,
                    oriented: true,
                    ..*point
                };
                self.irradiance(&side, light, seed).0
            });
            let pick = match (a.unoccluded > 0.0, b.unoccluded > 0.0) {
                (true, true) if b.visibility(false) > a.visibility(false) => b,
                (false, true) => b,
                (true, _) => a,
                (false, false) => Irradiance::NONE,
            };
            let rays = a.rays + b.rays;
            return (Irradiance { rays, ..pick }, false);
        }
        let toward_light = match light.kind {
            LightKind::Directional | LightKind::SoftSun { .. } => -light.direction,
            _ => (light.position - point.position).normalize_or_zero(),
        };
        let facing = point.normal.dot(toward_light);
        let side = if point.oriented || facing >= 0.0 {
            point.normal
        } else {
            -point.normal
        };
        let facing_away = point.oriented && facing <= 0.0;
        if facing_away && !light.kind.is_area() {
            return (Irradiance::NONE, true);
        }
        let origin = point.position + side * self.tolerance.ray_offset;
        let irr = match light.kind {
            LightKind::Directional => {
                let cos = side.dot(toward_light).max(0.0);
                self.hard(origin, toward_light, f64::INFINITY, cos)
            }
            LightKind::Point | LightKind::Spot { .. } => {
                let to = light.position - origin;
                let d = to.length();
                if d <= self.tolerance.ray_offset {
                    return (Irradiance::NONE, facing_away);
                }
                let dir = to / d;
                let e = side.dot(dir).max(0.0) * punctual_attenuation(light, -dir, d) / (d * d);
                self.hard(origin, dir, d - self.tolerance.ray_offset, e)
            }
            LightKind::Rect { .. } | LightKind::Disk { .. } | LightKind::Polygon => {
                self.area(origin, side, light, seed)
            }
            LightKind::SoftSun { angular_diameter } => {
                self.sun_disk(origin, side, light, angular_diameter, seed)
            }
        };
        (irr, facing_away)
    }

    fn hard(&self, origin: DVec3, dir: DVec3, t_max: f64, unoccluded: f64) -> Irradiance {
        if unoccluded <= 0.0 {
            return Irradiance::NONE;
        }
        let ray = Ray::new(origin, dir);
        let blocked = self
            .occluders
            .any_hit(&ray, self.tolerance.ray_offset, t_max);
        Irradiance {
            occluded: if blocked { 0.0 } else { unoccluded },
            unoccluded,
            rays: 1,
        }
    }

    /// A soft sun: stratified directions uniform in solid angle over its cone, each weighted
    /// by the receiver's cosine; divided by the cone's solid angle, so that unoccluded it
    /// gives what a hard sun gives.
    fn sun_disk(
        &self,
        origin: DVec3,
        normal: DVec3,
        light: &Light,
        angular_diameter: f64,
        seed: u64,
    ) -> Irradiance {
        let n = self.area_samples.max(1) as usize;
        let rows = (n as f64).sqrt().floor().max(1.0) as usize;
        let cols = n.div_ceil(rows);
        let mut rng = SplitMix64::new(seed);
        let axis = -light.direction;
        let (t1, t2) = axis.any_orthonormal_pair();
        let cos_max = (angular_diameter * 0.5).cos();
        let mut irr = Irradiance::NONE;
        for k in 0..n {
            let (r, c) = (k / cols, k % cols);
            let u = (c as f64 + rng.next_f64()) / cols as f64;
            let v = (r as f64 + rng.next_f64()) / rows as f64;
            let cos_t = 1.0 - u * (1.0 - cos_max);
            let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
            let phi = std::f64::consts::TAU * v;
            let dir = axis * cos_t + (t1 * phi.cos() + t2 * phi.sin()) * sin_t;
            let w = normal.dot(dir);
            if w <= 0.0 {
                continue;
            }
            irr.unoccluded += w;
            irr.rays += 1;
            if !self.occluders.any_hit(
                &Ray::new(origin, dir),
                self.tolerance.ray_offset,
                f64::INFINITY,
            ) {
                irr.occluded += w;
            }
        }
        irr.occluded /= n as f64;
        irr.unoccluded /= n as f64;
        irr
    }

    fn area(&self, origin: DVec3, normal: DVec3, light: &Light, seed: u64) -> Irradiance {
        let n = self.area_samples.max(1) as usize;
        let rows = (n as f64).sqrt().floor().max(1.0) as usize;
        let cols = n.div_ceil(rows);
        let mut rng = SplitMix64::new(seed);
        let mut irr = Irradiance::NONE;
        let fan = (light.kind == LightKind::Polygon).then(|| PolygonSampler::new(&light.polygon));
        for k in 0..n {
            let (r, c) = (k / cols, k % cols);
            let u = (c as f64 + rng.next_f64()) / cols as f64;
            let v = (r as f64 + rng.next_f64()) / rows as f64;
            let y = match &fan {
                Some(f) => f.point(u, v),
                None => area_point(light, u, v),
            };
            let to = y - origin;
            let d2 = to.length_squared();
            if d2 <= 0.0 {
                continue;
            }
            let d = d2.sqrt();
            let dir = to / d;
            let cos_emitter = (-dir).dot(light.direction);
            let cos_receiver = normal.dot(dir);
            if cos_emitter <= 0.0 || cos_receiver <= 0.0 {
                continue;
            }
            let w = cos_emitter * cos_receiver / d2;
            irr.unoccluded += w;
            irr.rays += 1;
            let ray = Ray::new(origin, dir);
            if !self.occluders.any_hit(
                &ray,
                self.tolerance.ray_offset,
                d - self.tolerance.ray_offset,
            ) {
                irr.occluded += w;
            }
        }
        // Monte Carlo estimate of ∫ cosθe cosθr / d² dA over the emitter: radiance × this is
        // the irradiance.
        let scale = emitter_area(light) / n as f64;
        irr.occluded *= scale;
        irr.unoccluded *= scale;
        irr
    }
}

/// A point on an area light from (u, v) ∈ [0, 1)²: uniform over the rectangle, and over the
/// disk by the concentric (area-preserving) map.
pub fn area_point(light: &Light, u: f64, v: f64) -> DVec3 {
    match light.kind {
        LightKind::Rect { width, height } => {
            light.position
                + light.x_axis * ((u - 0.5) * width)
                + light.y_axis * ((v - 0.5) * height)
        }
        LightKind::Disk { diameter } => {
            let (a, b) = (2.0 * u - 1.0, 2.0 * v - 1.0);
            let (r, phi) = if a == 0.0 && b == 0.0 {
                (0.0, 0.0)
            } else if a.abs() > b.abs() {
                (a, std::f64::consts::FRAC_PI_4 * (b / a))
            } else {
                (
                    b,
                    std::f64::consts::FRAC_PI_2 - std::f64::consts::FRAC_PI_4 * (a / b),
                )
            };
            let r = r * diameter * 0.5;
            light.position + light.x_axis * (r * phi.cos()) + light.y_axis * (r * phi.sin())
        }
        _ => light.position,
    }
}

/// Uniform points on a planar polygon: its triangles (ear clipping), one chosen by area.
struct PolygonSampler {
    triangles: Vec<[DVec3; 3]>,
    /// Cumulative areas, normalized to end at 1.
    cdf: Vec<f64>,
}

impl PolygonSampler {
    fn new(corners: &[DVec3]) -> PolygonSampler {
        let triangles = polygon_triangles(corners);
        let mut cdf = Vec::with_capacity(triangles.len());
        let mut total = 0.0;
        for t in &triangles {
            total += (t[1] - t[0]).cross(t[2] - t[0]).length() * 0.5;
            cdf.push(total);
        }
        if total > 0.0 {
            cdf.iter_mut().for_each(|c| *c /= total);
        }
        PolygonSampler { triangles, cdf }
    }

    /// The point for (u, v) ∈ [0, 1)²: u picks the triangle and is rescaled within it.
    fn point(&self, u: f64, v: f64) -> DVec3 {
        let Some(last) = self.triangles.len().checked_sub(1) else {
            return DVec3::ZERO;
        };
        let i = self.cdf.partition_point(|&c| c <= u).min(last);
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        let w = self.cdf[i] - lo;
        let s = if w > 0.0 {
            ((u - lo) / w).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let t = &self.triangles[i];
        let r = s.sqrt();
        t[0] * (1.0 - r) + t[1] * (r * (1.0 - v)) + t[2] * (r * v)
    }
}

/// The triangles of a planar polygon (ear clipping in its own plane).
pub fn polygon_triangles(corners: &[DVec3]) -> Vec<[DVec3; 3]> {
    if corners.len() < 3 {
        return Vec::new();
    }
    let mut normal = DVec3::ZERO;
    for i in 0..corners.len() {
        normal += corners[i].cross(corners[(i + 1) % corners.len()]);
    }
    let (a, b) = normal.normalize_or_zero().any_orthonormal_pair();
    let flat: Vec<glam::DVec2> = corners
        .iter()
        .map(|p| glam::DVec2::new(p.dot(a), p.dot(b)))
        .collect();
    crate::geom::polygon::triangulate(&flat)
        .into_iter()
        .map(|t| t.map(|i| corners[i]))
        .collect()
}

pub fn emitter_area(light: &Light) -> f64 {
    match light.kind {
        LightKind::Polygon => polygon_triangles(&light.polygon)
            .iter()
            .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).length() * 0.5)
            .sum(),
        LightKind::Rect { width, height } => width * height,
        LightKind::Disk { diameter } => std::f64::consts::PI * diameter * diameter * 0.25,
        _ => 0.0,
    }
}

/// `KHR_lights_punctual` range window and spot cone falloff at distance `d` along the unit
/// direction `from_light` (light → point).
fn punctual_attenuation(light: &Light, from_light: DVec3, d: f64) -> f64 {
    let range = match light.range {
        Some(r) if r > 0.0 => (1.0 - (d / r).powi(4)).clamp(0.0, 1.0),
        _ => 1.0,
    };
    let cone = match light.kind {
        LightKind::Spot {
            inner_cone,
            outer_cone,
        } => {
            let cd = from_light.dot(light.direction);
            let (ci, co) = (inner_cone.cos(), outer_cone.cos());
            if ci - co > 0.0 {
                ((cd - co) / (ci - co)).clamp(0.0, 1.0).powi(2)
            } else if cd >= co {
                1.0
            } else {
                0.0
            }
        }
        _ => 1.0,
    };
    range * cone
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::tolerance::EpsilonSpec;
    use crate::reference::truth::truth_irradiance;

    /// A two-sided sheet at the origin (normal +Z) beside a vertical 1 × 1 emitter that
    /// straddles its plane, its centre below it; a ledge just below the sheet hides the lower
    /// part of the emitter. The side facing the emitter's centre (−Z) sees almost nothing,
    /// the upper side sees its part of the emitter whole.
    #[test]
    fn a_two_sided_point_takes_the_side_that_sees_more_of_an_area_light() {
        let light = Light {
            name: "straddling".into(),
            source: crate::scene::LightSource::CommandLine,
            kind: LightKind::Rect {
                width: 1.0,
                height: 1.0,
            },
            color: DVec3::ONE,
            intensity: 1.0,
            position: DVec3::new(1.0, 0.0, -0.2),
            direction: DVec3::NEG_X,
            x_axis: DVec3::Y,
            y_axis: DVec3::Z,
            range: None,
            polygon: Vec::new(),
        };
        let (z, x0, x1) = (-0.01, 0.01, 0.95);
        let ledge = [
            [
                DVec3::new(x0, -2.0, z),
                DVec3::new(x1, -2.0, z),
                DVec3::new(x1, 2.0, z),
            ],
            [
                DVec3::new(x0, -2.0, z),
                DVec3::new(x1, 2.0, z),
                DVec3::new(x0, 2.0, z),
            ],
        ];
        let bvh = Bvh::build(&ledge);
        let tolerance = Tolerance::resolve(EpsilonSpec::Relative(1e-4), 3.0);
        let sampler = Sampler {
            occluders: &bvh,
            tolerance: &tolerance,
            area_samples: 1024,
        };
        let at = |normal: DVec3, oriented: bool| ReceiverPoint {
            position: DVec3::ZERO,
            normal,
            oriented,
        };
        let seed = 11;
        let (below, _) = sampler.irradiance(&at(DVec3::NEG_Z, true), &light, seed);
        let (above, _) = sampler.irradiance(&at(DVec3::Z, true), &light, seed);
        assert!(below.visibility(false) < 0.05, "{below:?}");
        assert!(above.visibility(false) > 0.99, "{above:?}");
        // Either way the sheet's normal points, the upper side is taken, and the truth takes
        // the same value.
        for normal in [DVec3::Z, DVec3::NEG_Z] {
            let (two_sided, away) = sampler.irradiance(&at(normal, false), &light, seed);
            assert!(!away);
            assert_eq!(two_sided.occluded, above.occluded);
            assert_eq!(two_sided.unoccluded, above.unoccluded);
            let (truth, _) = truth_irradiance(&sampler, DVec3::ZERO, normal, &light, seed);
            assert_eq!(truth.visibility(false), two_sided.visibility(false));
        }
    }
}
