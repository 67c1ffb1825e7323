//! Vertex welding by position.
//!
//! Two passes:
//! 1. exact: vertices with bit-identical coordinates (after `-0.0 → +0.0`) become one point,
//!    through a hash map keyed by the coordinate bits;
//! 2. within a tolerance (only when `tolerance > 0`): the distinct points are visited in
//!    lexicographic order of their coordinates `(x, y, z)` ([`f64::total_cmp`]); each joins the
//!    *first-created* (= lexicographically smallest) representative within Euclidean distance
//!    `tolerance`, or becomes a new representative. Representatives live in a hash grid of cell
//!    size `2 × tolerance`, so a query looks at no more than 2 × 2 × 2 cells.
//!
//! The partition depends only on the multiset of input points, never on their order: it is
//! computed from the sorted sequence of distinct points. The representative of a welded vertex
//! is the lexicographically smallest point of its cluster (so it is one of the input points,
//! with `-0.0` written as `+0.0`).
//!
//! **Numbering:** welded ids are numbered in order of first appearance in the input (the first
//! input vertex gets id 0, the next vertex that is not welded to it gets id 1, …), which keeps
//! the input's spatial coherence. The ids therefore depend on the input order; the partition
//! does not.
//!
//! Non-finite coordinates never weld within a tolerance (distances to them are NaN or
//! infinite); bit-identical ones still weld exactly.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use glam::DVec3;

/// The result of [`weld`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Weld {
    /// Input vertex → welded id.
    pub map: Vec<u32>,
    /// One representative position per welded id (the lexicographically smallest point of the
    /// cluster).
    pub positions: Vec<DVec3>,
}

impl Weld {
    /// Number of welded vertices.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// A small, fast hasher for integer keys (FxHash-style mixing with a murmur3 finaliser, so the
/// low bits are good even when coordinate bit patterns end in many zeros, as f32-sourced values
/// do). Not for untrusted keys.
#[derive(Default, Clone, Copy)]
pub(crate) struct FastHasher {
    hash: u64,
}

impl Hasher for FastHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut buf = [0u8; 8];
            buf[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(buf));
        }
    }

    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.hash = (self.hash.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    #[inline]
    fn write_u32(&mut self, i: u32) {
        self.write_u64(i as u64);
    }

    #[inline]
    fn write_i64(&mut self, i: i64) {
        self.write_u64(i as u64);
    }

    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }

    #[inline]
    fn finish(&self) -> u64 {
        let mut h = self.hash;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^ (h >> 33)
    }
}

pub(crate) type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<FastHasher>>;

pub(crate) fn fast_map<K, V>(capacity: usize) -> FastMap<K, V> {
    HashMap::with_capacity_and_hasher(capacity, BuildHasherDefault::default())
}

/// `-0.0 → +0.0`, everything else unchanged.
#[inline]
fn canonical(p: DVec3) -> DVec3 {
    p + DVec3::ZERO
}

#[inline]
fn bits_key(p: DVec3) -> (u64, u64, u64) {
    (p.x.to_bits(), p.y.to_bits(), p.z.to_bits())
}

#[inline]
fn lex_cmp(a: DVec3, b: DVec3) -> std::cmp::Ordering {
    a.x.total_cmp(&b.x)
        .then(a.y.total_cmp(&b.y))
        .then(a.z.total_cmp(&b.z))
}

/// Welds `positions`: `tolerance <= 0` (or NaN) welds bit-identical points only (with
/// `-0.0 == +0.0`); `tolerance > 0` also welds points within that Euclidean distance of a
/// representative (see the module documentation for the exact, order-independent rule).
///
/// Panics if there are more than `u32::MAX` distinct points.
pub fn weld(positions: &[DVec3], tolerance: f64) -> Weld {
    assert!(
        positions.len() < u32::MAX as usize,
        "weld: too many vertices"
    );
    // Pass 1: exact. `unique[k]` is the k-th distinct point in order of first appearance.
    let mut exact: FastMap<(u64, u64, u64), u32> = fast_map(positions.len());
    let mut unique: Vec<DVec3> = Vec::new();
    let mut map: Vec<u32> = Vec::with_capacity(positions.len());
    for &p in positions {
        let p = canonical(p);
        let next = unique.len() as u32;
        let id = *exact.entry(bits_key(p)).or_insert(next);
        if id == next {
            unique.push(p);
        }
        map.push(id);
    }
    drop(exact);
    if tolerance.is_nan() || tolerance <= 0.0 || unique.len() <= 1 {
        return Weld {
            map,
            positions: unique,
        };
    }

    // Pass 2: greedy clustering in lexicographic order.
    let mut order: Vec<u32> = (0..unique.len() as u32).collect();
    order.sort_unstable_by(|&a, &b| lex_cmp(unique[a as usize], unique[b as usize]));

    let cell = 2.0 * tolerance;
    let tol2 = tolerance * tolerance;
    let cell_of = |x: f64| (x / cell).floor() as i64;
    // Grid cell → most recently created representative in it; `next_in_cell` chains the rest.
    let mut grid: FastMap<(i64, i64, i64), u32> = fast_map(unique.len());
    let mut rep_pos: Vec<DVec3> = Vec::new();
    let mut next_in_cell: Vec<u32> = Vec::new();
    let mut rep_of_unique = vec![u32::MAX; unique.len()];
    for &u in &order {
        let p = unique[u as usize];
        let (x0, x1) = (cell_of(p.x - tolerance), cell_of(p.x + tolerance));
        let (y0, y1) = (cell_of(p.y - tolerance), cell_of(p.y + tolerance));
        let (z0, z1) = (cell_of(p.z - tolerance), cell_of(p.z + tolerance));
        let mut best = u32::MAX;
        for cx in x0..=x1 {
            for cy in y0..=y1 {
                for cz in z0..=z1 {
                    let mut r = grid.get(&(cx, cy, cz)).copied().unwrap_or(u32::MAX);
                    while r != u32::MAX {
                        if r < best && rep_pos[r as usize].distance_squared(p) <= tol2 {
                            best = r;
                        }
                        r = next_in_cell[r as usize];
                    }
                }
            }
        }
        if best == u32::MAX {
            best = rep_pos.len() as u32;
            rep_pos.push(p);
            let head = grid
                .entry((cell_of(p.x), cell_of(p.y), cell_of(p.z)))
                .or_insert(u32::MAX);
            next_in_cell.push(*head);
            *head = best;
        }
        rep_of_unique[u as usize] = best;
    }
    drop(grid);

    // Renumber representatives by first appearance (`unique` is in first-appearance order).
    let mut id_of_rep = vec![u32::MAX; rep_pos.len()];
    let mut out_positions = Vec::with_capacity(rep_pos.len());
    let mut id_of_unique = Vec::with_capacity(unique.len());
    for &r in &rep_of_unique {
        let slot = &mut id_of_rep[r as usize];
        if *slot == u32::MAX {
            *slot = out_positions.len() as u32;
            out_positions.push(rep_pos[r as usize]);
        }
        id_of_unique.push(*slot);
    }
    for m in &mut map {
        *m = id_of_unique[*m as usize];
    }
    Weld {
        map,
        positions: out_positions,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn partition(w: &Weld, n: usize) -> Vec<Vec<usize>> {
        // Canonical form of a partition of 0..n: classes sorted by their smallest member.
        let mut classes: Vec<Vec<usize>> = vec![Vec::new(); w.len()];
        for (i, &id) in w.map.iter().enumerate().take(n) {
            classes[id as usize].push(i);
        }
        classes.sort();
        classes
    }

    #[test]
    fn exact_weld_merges_identical_points_and_signed_zeros() {
        let p = [
            DVec3::new(0.0, 1.0, 2.0),
            DVec3::new(1.0, 1.0, 2.0),
            DVec3::new(0.0, 1.0, 2.0),
            DVec3::new(-0.0, 1.0, 2.0),
            DVec3::new(0.0, 1.0, 2.0 + 1e-15),
        ];
        let w = weld(&p, 0.0);
        assert_eq!(w.map, vec![0, 1, 0, 0, 2]);
        assert_eq!(w.positions.len(), 3);
        assert_eq!(w.positions[0], p[0]);
        assert!(w.positions[0].x.is_sign_positive());
    }

    #[test]
    fn empty_and_single() {
        assert_eq!(weld(&[], 0.1), Weld::default());
        let w = weld(&[DVec3::ONE], 0.1);
        assert_eq!(w.map, vec![0]);
        assert_eq!(w.positions, vec![DVec3::ONE]);
    }

    #[test]
    fn tolerance_weld_uses_smallest_representative() {
        // A chain 0, 0.6, 1.2 with tolerance 1: 0 is the representative; 0.6 joins it;
        // 1.2 is 1.2 away from 0, so it starts its own cluster.
        let p = [
            DVec3::new(1.2, 0.0, 0.0),
            DVec3::new(0.6, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 0.0),
        ];
        let w = weld(&p, 1.0);
        assert_eq!(w.map, vec![0, 1, 1]);
        assert_eq!(w.positions, vec![p[0], p[2]]);
    }

    #[test]
    fn tolerance_weld_across_cells() {
        // Points straddling a cell boundary in every axis.
        let t = 0.01;
        let base = DVec3::splat(2.0 * t * 7.0);
        let p = [base - DVec3::splat(1e-4), base + DVec3::splat(1e-4)];
        let w = weld(&p, t);
        assert_eq!(w.len(), 1);
        assert_eq!(w.positions[0], p[0]);
    }

    #[test]
    fn non_finite_points() {
        let p = [
            DVec3::new(f64::NAN, 0.0, 0.0),
            DVec3::new(f64::NAN, 0.0, 0.0),
            DVec3::new(f64::INFINITY, 0.0, 0.0),
            DVec3::new(f64::INFINITY, 0.0, 0.0),
            DVec3::ZERO,
        ];
        let w = weld(&p, 0.5);
        assert_eq!(w.map, vec![0, 0, 1, 1, 2]);
    }

    fn points() -> impl Strategy<Value = Vec<DVec3>> {
        // Coordinates on a coarse lattice plus jitter, so that many points fall within
        // tolerance of each other and many are exact duplicates.
        prop::collection::vec(
            (0i32..6, 0i32..6, 0i32..3, 0u8..4).prop_map(|(x, y, z, j)| {
                let jitter = [0.0, 0.003, -0.004, 0.0101][j as usize];
                DVec3::new(
                    x as f64 * 0.01 + jitter,
                    y as f64 * 0.01,
                    z as f64 * 0.01 - jitter,
                )
            }),
            0..80,
        )
    }

    proptest! {
        #[test]
        fn partition_is_independent_of_input_order(
            pts in points(),
            seed in any::<u64>(),
            tol in prop::sample::select(vec![0.0, 0.002, 0.005, 0.012, 0.03]),
        ) {
            let n = pts.len();
            // A deterministic shuffle.
            let mut perm: Vec<usize> = (0..n).collect();
            let mut s = seed | 1;
            for i in (1..n).rev() {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                perm.swap(i, (s % (i as u64 + 1)) as usize);
            }
            let shuffled: Vec<DVec3> = perm.iter().map(|&i| pts[i]).collect();
            let a = weld(&pts, tol);
            let b = weld(&shuffled, tol);
            prop_assert_eq!(a.len(), b.len());
            // Same partition: map b back to original indices.
            let mut b_orig = Weld { map: vec![0; n], positions: b.positions.clone() };
            for (k, &i) in perm.iter().enumerate() {
                b_orig.map[i] = b.map[k];
            }
            prop_assert_eq!(partition(&a, n), partition(&b_orig, n));
            // Same representatives (as a set).
            let mut ra = a.positions.clone();
            let mut rb = b.positions.clone();
            ra.sort_by(|x, y| lex_cmp(*x, *y));
            rb.sort_by(|x, y| lex_cmp(*x, *y));
            prop_assert_eq!(ra, rb);
        }

        #[test]
        fn weld_invariants(
            pts in points(),
            tol in prop::sample::select(vec![0.0, 0.002, 0.005, 0.012, 0.03]),
        ) {
            let w = weld(&pts, tol);
            prop_assert_eq!(w.map.len(), pts.len());
            // Ids are numbered in first-appearance order.
            let mut next = 0u32;
            for &id in &w.map {
                prop_assert!(id <= next);
                if id == next { next += 1; }
            }
            prop_assert_eq!(next as usize, w.len());
            for (i, &id) in w.map.iter().enumerate() {
                let rep = w.positions[id as usize];
                // Every point is within tolerance of its representative ...
                prop_assert!(rep.distance_squared(pts[i]) <= tol * tol);
                // ... and the representative is the lexicographically smallest member.
                prop_assert!(lex_cmp(rep, canonical(pts[i])) != std::cmp::Ordering::Greater);
            }
            // Representatives are pairwise farther apart than the tolerance (greedy rule).
            for i in 0..w.len() {
                for j in 0..i {
                    prop_assert!(w.positions[i].distance_squared(w.positions[j]) > tol * tol);
                }
            }
        }
    }
}
