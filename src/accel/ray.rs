//! Rays, hits and the ray–triangle test shared by the BVH and brute-force checks.

use glam::DVec3;

/// A ray `origin + t · dir`. `dir` need not be unit length (`t` is in units of `dir`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub dir: DVec3,
    /// `1 / dir` per component (±∞ for zero components), for callers' slab tests. (The BVH
    /// derives it from `dir` itself.)
    pub inv_dir: DVec3,
}

impl Ray {
    pub fn new(origin: DVec3, dir: DVec3) -> Ray {
        Ray {
            origin,
            dir,
            inv_dir: DVec3::ONE / dir,
        }
    }

    /// The point at parameter `t`.
    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + self.dir * t
    }

    /// Origin and direction are finite (queries with other rays hit nothing).
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.origin.is_finite() && self.dir.is_finite()
    }
}

/// A ray–triangle intersection: `t` along the ray, `prim` the triangle's index in the slice
/// the BVH was built from, `(u, v)` barycentric coordinates of the hit point
/// `(1 − u − v)·v0 + u·v1 + v·v2` (may be very slightly outside `[0, 1]`, see
/// [`BARY_EPS`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f64,
    pub prim: u32,
    pub u: f64,
    pub v: f64,
}

/// Edges are inclusive with a relative band: a ray hits a triangle when its barycentric
/// coordinates are all ≥ `−BARY_EPS`. The band (about 10⁻⁹ of the triangle's size) is far
/// above f64 rounding error of the test, so a ray through an edge or a vertex shared by
/// triangles always hits at least one of them (no leaks between neighbours), and far below
/// anything visible.
pub const BARY_EPS: f64 = 1e-9;

/// A triangle is degenerate, and never hit, when it is not finite or its edge vectors are
/// parallel to within rounding: `|e1 × e2| ≤ DEGENERATE_SIN · |e1| · |e2|`.
pub const DEGENERATE_SIN: f64 = 4.0 * f64::EPSILON;

/// `e1 = v1 − v0`, `e2 = v2 − v0` (the form the triangle test takes).
#[inline]
pub(crate) fn edges(tri: &[DVec3; 3]) -> (DVec3, DVec3) {
    (tri[1] - tri[0], tri[2] - tri[0])
}

/// See [`DEGENERATE_SIN`].
#[inline]
pub(crate) fn is_degenerate_edges(v0: DVec3, e1: DVec3, e2: DVec3) -> bool {
    if !(v0.is_finite() && e1.is_finite() && e2.is_finite()) {
        return true;
    }
    let c = e1.cross(e2).length_squared();
    let s = DEGENERATE_SIN * DEGENERATE_SIN * e1.length_squared() * e2.length_squared();
    // Not `c > s` (NaN counts as degenerate).
    c.partial_cmp(&s) != Some(std::cmp::Ordering::Greater)
}

/// The triangle is degenerate (never hit): not finite, or collinear to within rounding.
pub fn is_degenerate(tri: &[DVec3; 3]) -> bool {
    let (e1, e2) = edges(tri);
    is_degenerate_edges(tri[0], e1, e2)
}

/// `L` triangles in structure-of-arrays form: `v0[axis][lane]`, `e1 = v1 − v0`,
/// `e2 = v2 − v0`. Unused lanes hold NaN (never hit).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub(crate) struct Packet<const L: usize> {
    pub v0: [[f64; L]; 3],
    pub e1: [[f64; L]; 3],
    pub e2: [[f64; L]; 3],
}

impl<const L: usize> Packet<L> {
    pub const EMPTY: Packet<L> = Packet {
        v0: [[f64::NAN; L]; 3],
        e1: [[f64::NAN; L]; 3],
        e2: [[f64::NAN; L]; 3],
    };

    pub fn set(&mut self, lane: usize, tri: &[DVec3; 3]) {
        let (e1, e2) = edges(tri);
        for a in 0..3 {
            self.v0[a][lane] = tri[0][a];
            self.e1[a][lane] = e1[a];
            self.e2[a][lane] = e2[a];
        }
    }
}

/// Per-lane results of [`moller_trumbore`]: lanes hit (bit `l`), and for them `t` and the
/// barycentric numerators with the determinant (`u = un / det_abs`, `v = vn / det_abs`).
pub(crate) struct PacketHits<const L: usize> {
    pub mask: u32,
    pub t: [f64; L],
    pub un: [f64; L],
    pub vn: [f64; L],
    pub det_abs: [f64; L],
}

impl<const L: usize> PacketHits<L> {
    /// `(u, v)` of lane `l`.
    #[inline(always)]
    pub fn uv(&self, l: usize) -> (f64, f64) {
        let inv = 1.0 / self.det_abs[l];
        (self.un[l] * inv, self.vn[l] * inv)
    }
}

/// Möller–Trumbore in f64 on `L` triangles at once (the lanes are independent and evaluated
/// with exactly the same operations, so any `L` gives bit-identical per-triangle results):
/// both sides, inclusive edges with the [`BARY_EPS`] band, hits with `t_min < t < t_max`.
/// Degenerate triangles must be filtered by the caller (NaN lanes never hit).
#[inline(always)]
pub(crate) fn moller_trumbore<const L: usize>(
    o: &[f64; 3],
    d: &[f64; 3],
    tri: &Packet<L>,
    t_min: f64,
    t_max: f64,
) -> PacketHits<L> {
    let [v0x, v0y, v0z] = &tri.v0;
    let [e1x, e1y, e1z] = &tri.e1;
    let [e2x, e2y, e2z] = &tri.e2;
    let mut inside = [false; L];
    let mut tq = [0f64; L];
    let mut det = [0f64; L];
    let mut det_abs = [0f64; L];
    let mut un = [0f64; L];
    let mut vn = [0f64; L];
    for l in 0..L {
        // p = d × e2, det = e1 · p, s = o − v0, q = s × e1 (the expressions of glam's
        // `cross` and `dot`).
        let px = d[1] * e2z[l] - e2y[l] * d[2];
        let py = d[2] * e2x[l] - e2z[l] * d[0];
        let pz = d[0] * e2y[l] - e2x[l] * d[1];
        det[l] = e1x[l] * px + e1y[l] * py + e1z[l] * pz;
        let sx = o[0] - v0x[l];
        let sy = o[1] - v0y[l];
        let sz = o[2] - v0z[l];
        let qx = sy * e1z[l] - e1y[l] * sz;
        let qy = sz * e1x[l] - e1z[l] * sx;
        let qz = sx * e1y[l] - e1x[l] * sy;
        // Multiplying by ±1 is exact: the values of negating when det < 0, without a branch.
        let sign = 1f64.copysign(det[l]);
        det_abs[l] = det[l] * sign;
        un[l] = (sx * px + sy * py + sz * pz) * sign;
        vn[l] = (d[0] * qx + d[1] * qy + d[2] * qz) * sign;
        let lo = -BARY_EPS * det_abs[l];
        let hi = det_abs[l] + BARY_EPS * det_abs[l];
        // Non-short-circuit, and written so that NaN fails.
        inside[l] = (det_abs[l] > 0.0) & (un[l] >= lo) & (vn[l] >= lo) & (un[l] + vn[l] <= hi);
        tq[l] = e2x[l] * qx + e2y[l] * qy + e2z[l] * qz;
    }
    let mut mask = 0;
    for (l, &i) in inside.iter().enumerate() {
        mask |= (i as u32) << l;
    }
    let mut t = [0f64; L];
    if mask != 0 {
        for l in 0..L {
            t[l] = tq[l] / det[l];
        }
        mask = 0;
        for l in 0..L {
            mask |= ((inside[l] & (t[l] > t_min) & (t[l] < t_max)) as u32) << l;
        }
    }
    PacketHits {
        mask,
        t,
        un,
        vn,
        det_abs,
    }
}

/// The ray–triangle test the BVH uses, for one triangle: `(t, u, v)` of a hit with
/// `t_min < t < t_max`, or `None` (always `None` for degenerate triangles and non-finite rays).
/// Gives bit-identical results to the BVH queries.
pub fn intersect_triangle(
    ray: &Ray,
    tri: &[DVec3; 3],
    t_min: f64,
    t_max: f64,
) -> Option<(f64, f64, f64)> {
    if !ray.is_finite() || is_degenerate(tri) {
        return None;
    }
    let mut p = Packet::<1>::EMPTY;
    p.set(0, tri);
    let h = moller_trumbore(
        &ray.origin.to_array(),
        &ray.dir.to_array(),
        &p,
        t_min,
        t_max,
    );
    if h.mask == 0 {
        return None;
    }
    let (u, v) = h.uv(0);
    Some((h.t[0], u, v))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRI: [DVec3; 3] = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
    ];

    #[test]
    fn hits_both_sides_with_barycentrics() {
        let r = Ray::new(DVec3::new(0.25, 0.5, 2.0), DVec3::new(0.0, 0.0, -1.0));
        let (t, u, v) = intersect_triangle(&r, &TRI, 0.0, 10.0).unwrap();
        assert_eq!((t, u, v), (2.0, 0.25, 0.5));
        let r = Ray::new(DVec3::new(0.25, 0.5, -2.0), DVec3::new(0.0, 0.0, 2.0));
        let (t, _, _) = intersect_triangle(&r, &TRI, 0.0, 10.0).unwrap();
        assert_eq!(t, 1.0);
        // Interval is open.
        assert!(intersect_triangle(&r, &TRI, 0.0, 1.0).is_none());
        assert!(intersect_triangle(&r, &TRI, 1.0, 2.0).is_none());
    }

    #[test]
    fn misses_outside_and_parallel() {
        let r = Ray::new(DVec3::new(0.6, 0.6, 1.0), DVec3::new(0.0, 0.0, -1.0));
        assert!(intersect_triangle(&r, &TRI, 0.0, 10.0).is_none());
        let r = Ray::new(DVec3::new(-1.0, 0.2, 0.0), DVec3::new(1.0, 0.0, 0.0));
        assert!(intersect_triangle(&r, &TRI, 0.0, 10.0).is_none());
        let r = Ray::new(DVec3::new(0.2, 0.2, 1.0), DVec3::new(f64::NAN, 0.0, -1.0));
        assert!(intersect_triangle(&r, &TRI, 0.0, 10.0).is_none());
    }

    #[test]
    fn degenerate() {
        assert!(is_degenerate(&[DVec3::ZERO, DVec3::ONE, DVec3::ONE * 2.0]));
        assert!(is_degenerate(&[DVec3::ZERO, DVec3::ZERO, DVec3::X]));
        assert!(is_degenerate(&[
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(f64::INFINITY, 0.0, 1.0)
        ]));
        assert!(!is_degenerate(&TRI));
        let r = Ray::new(DVec3::new(0.5, 0.5, 1.0), DVec3::new(0.0, 0.0, -1.0));
        let d = [DVec3::ZERO, DVec3::ONE, DVec3::ONE * 2.0];
        assert!(intersect_triangle(&r, &d, 0.0, 10.0).is_none());
    }

    #[test]
    fn edges_and_vertices_are_inclusive() {
        let down = DVec3::new(0.0, 0.0, -1.0);
        for p in [
            DVec3::new(0.5, 0.0, 1.0),
            DVec3::new(0.0, 0.5, 1.0),
            DVec3::new(0.5, 0.5, 1.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(1.0, 0.0, 1.0),
        ] {
            assert!(intersect_triangle(&Ray::new(p, down), &TRI, 0.0, 10.0).is_some());
        }
    }
}
