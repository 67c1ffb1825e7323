//! Exact 2-D orientation: a float filter with Shewchuk's static error bound, falling back to
//! an exact expansion when the filter cannot decide.
//!
//! This is the same predicate that spade evaluates (through the `robust` crate), so the signs
//! that the arrangement relies on agree with the ones spade uses when it inserts constraints.
//! The exact path is exact for finite inputs whose products neither overflow nor underflow
//! (|coordinates| between about 1e-70 and 1e150), far wider than face-frame coordinates.

use glam::DVec2;

/// 2^-53: half an ulp of 1.
const EPSILON: f64 = f64::EPSILON * 0.5;
/// Shewchuk's `ccwerrboundA`: if |det| is at least this times the sum of the magnitudes of
/// the two products, the float sign is right.
const CCW_ERRBOUND_A: f64 = (3.0 + 16.0 * EPSILON) * EPSILON;

/// Twice the signed area of (a, b, c): positive when counter-clockwise, negative when
/// clockwise, zero exactly when collinear. The sign is exact; the magnitude is a close
/// approximation (the float determinant, or the leading term of the exact expansion).
pub fn orient2d(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    let detleft = (a.x - c.x) * (b.y - c.y);
    let detright = (a.y - c.y) * (b.x - c.x);
    let det = detleft - detright;
    let detsum = if detleft > 0.0 {
        if detright <= 0.0 {
            return det;
        }
        detleft + detright
    } else if detleft < 0.0 {
        if detright >= 0.0 {
            return det;
        }
        -detleft - detright
    } else {
        // A zero product means a zero difference, which in floats means equal coordinates:
        // det is then -detright (or 0), whose sign is exact.
        return det;
    };
    let errbound = CCW_ERRBOUND_A * detsum;
    if det >= errbound || -det >= errbound {
        return det;
    }
    orient2d_exact(a, b, c)
}

#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    let av = x - bv;
    let br = b - bv;
    let ar = a - av;
    (x, ar + br)
}

#[inline]
fn two_diff(a: f64, b: f64) -> (f64, f64) {
    let x = a - b;
    let bv = a - x;
    let av = x + bv;
    let br = bv - b;
    let ar = a - av;
    (x, ar + br)
}

#[inline]
fn two_product(a: f64, b: f64) -> (f64, f64) {
    let x = a * b;
    (x, a.mul_add(b, -x))
}

/// A non-overlapping expansion, components in increasing magnitude, zeros eliminated.
struct Expansion {
    len: usize,
    c: [f64; 24],
}

impl Expansion {
    fn new() -> Self {
        Expansion {
            len: 0,
            c: [0.0; 24],
        }
    }

    /// Shewchuk's GROW-EXPANSION with zero elimination: adds one double exactly.
    fn grow(&mut self, b: f64) {
        let mut q = b;
        let mut out = 0;
        for i in 0..self.len {
            let (s, h) = two_sum(q, self.c[i]);
            if h != 0.0 {
                self.c[out] = h;
                out += 1;
            }
            q = s;
        }
        if q != 0.0 {
            self.c[out] = q;
            out += 1;
        }
        self.len = out;
    }

    /// The largest component: its sign is the sign of the exact sum.
    fn leading(&self) -> f64 {
        if self.len == 0 {
            0.0
        } else {
            self.c[self.len - 1]
        }
    }
}

/// The exact sign of orient2d (returned as the leading term of the exact determinant).
pub(crate) fn orient2d_exact(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    let acx = two_diff(a.x, c.x);
    let bcy = two_diff(b.y, c.y);
    let acy = two_diff(a.y, c.y);
    let bcx = two_diff(b.x, c.x);
    let mut e = Expansion::new();
    for x in [acx.0, acx.1] {
        for y in [bcy.0, bcy.1] {
            let (hi, lo) = two_product(x, y);
            e.grow(lo);
            e.grow(hi);
        }
    }
    for x in [acy.0, acy.1] {
        for y in [bcx.0, bcx.1] {
            let (hi, lo) = two_product(x, y);
            e.grow(-lo);
            e.grow(-hi);
        }
    }
    e.leading()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::rng::SplitMix64;

    /// Exact reference on coordinates that are integer multiples of 2^-40 (|k| < 2^50).
    fn exact_sign(a: [i64; 2], b: [i64; 2], c: [i64; 2]) -> i32 {
        let d = (a[0] as i128 - c[0] as i128) * (b[1] as i128 - c[1] as i128)
            - (a[1] as i128 - c[1] as i128) * (b[0] as i128 - c[0] as i128);
        d.signum() as i32
    }

    fn sign(x: f64) -> i32 {
        if x > 0.0 {
            1
        } else if x < 0.0 {
            -1
        } else {
            0
        }
    }

    #[test]
    fn simple_signs() {
        let a = DVec2::new(0.0, 0.0);
        let b = DVec2::new(1.0, 0.0);
        let c = DVec2::new(0.0, 1.0);
        assert!(orient2d(a, b, c) > 0.0);
        assert!(orient2d(a, c, b) < 0.0);
        assert_eq!(orient2d(a, b, DVec2::new(2.0, 0.0)), 0.0);
    }

    /// Kettner et al.'s classic failure: a grid of points one ulp apart near (0.5, 0.5),
    /// against the line through (12, 12) and (24, 24). Every coordinate is a multiple of 2^-53,
    /// so the integer reference (scaled by 2^53) is exact.
    #[test]
    fn ulp_grid_matches_integer_reference() {
        let ulp = 2f64.powi(-53);
        let s = 2f64.powi(53);
        let to_i = |p: DVec2| [(p.x * s) as i64, (p.y * s) as i64];
        let mut float_wrong = 0;
        for (b, c) in [
            (DVec2::new(12.0, 12.0), DVec2::new(24.0, 24.0)),
            (DVec2::new(24.0, 24.0), DVec2::new(12.0, 12.0)),
            (DVec2::new(17.3, 17.3), DVec2::new(24.0, 24.0)),
        ] {
            for i in 0..64 {
                for j in 0..64 {
                    let a = DVec2::new(0.5 + i as f64 * ulp, 0.5 + j as f64 * ulp);
                    let want = exact_sign(to_i(a), to_i(b), to_i(c));
                    assert_eq!(sign(orient2d(a, b, c)), want, "{a} {b} {c}");
                    assert_eq!(sign(orient2d_exact(a, b, c)), want, "{a} {b} {c}");
                    let naive = (a.x - c.x) * (b.y - c.y) - (a.y - c.y) * (b.x - c.x);
                    if sign(naive) != want {
                        float_wrong += 1;
                    }
                }
            }
        }
        // The test must exercise cases where plain floats get the sign wrong.
        assert!(float_wrong > 100, "only {float_wrong} hard cases");
    }

    #[test]
    fn random_integer_points_match_reference() {
        let mut rng = SplitMix64::new(7);
        let r = |rng: &mut SplitMix64, m: i64| (rng.next_u64() % (2 * m as u64 + 1)) as i64 - m;
        for _ in 0..20_000 {
            let dir = [r(&mut rng, 1 << 20), r(&mut rng, 1 << 20)];
            let base = [r(&mut rng, 1 << 48), r(&mut rng, 1 << 48)];
            let mut pts = [[0i64; 2]; 3];
            for p in pts.iter_mut() {
                let k = r(&mut rng, 1 << 20);
                *p = [base[0] + k * dir[0] + r(&mut rng, 1), base[1] + k * dir[1]];
            }
            let want = exact_sign(pts[0], pts[1], pts[2]);
            let f = |p: [i64; 2]| {
                DVec2::new(p[0] as f64 * 2f64.powi(-40), p[1] as f64 * 2f64.powi(-40))
            };
            let (a, b, c) = (f(pts[0]), f(pts[1]), f(pts[2]));
            assert_eq!(sign(orient2d(a, b, c)), want, "{pts:?}");
            assert_eq!(sign(orient2d_exact(a, b, c)), want, "{pts:?}");
        }
    }
}
