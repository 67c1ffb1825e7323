//! The baked value at an arbitrary point of a receiver: the baked triangle of the same
//! instance that contains it (nearest, for rounding), its corner values interpolated.

use glam::DVec3;

use crate::accel::Bvh;
use crate::baked::BakedPrimitive;
use crate::reference::subdivide;
use crate::scene::Scene;

pub struct BakedLocator {
    /// World corners, corner values (the combined factor), owning instance.
    triangles: Vec<([DVec3; 3], [f64; 3], usize)>,
    bvh: Bvh,
    /// Half-size of the query box: far above rounding, far below any feature.
    reach: f64,
}

impl BakedLocator {
    pub fn new(scene: &Scene, baked: &[BakedPrimitive]) -> BakedLocator {
        let mut triangles = Vec::new();
        for b in baked {
            let inst = &scene.instances[b.instance];
            let (verts, tris) = b.geometry.mesh(&inst.triangles);
            for t in tris {
                let p = t.map(|v| subdivide::eval(&inst.positions, &verts[v as usize]));
                let v = t.map(|v| b.factor[v as usize] as f64);
                triangles.push((p, v, b.instance));
            }
        }
        let corners: Vec<[DVec3; 3]> = triangles.iter().map(|t| t.0).collect();
        BakedLocator {
            bvh: Bvh::build(&corners),
            triangles,
            reach: scene.bounds.diagonal().max(1e-300) * 1e-7,
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The baked value at `p` on `instance`; `None` if no baked triangle of that instance
    /// is within reach (the point is not on the baked surface).
    pub fn value_at(&self, instance: usize, p: DVec3) -> Option<f64> {
        let mut best: Option<(f64, f64)> = None;
        for reach in [self.reach, self.reach * 1e3] {
            let query = crate::geom::Aabb {
                min: p - DVec3::splat(reach),
                max: p + DVec3::splat(reach),
            };
            self.bvh.query_aabb(&query, |k| {
                let (corners, values, owner) = &self.triangles[k as usize];
                if *owner != instance {
                    return;
                }
                let (q, w) = closest_point(p, corners);
                let d = (q - p).length_squared();
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, w[0] * values[0] + w[1] * values[1] + w[2] * values[2]));
                }
            });
            if let Some((_, v)) = best {
                return Some(v);
            }
        }
        None
    }
}

/// The point of triangle `t` closest to `p`, and its barycentric weights (Ericson,
/// Real-Time Collision Detection, 5.1.5).
fn closest_point(p: DVec3, t: &[DVec3; 3]) -> (DVec3, [f64; 3]) {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_inside_and_outside() {
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let (q, w) = closest_point(DVec3::new(0.25, 0.25, 1.0), &t);
        assert!((q - DVec3::new(0.25, 0.25, 0.0)).length() < 1e-15);
        assert!((w[0] - 0.5).abs() < 1e-15 && (w[1] - 0.25).abs() < 1e-15);
        let (q, _) = closest_point(DVec3::new(2.0, -1.0, 0.0), &t);
        assert_eq!(q, DVec3::X);
    }
}
