//! Geometry shared by every stage: f64 boxes and the scene's tolerances.

pub mod aabb;
pub mod polygon;
pub mod rng;
pub mod tolerance;

pub use aabb::Aabb;
pub use glam::{DMat4, DVec2, DVec3};
pub use tolerance::{EpsilonSpec, Tolerance};

/// Distance from `p` to the segment `a`–`b` (to `a` when the segment is a point).
pub fn segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let d = b - a;
    let l2 = d.length_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + d * t)
}

/// Distance between the segments `a0`–`a1` and `b0`–`b1`: the nearest of their ends to the
/// other segment, or where the closest points of their lines lie inside both, the lines'
/// distance there.
pub fn segments_distance(a0: DVec3, a1: DVec3, b0: DVec3, b1: DVec3) -> f64 {
    let ends = [
        segment_distance(a0, b0, b1),
        segment_distance(a1, b0, b1),
        segment_distance(b0, a0, a1),
        segment_distance(b1, a0, a1),
    ]
    .into_iter()
    .fold(f64::INFINITY, f64::min);
    let (da, db, w) = (a1 - a0, b1 - b0, b0 - a0);
    let n = da.cross(db);
    let nn = n.length_squared();
    // (Nearly) parallel: the ends decide.
    if !(nn > 1e-24 * da.length_squared() * db.length_squared()) {
        return ends;
    }
    let (s, t) = (w.cross(db).dot(n) / nn, w.cross(da).dot(n) / nn);
    if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
        ends.min(w.dot(n).abs() / nn.sqrt())
    } else {
        ends
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_distance_is_the_gap_between_skew_crossing_and_apart_segments() {
        let v = DVec3::new;
        // Skew, crossing over each other 2 apart.
        let d = segments_distance(v(-1., 0., 0.), v(1., 0., 0.), v(0., -1., 2.), v(0., 1., 2.));
        assert!((d - 2.0).abs() < 1e-12, "{d}");
        // The same lines, the second segment moved past the first's end: its end decides.
        let d = segments_distance(v(-1., 0., 0.), v(1., 0., 0.), v(3., -1., 2.), v(3., 1., 2.));
        assert!((d - 8f64.sqrt()).abs() < 1e-12, "{d}");
        // Meeting in a T, and parallel 1 apart.
        assert_eq!(
            segments_distance(v(0., 0., 0.), v(2., 0., 0.), v(1., 0., 0.), v(1., 3., 0.)),
            0.0
        );
        let d = segments_distance(v(0., 0., 0.), v(2., 0., 0.), v(1., 1., 0.), v(3., 1., 0.));
        assert!((d - 1.0).abs() < 1e-12, "{d}");
    }
}
