//! Plane polygons for the soft-shadow stage: orientation, clipping by half-planes (convex
//! clippers only; the boolean operations of general polygons are `i_overlay`'s), ear-clipping
//! triangulation, and the closed-form irradiance of a Lambertian polygon.

use glam::{DVec2, DVec3};

/// The polygon's area, counter-clockwise positive.
pub fn signed_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    let mut s = 0.0;
    for i in 0..n {
        s += poly[i].perp_dot(poly[(i + 1) % n]);
    }
    s * 0.5
}

/// The part of `poly` where `f(p) ≥ 0` for the affine function `f` (Sutherland–Hodgman
/// against one half-plane; a non-convex input may come out with zero-width bridges, which
/// contribute nothing to areas or to [`lambert`]).
pub fn clip_half_plane(poly: &[DVec2], f: impl Fn(DVec2) -> f64) -> Vec<DVec2> {
    clip_where_nonnegative(poly, f)
}

/// `poly` clipped to the axis-aligned box `[lo, hi]`.
pub fn clip_box(poly: &[DVec2], lo: DVec2, hi: DVec2) -> Vec<DVec2> {
    let p = clip_half_plane(poly, |p| p.x - lo.x);
    let p = clip_half_plane(&p, |p| hi.x - p.x);
    let p = clip_half_plane(&p, |p| p.y - lo.y);
    clip_half_plane(&p, |p| hi.y - p.y)
}

/// The part of the 3-D polygon `poly` where `f(p) ≥ 0`.
pub fn clip_half_space(poly: &[DVec3], f: impl Fn(DVec3) -> f64) -> Vec<DVec3> {
    clip_where_nonnegative(poly, f)
}

/// Sutherland–Hodgman against `f ≥ 0`, for 2-D and 3-D points alike.
fn clip_where_nonnegative<P>(poly: &[P], f: impl Fn(P) -> f64) -> Vec<P>
where
    P: Copy
        + std::ops::Add<Output = P>
        + std::ops::Sub<Output = P>
        + std::ops::Mul<f64, Output = P>,
{
    let n = poly.len();
    let mut out = Vec::with_capacity(n + 2);
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let (fa, fb) = (f(a), f(b));
        if fa >= 0.0 {
            out.push(a);
        }
        if (fa >= 0.0) != (fb >= 0.0) {
            let t = fa / (fa - fb);
            out.push(a + (b - a) * t);
        }
    }
    out
}

/// Triangles (corner indices) of a simple polygon, by ear clipping; counter-clockwise or
/// not. Degenerate input gives fewer triangles, never a panic.
pub fn triangulate(poly: &[DVec2]) -> Vec<[usize; 3]> {
    let n = poly.len();
    if n < 3 {
        return Vec::new();
    }
    let ccw = signed_area(poly) >= 0.0;
    let mut idx: Vec<usize> = if ccw {
        (0..n).collect()
    } else {
        (0..n).rev().collect()
    };
    let mut out = Vec::with_capacity(n - 2);
    let cross = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    let mut guard = 0;
    while idx.len() > 3 && guard < n * n {
        guard += 1;
        let m = idx.len();
        let mut clipped = false;
        for i in 0..m {
            let (ia, ib, ic) = (idx[(i + m - 1) % m], idx[i], idx[(i + 1) % m]);
            let (a, b, c) = (poly[ia], poly[ib], poly[ic]);
            if cross(a, b, c) <= 0.0 {
                continue;
            }
            let inside = idx.iter().any(|&j| {
                j != ia
                    && j != ib
                    && j != ic
                    && cross(a, b, poly[j]) >= 0.0
                    && cross(b, c, poly[j]) >= 0.0
                    && cross(c, a, poly[j]) >= 0.0
            });
            if !inside {
                out.push([ia, ib, ic]);
                idx.remove(i);
                clipped = true;
                break;
            }
        }
        if !clipped {
            break;
        }
    }
    if idx.len() == 3 {
        out.push([idx[0], idx[1], idx[2]]);
    }
    out
}

/// ∫ cos θ dω over the solid angle a plane polygon subtends from the origin, for the unit
/// normal `n` (Lambert's formula: ½ Σ over edges of the edge's angle × the cosine between
/// `n` and the normal of the plane through the edge and the origin). `corners` are the
/// polygon's corners relative to the receiving point; the polygon must lie on the side of
/// `n` (clip it to the horizon first). Positive when the polygon winds counter-clockwise
/// seen from the origin; multiply by the irradiance's radiance to get the irradiance.
pub fn lambert(corners: impl ExactSizeIterator<Item = DVec3> + Clone, n: DVec3) -> f64 {
    let k = corners.len();
    if k < 3 {
        return 0.0;
    }
    let first = corners.clone().next().unwrap_or(DVec3::ZERO);
    let mut prev = first;
    let mut sum = 0.0;
    for (i, w) in corners.chain(std::iter::once(first)).enumerate() {
        if i == 0 {
            continue;
        }
        let c = prev.cross(w);
        let len = c.length();
        if len > 0.0 {
            let angle = len.atan2(prev.dot(w));
            sum += angle * n.dot(c) / len;
        }
        prev = w;
    }
    // The edges wind counter-clockwise about the direction they are seen in, so the sum is
    // negative of the integral for that winding.
    -0.5 * sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_and_area() {
        let sq = [
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(2.0, 2.0),
            DVec2::new(0.0, 2.0),
        ];
        assert_eq!(signed_area(&sq), 4.0);
        let half = clip_half_plane(&sq, |p| 1.0 - p.x);
        assert!((signed_area(&half) - 2.0).abs() < 1e-12);
        let b = clip_box(&sq, DVec2::new(0.5, 0.5), DVec2::new(1.0, 3.0));
        assert!((signed_area(&b) - 0.75).abs() < 1e-12);
        assert!(clip_half_plane(&sq, |p| -1.0 - p.x).is_empty());
    }

    #[test]
    fn ear_clipping_covers_a_non_convex_polygon() {
        // An L shape, clockwise.
        let l: Vec<DVec2> = [(0., 0.), (0., 2.), (1., 2.), (1., 1.), (2., 1.), (2., 0.)]
            .iter()
            .map(|&(x, y)| DVec2::new(x, y))
            .collect();
        let t = triangulate(&l);
        assert_eq!(t.len(), 4);
        let area: f64 = t
            .iter()
            .map(|t| signed_area(&[l[t[0]], l[t[1]], l[t[2]]]))
            .sum();
        assert!((area - 3.0).abs() < 1e-12, "{area}");
    }

    #[test]
    fn lambert_matches_the_corner_form_factor() {
        // A 1 × 2 rectangle at height 1 above the origin, one corner straight above it:
        // ∫ cos dω = π × the form factor of the classic closed form.
        let (a, b, c) = (1.0f64, 2.0f64, 1.0f64);
        let (x, y) = (a / c, b / c);
        let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
        let ff =
            (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI);
        let rect = [
            DVec3::new(0.0, 0.0, c),
            DVec3::new(a, 0.0, c),
            DVec3::new(a, b, c),
            DVec3::new(0.0, b, c),
        ];
        // Counter-clockwise seen from below (from the origin, looking up +Z) is clockwise in
        // the XY plane seen from above: reverse.
        let seen_ccw: Vec<DVec3> = rect.iter().rev().copied().collect();
        let e = lambert(seen_ccw.iter().copied(), DVec3::Z);
        assert!((e - std::f64::consts::PI * ff).abs() < 1e-12, "{e} {ff}");
        let e2 = lambert(rect.iter().copied(), DVec3::Z);
        assert!((e2 + e).abs() < 1e-12);
    }
}
