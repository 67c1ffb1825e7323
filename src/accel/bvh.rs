//! A 4-wide BVH over triangles in f64.
//!
//! Build ([`super::build`]): a binary tree by binned SAH (up to 32 bins on each axis, leaves
//! of at most [`MAX_LEAF`] = 2 triangles), collapsed SAH-optimally into 4-wide nodes. Layout:
//! a flat array of 128-byte nodes (two cache lines) holding, per child lane, its box in f32
//! rounded outward (conservative), its link, and per ray-direction octant the lanes'
//! front-to-back rank. A leaf's two triangles are stored as indices into the deduplicated
//! f64 vertices (in leaf order) and tested together, structure-of-arrays, by Möller–Trumbore
//! on `(v0, v1 − v0, v2 − v0)`: the same operations as [`super::intersect_triangle`], so
//! results are bit-identical to it. (Indexing instead of storing `(v0, e1, e2)` per triangle
//! makes the tree a third smaller, 3.7 MB instead of 7.3 MB for the bunny, which measured
//! faster for incoherent rays than saving the subtractions.)
//!
//! Traversal: box tests in f32, four lanes at once, made conservative by a per-ray slack (see
//! `RayData`), near/far planes chosen by the sign of the direction per axis; `0 · ∞` (a ray
//! in a box's face plane with a zero direction component) gives NaN, which never constrains
//! the interval. Leaf lanes are tested first, then interior lanes are visited front to back
//! (the order of the binary splits they came from, for the ray's octant). The exact answer
//! comes from the f64 triangle test only, so node boxes only ever need to be conservative.
//!
//! The build is deterministic: the same input gives the same tree whatever the thread count.

use std::cmp::Ordering;
use std::mem::MaybeUninit;
use std::ops::ControlFlow;

use glam::DVec3;
use rayon::prelude::*;

pub use super::build::MAX_LEAF;
use super::build::{build_tree2, collapse, f32_down, f32_up, Node4, PrimRef, B, MAX_DEPTH};
use super::ray::{edges, is_degenerate_edges, moller_trumbore, Hit, Packet, Ray, BARY_EPS};
use crate::geom::Aabb;
use crate::mesh::weld::{fast_map, FastMap};

/// Traversal stack size: at most 3 entries per 4-wide level.
const STACK: usize = 3 * MAX_DEPTH + 4;

/// Exit distances are multiplied by this (1 + 2γ₃, Ize, "Robust BVH Ray Traversal", 2013).
const ROBUST_EXIT: f64 = 1.0 + 2.0 * (3.0 * f64::EPSILON * 0.5) / (1.0 - 3.0 * f64::EPSILON * 0.5);

/// A leaf's triangles, tested together.
type Leaf = Packet<MAX_LEAF>;

/// A leaf's triangles as indices into `Bvh::verts` (`[lane][corner]`; unused lanes use the
/// NaN vertex 0).
type Corners = [[u32; 3]; MAX_LEAF];

/// Per-ray constants of the slab test.
///
/// Node boxes are tested in f32, four lanes at a time, made conservative by a per-axis slack
/// in `t`: with `u = 2⁻²⁴`, rounding the origin and `1/d` to f32 and the f32 subtraction,
/// multiplication and slack subtraction move an entry or exit distance by at most
/// `6u·(|o| + R)·|1/d|` when every box coordinate is within `R` of 0, so widening each
/// axis' interval by `SLACK_ULPS·u·(|o| + R)·|1/d|` never loses a box the exact segment meets.
struct RayData {
    o: [f32; 3],
    inv: [f32; 3],
    slack: [f32; 3],
    /// Row of `Node4::b` holding the near (entry) plane per axis, and the far one.
    near: [usize; 3],
    far: [usize; 3],
    /// Direction octant: bit `a` set when the direction is negative along axis `a`.
    octant: usize,
}

/// See [`RayData`].
const SLACK_ULPS: f64 = 8.0;

impl RayData {
    /// `radius`: bound on the absolute value of every node box coordinate.
    #[inline(always)]
    fn new(ray: &Ray, radius: f64) -> RayData {
        // (Written out rather than with `array::map`, which does not always inline.) `1/d`
        // from `dir`, not the public `inv_dir`, so that a ray edited by hand stays consistent.
        let d = ray.dir.to_array();
        let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
        let o = ray.origin.to_array();
        let k = SLACK_ULPS * (f32::EPSILON as f64 * 0.5);
        let slack = |a: usize| f32_up(k * (o[a].abs() + radius) * inv[a].abs());
        let neg = [
            inv[0].is_sign_negative(),
            inv[1].is_sign_negative(),
            inv[2].is_sign_negative(),
        ];
        let near = |a: usize| if neg[a] { a + 3 } else { a };
        let far = |a: usize| if neg[a] { a } else { a + 3 };
        RayData {
            o: [o[0] as f32, o[1] as f32, o[2] as f32],
            inv: [inv[0] as f32, inv[1] as f32, inv[2] as f32],
            slack: [slack(0), slack(1), slack(2)],
            near: [near(0), near(1), near(2)],
            far: [far(0), far(1), far(2)],
            octant: neg[0] as usize | (neg[1] as usize) << 1 | (neg[2] as usize) << 2,
        }
    }

    /// Hit mask of the four lanes within `[t_min, t_max]` (as f32 bounds rounded outward),
    /// and lower bounds of their entry distances.
    #[inline(always)]
    fn lanes(&self, n: &Node4, t_min: f32, t_max: f32) -> (u32, [f32; 4]) {
        let mut tn = [t_min; 4];
        let mut tf = [t_max; 4];
        for a in 0..3 {
            let near = &n.b[self.near[a]];
            let far = &n.b[self.far[a]];
            for c in 0..4 {
                let t0 = (near[c] - self.o[a]) * self.inv[a] - self.slack[a];
                let t1 = (far[c] - self.o[a]) * self.inv[a] + self.slack[a];
                // NaN (0 · ∞, ∞ − ∞) leaves the accumulators unchanged: conservative.
                tn[c] = if t0 > tn[c] { t0 } else { tn[c] };
                tf[c] = if t1 < tf[c] { t1 } else { tf[c] };
            }
        }
        let mut mask = 0;
        for c in 0..4 {
            mask |= ((tn[c] <= tf[c]) as u32) << c;
        }
        (mask, tn)
    }
}

/// Exact slab test of a ray segment against an f64 box (for per-triangle candidate boxes).
struct RayF64 {
    o: [f64; 3],
    inv: [f64; 3],
    neg: [bool; 3],
}

impl RayF64 {
    fn new(ray: &Ray) -> RayF64 {
        let inv = (DVec3::ONE / ray.dir).to_array();
        RayF64 {
            o: ray.origin.to_array(),
            inv,
            neg: inv.map(|i| i.is_sign_negative()),
        }
    }
}

/// `t_min < t_max` (false when either is NaN).
#[inline(always)]
fn interval_nonempty(t_min: f64, t_max: f64) -> bool {
    t_min.partial_cmp(&t_max) == Some(Ordering::Less)
}

/// Hints `lines` cache lines from `p` into cache (no effect on program state).
#[inline(always)]
fn prefetch(p: *const u8, lines: usize) {
    #[cfg(target_arch = "x86_64")]
    for k in 0..lines {
        // SAFETY: a prefetch never faults nor changes program state, whatever the address.
        #[allow(unused_unsafe)]
        unsafe {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(64 * k) as *const i8);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, lines);
}

#[inline(always)]
fn overlaps(a: &Aabb, b: &Aabb) -> bool {
    a.min.x <= b.max.x
        && a.max.x >= b.min.x
        && a.min.y <= b.max.y
        && a.max.y >= b.min.y
        && a.min.z <= b.max.z
        && a.max.z >= b.min.z
}

/// Slab test of a ray segment against an f64 box, widened by a few ulps (Ize 2013).
#[inline(always)]
fn ray_box(r: &RayF64, b: &Aabb, t_min: f64, t_max: f64) -> bool {
    let lo = b.min.to_array();
    let hi = b.max.to_array();
    let mut tn = t_min;
    let mut tf = t_max;
    for a in 0..3 {
        let (near, far) = if r.neg[a] {
            (hi[a], lo[a])
        } else {
            (lo[a], hi[a])
        };
        let t0 = (near - r.o[a]) * r.inv[a];
        let t1 = (far - r.o[a]) * r.inv[a];
        tn = if t0 > tn { t0 } else { tn };
        tf = if t1 < tf { t1 } else { tf };
    }
    tn <= tf * ROBUST_EXIT
}

/// A fixed-capacity traversal stack that is not zeroed on creation.
struct Stack<T: Copy> {
    items: [MaybeUninit<T>; STACK],
    len: usize,
}

impl<T: Copy> Stack<T> {
    #[inline(always)]
    fn new() -> Self {
        Stack {
            items: [MaybeUninit::uninit(); STACK],
            len: 0,
        }
    }

    /// Panics (index out of bounds) if full, which the depth bound of the build rules out.
    #[inline(always)]
    fn push(&mut self, x: T) {
        self.items[self.len] = MaybeUninit::new(x);
        self.len += 1;
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: every slot below `len` was written by `push`.
        Some(unsafe { self.items[self.len].assume_init() })
    }
}

/// Queries in flight at once in [`Bvh::any_hit_batch`].
const FLIGHTS: usize = 8;

/// No node / end of traversal.
const END: u32 = u32::MAX;

/// One query of [`Bvh::any_hit_batch`] in flight: a traversal advanced one node per round, its
/// next node and pending leaf packets prefetched while the other flights run.
struct Flight {
    r: RayData,
    o: [f64; 3],
    d: [f64; 3],
    t_min: f64,
    t_max: f64,
    t0: f32,
    t1: f32,
    /// The next node to test, or `END`.
    node: u32,
    /// Leaf packets (of the last node tested) to test next.
    pending: [u32; 4],
    npending: usize,
    stack: Stack<u32>,
    query: usize,
}

/// Of the interior lanes `inner` (non-empty) of `n`, returns the nearest in the node's
/// front-to-back order for `octant` and pushes the others, farthest first.
#[inline(always)]
fn descend(n: &Node4, inner: u32, octant: usize, stack: &mut Stack<u32>) -> u32 {
    let c0 = inner.trailing_zeros() as usize;
    let rest = inner & (inner - 1);
    if rest == 0 {
        return n.child[c0];
    }
    let rank = n.rank[octant] as u32;
    let c1 = rest.trailing_zeros() as usize;
    if rest & (rest - 1) == 0 {
        let (r0, r1) = ((rank >> (2 * c0)) & 3, (rank >> (2 * c1)) & 3);
        let (near, far) = if r0 < r1 { (c0, c1) } else { (c1, c0) };
        stack.push(n.child[far]);
        return n.child[near];
    }
    // Three or four: sort by rank, far to near.
    let mut buf = [(0u32, 0u32); 4];
    let mut m = 0;
    let mut bits = inner;
    while bits != 0 {
        let c = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        buf[m] = ((rank >> (2 * c)) & 3, n.child[c]);
        m += 1;
    }
    for i in 1..m {
        let x = buf[i];
        let mut j = i;
        while j > 0 && buf[j - 1].0 < x.0 {
            buf[j] = buf[j - 1];
            j -= 1;
        }
        buf[j] = x;
    }
    for &(_, child) in &buf[..m - 1] {
        stack.push(child);
    }
    buf[m - 1].1
}

/// Sorts up to four `(t, node)` pairs by decreasing `t` (stable for equal `t`).
#[inline(always)]
fn sort_far_to_near(buf: &mut [(f32, u32); 4], m: usize) {
    for i in 1..m {
        let x = buf[i];
        let mut j = i;
        while j > 0 && buf[j - 1].0 < x.0 {
            buf[j] = buf[j - 1];
            j -= 1;
        }
        buf[j] = x;
    }
}

/// A bounding volume hierarchy over triangles. See the module documentation.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node4>,
    /// Per leaf (packet), its triangles' corners; triangle slot `MAX_LEAF × packet + lane`.
    corners: Vec<Corners>,
    /// The distinct vertices (by bit pattern) in order of first use by the leaves, after a
    /// NaN vertex 0 for unused lanes. Indexing keeps the tree small (a third of the memory of
    /// precomputed triangles), which matters more than the few subtractions it costs.
    verts: Vec<[f64; 3]>,
    /// Triangle slot → index in the input slice (`u32::MAX` for unused lanes).
    prim_ids: Vec<u32>,
    /// Triangle slot → exact bounds grown by `inflate` (for `query_aabb` and ray candidates;
    /// empty for unused lanes).
    prim_bounds: Vec<Aabb>,
    /// Number of triangles in the tree.
    len: usize,
    inflate: f64,
    bounds: Aabb,
    /// Largest absolute value of any node box coordinate.
    radius: f64,
    input_len: usize,
    depth: u32,
}

impl Default for Bvh {
    /// An empty tree.
    fn default() -> Bvh {
        Bvh {
            nodes: Vec::new(),
            corners: Vec::new(),
            verts: Vec::new(),
            prim_ids: Vec::new(),
            prim_bounds: Vec::new(),
            len: 0,
            inflate: 0.0,
            bounds: Aabb::EMPTY,
            radius: 0.0,
            input_len: 0,
            depth: 0,
        }
    }
}

impl Bvh {
    /// Builds over `triangles`. Degenerate triangles (see [`super::is_degenerate`]) are left
    /// out: they are never hit nor reported.
    pub fn build(triangles: &[[DVec3; 3]]) -> Bvh {
        Bvh::build_inflated(triangles, 0.0)
    }

    /// Builds with every triangle's box grown by `inflate` (≥ 0) on every side, so that
    /// [`Bvh::query_aabb`] and [`Bvh::for_each_ray_candidate`] find every triangle within
    /// `inflate` of the query (for ε-fat rays). Exact ray queries are unaffected (only slower).
    pub fn build_inflated(triangles: &[[DVec3; 3]], inflate: f64) -> Bvh {
        assert!(triangles.len() < (1usize << 31), "bvh: too many triangles");
        let inflate = if inflate > 0.0 { inflate } else { 0.0 };
        let n = triangles.len();
        // Non-degenerate triangles with their node-box bounds: the exact bounds grown by
        // `inflate` and by the barycentric band (which widens a triangle by at most
        // BARY_EPS × its extent).
        let prim = |(i, t): (usize, &[DVec3; 3])| {
            let (e1, e2) = edges(t);
            if is_degenerate_edges(t[0], e1, e2) {
                return None;
            }
            let b = Aabb::from_points(t.iter());
            let band = 2.0 * BARY_EPS * b.extent().max_element();
            Some(PrimRef {
                b: B::from_aabb(&b.inflated(inflate + band)),
                id: i as u32,
            })
        };
        let refs: Vec<PrimRef> = if n >= 16384 {
            triangles.par_iter().enumerate().filter_map(prim).collect()
        } else {
            triangles.iter().enumerate().filter_map(prim).collect()
        };
        if refs.is_empty() {
            return Bvh {
                inflate,
                input_len: n,
                ..Default::default()
            };
        }
        let len = refs.len();
        let mut tree = build_tree2(refs);
        let wide = collapse(&tree);
        // The binary nodes are done with: free them before the leaves are laid out, which is
        // the build's (and so a bake's) memory peak.
        tree.nodes = Vec::new();
        let radius = tree
            .root_lo
            .iter()
            .chain(&tree.root_hi)
            .fold(0f64, |r, &x| r.max((x as f64).abs()));
        let mut corners = Vec::with_capacity(wide.leaves.len());
        let mut verts: Vec<[f64; 3]> = vec![[f64::NAN; 3]];
        let mut vert_ids: FastMap<(u64, u64, u64), u32> = fast_map(len);
        let mut prim_ids = Vec::with_capacity(MAX_LEAF * wide.leaves.len());
        let mut prim_bounds = Vec::with_capacity(MAX_LEAF * wide.leaves.len());
        for &(first, count) in &wide.leaves {
            let mut c = [[0u32; 3]; MAX_LEAF];
            for (lane, corner) in c.iter_mut().enumerate() {
                if lane < count as usize {
                    let i = tree.order[first as usize + lane];
                    let t = &triangles[i as usize];
                    for (k, p) in t.iter().enumerate() {
                        let key = (p.x.to_bits(), p.y.to_bits(), p.z.to_bits());
                        let next = verts.len() as u32;
                        let v = *vert_ids.entry(key).or_insert(next);
                        if v == next {
                            verts.push(p.to_array());
                        }
                        corner[k] = v;
                    }
                    prim_ids.push(i);
                    prim_bounds.push(Aabb::from_points(t.iter()).inflated(inflate));
                } else {
                    prim_ids.push(u32::MAX);
                    prim_bounds.push(Aabb::EMPTY);
                }
            }
            corners.push(c);
        }
        Bvh {
            nodes: wide.nodes,
            corners,
            verts,
            prim_ids,
            prim_bounds,
            len,
            inflate,
            bounds: tree.root_bounds.to_aabb(),
            radius,
            input_len: n,
            depth: wide.depth,
        }
    }

    /// Leaf `i` in the form the triangle test takes: `(v0, v1 − v0, v2 − v0)` per lane, the
    /// very operations `intersect_triangle` does (so results are bit-identical).
    #[inline(always)]
    fn packet(&self, i: usize) -> Leaf {
        let c = &self.corners[i];
        let mut p = Leaf::EMPTY;
        for (lane, corner) in c.iter().enumerate() {
            let a = self.verts[corner[0] as usize];
            let b = self.verts[corner[1] as usize];
            let d = self.verts[corner[2] as usize];
            for k in 0..3 {
                p.v0[k][lane] = a[k];
                p.e1[k][lane] = b[k] - a[k];
                p.e2[k][lane] = d[k] - a[k];
            }
        }
        p
    }

    /// Number of triangles in the tree (non-degenerate input triangles).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Length of the slice it was built from.
    pub fn input_len(&self) -> usize {
        self.input_len
    }

    /// Number of 4-wide nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Levels of 4-wide nodes from the root to the deepest leaf (0 for an empty tree).
    pub fn depth(&self) -> u32 {
        self.depth
    }

    pub fn inflate(&self) -> f64 {
        self.inflate
    }

    /// Bounds of the tree's triangles, grown by `inflate` (and a relative 10⁻⁹ margin).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Is any triangle hit with `t_min < t < t_max`? (Shadow rays; stops at the first hit.)
    #[inline]
    pub fn any_hit(&self, ray: &Ray, t_min: f64, t_max: f64) -> bool {
        self.any_hit_filtered(ray, t_min, t_max, |_| false)
    }

    /// Like [`Bvh::any_hit`], ignoring triangles (input indices) for which `skip` is true.
    /// `skip` is only called for triangles the ray actually hits.
    #[inline]
    pub fn any_hit_filtered(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        skip: impl Fn(u32) -> bool,
    ) -> bool {
        let mut unused = [0usize; 2];
        self.any_hit_core(ray, t_min, t_max, skip, &mut unused)
    }

    /// `counters`: nodes visited, leaf packets tested.
    #[inline(always)]
    fn any_hit_core(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        skip: impl Fn(u32) -> bool,
        counters: &mut [usize; 2],
    ) -> bool {
        if self.nodes.is_empty() || !ray.is_finite() || !interval_nonempty(t_min, t_max) {
            return false;
        }
        let r = RayData::new(ray, self.radius);
        let (t0, t1) = (f32_down(t_min), f32_up(t_max));
        let (o, d) = (ray.origin.to_array(), ray.dir.to_array());
        let mut stack = Stack::<u32>::new();
        let mut node = 0u32;
        loop {
            let n = &self.nodes[node as usize];
            counters[0] += 1;
            let (mask, _) = r.lanes(n, t0, t1);
            let mut leaves = mask & n.leaf as u32;
            while leaves != 0 {
                let c = leaves.trailing_zeros() as usize;
                leaves &= leaves - 1;
                let packet = n.child[c] as usize;
                counters[1] += 1;
                let mut hits = moller_trumbore(&o, &d, &self.packet(packet), t_min, t_max).mask;
                while hits != 0 {
                    let l = hits.trailing_zeros() as usize;
                    hits &= hits - 1;
                    if !skip(self.prim_ids[MAX_LEAF * packet + l]) {
                        return true;
                    }
                }
            }
            let inner = mask & !(n.leaf as u32);
            if inner == 0 {
                match stack.pop() {
                    Some(x) => node = x,
                    None => return false,
                }
                continue;
            }
            node = descend(n, inner, r.octant, &mut stack);
        }
    }

    /// [`Bvh::any_hit`] for many queries `(ray, t_min, t_max)` at once: `hits[i]` is the
    /// answer for `queries[i]` (exactly what `any_hit` returns). Several traversals are
    /// interleaved on the calling thread, each prefetching the memory its next step needs
    /// while the others run, which hides most cache misses on incoherent rays.
    ///
    /// Panics if the slices differ in length.
    pub fn any_hit_batch(&self, queries: &[(Ray, f64, f64)], hits: &mut [bool]) {
        self.any_hit_batch_filtered(queries, hits, |_, _| false)
    }

    /// [`Bvh::any_hit_batch`] with a filter: `skip(i, prim)` ignores triangle `prim` (input
    /// index) for query `i`; it is only called for triangles the ray actually hits.
    pub fn any_hit_batch_filtered(
        &self,
        queries: &[(Ray, f64, f64)],
        hits: &mut [bool],
        skip: impl Fn(usize, u32) -> bool,
    ) {
        assert_eq!(queries.len(), hits.len(), "any_hit_batch: lengths differ");
        let mut flights: Vec<Flight> = Vec::with_capacity(FLIGHTS);
        let mut next = 0;
        // Starts the next non-trivial query in `f` (answering trivial ones on the way).
        let launch = |f: &mut Flight, next: &mut usize, hits: &mut [bool]| -> bool {
            while *next < queries.len() {
                let q = *next;
                *next += 1;
                let (ray, t_min, t_max) = queries[q];
                if self.nodes.is_empty() || !ray.is_finite() || !interval_nonempty(t_min, t_max) {
                    hits[q] = false;
                    continue;
                }
                f.r = RayData::new(&ray, self.radius);
                f.o = ray.origin.to_array();
                f.d = ray.dir.to_array();
                f.t_min = t_min;
                f.t_max = t_max;
                f.t0 = f32_down(t_min);
                f.t1 = f32_up(t_max);
                f.node = 0;
                f.npending = 0;
                f.stack.len = 0;
                f.query = q;
                return true;
            }
            false
        };
        let idle = || Flight {
            r: RayData::new(&Ray::new(DVec3::ZERO, DVec3::ONE), 0.0),
            o: [0.0; 3],
            d: [0.0; 3],
            t_min: 0.0,
            t_max: 0.0,
            t0: 0.0,
            t1: 0.0,
            node: END,
            pending: [0; 4],
            npending: 0,
            stack: Stack::new(),
            query: 0,
        };
        for _ in 0..FLIGHTS {
            let mut f = idle();
            if !launch(&mut f, &mut next, hits) {
                break;
            }
            flights.push(f);
        }
        while !flights.is_empty() {
            let mut k = 0;
            while k < flights.len() {
                match self.step(&mut flights[k], &skip) {
                    Some(hit) => {
                        hits[flights[k].query] = hit;
                        if launch(&mut flights[k], &mut next, hits) {
                            k += 1;
                        } else {
                            flights.swap_remove(k);
                        }
                    }
                    None => k += 1,
                }
            }
        }
    }

    /// One round of a flight: tests the pending packets, then the next node; prefetches what
    /// the following round needs. `Some(answer)` when the traversal is over.
    #[inline(always)]
    fn step(&self, f: &mut Flight, skip: &impl Fn(usize, u32) -> bool) -> Option<bool> {
        for j in 0..f.npending {
            let packet = f.pending[j] as usize;
            let mut h = moller_trumbore(&f.o, &f.d, &self.packet(packet), f.t_min, f.t_max).mask;
            while h != 0 {
                let l = h.trailing_zeros() as usize;
                h &= h - 1;
                if !skip(f.query, self.prim_ids[MAX_LEAF * packet + l]) {
                    return Some(true);
                }
            }
        }
        f.npending = 0;
        if f.node == END {
            return Some(false);
        }
        let n = &self.nodes[f.node as usize];
        let (mask, _) = f.r.lanes(n, f.t0, f.t1);
        let mut leaves = mask & n.leaf as u32;
        while leaves != 0 {
            let c = leaves.trailing_zeros() as usize;
            leaves &= leaves - 1;
            if n.count[c] != 0 {
                f.pending[f.npending] = n.child[c];
                f.npending += 1;
                self.prefetch_leaf(n.child[c]);
            }
        }
        let inner = mask & !(n.leaf as u32);
        let mut next = END;
        if inner != 0 {
            next = descend(n, inner, f.r.octant, &mut f.stack);
        } else if let Some(x) = f.stack.pop() {
            next = x;
        }
        f.node = next;
        if next != END {
            self.prefetch_node(next);
        } else if f.npending == 0 {
            return Some(false);
        }
        None
    }

    /// Hints node `i` into cache.
    #[inline(always)]
    fn prefetch_node(&self, i: u32) {
        prefetch(self.nodes.as_ptr().wrapping_add(i as usize) as *const u8, 2);
    }

    /// Hints the vertices of leaf `i` into cache (reading its corners).
    #[inline(always)]
    fn prefetch_leaf(&self, i: u32) {
        for lane in &self.corners[i as usize] {
            for &v in lane {
                prefetch(self.verts.as_ptr().wrapping_add(v as usize) as *const u8, 1);
            }
        }
    }

    /// The nearest hit with `t_min < t < t_max`. Among hits at exactly the same `t` the one
    /// returned is the first found in traversal order.
    pub fn closest_hit(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<Hit> {
        if self.nodes.is_empty() || !ray.is_finite() || !interval_nonempty(t_min, t_max) {
            return None;
        }
        let r = RayData::new(ray, self.radius);
        let (o, d) = (ray.origin.to_array(), ray.dir.to_array());
        let mut best: Option<Hit> = None;
        let mut t_max = t_max;
        let t0 = f32_down(t_min);
        let mut t1 = f32_up(t_max);
        let mut stack = Stack::<(f32, u32)>::new();
        let mut node = 0u32;
        loop {
            let n = &self.nodes[node as usize];
            let (mask, tn) = r.lanes(n, t0, t1);
            let mut leaves = mask & n.leaf as u32;
            while leaves != 0 {
                let c = leaves.trailing_zeros() as usize;
                leaves &= leaves - 1;
                if tn[c] > t1 {
                    continue;
                }
                let packet = n.child[c] as usize;
                let h = moller_trumbore(&o, &d, &self.packet(packet), t_min, t_max);
                let mut hits = h.mask;
                while hits != 0 {
                    let l = hits.trailing_zeros() as usize;
                    hits &= hits - 1;
                    if h.t[l] < t_max {
                        t_max = h.t[l];
                        t1 = f32_up(t_max);
                        let (u, v) = h.uv(l);
                        best = Some(Hit {
                            t: t_max,
                            prim: self.prim_ids[MAX_LEAF * packet + l],
                            u,
                            v,
                        });
                    }
                }
            }
            let mut inner = mask & !(n.leaf as u32);
            let mut buf = [(0f32, 0u32); 4];
            let mut m = 0;
            while inner != 0 {
                let c = inner.trailing_zeros() as usize;
                inner &= inner - 1;
                if tn[c] <= t1 {
                    buf[m] = (tn[c], n.child[c]);
                    m += 1;
                }
            }
            if m == 0 {
                loop {
                    match stack.pop() {
                        None => return best,
                        Some((t, nd)) if t <= t1 => {
                            node = nd;
                            break;
                        }
                        Some(_) => {}
                    }
                }
                continue;
            }
            sort_far_to_near(&mut buf, m);
            for &e in &buf[..m - 1] {
                stack.push(e);
            }
            node = buf[m - 1].1;
        }
    }

    /// Calls `f` with the input index of every triangle whose bounding box (grown by
    /// `inflate`) overlaps `aabb` (closed intervals), in a deterministic order.
    pub fn query_aabb(&self, aabb: &Aabb, mut f: impl FnMut(u32)) {
        if self.nodes.is_empty() || aabb.is_empty() {
            return;
        }
        let mut stack = Stack::<u32>::new();
        stack.push(0);
        while let Some(node) = stack.pop() {
            let n = &self.nodes[node as usize];
            for c in 0..4 {
                if !overlaps(&n.lane_box(c), aabb) {
                    continue;
                }
                if n.leaf & (1 << c) != 0 {
                    let first = MAX_LEAF * n.child[c] as usize;
                    for s in first..first + n.count[c] as usize {
                        if overlaps(&self.prim_bounds[s], aabb) {
                            f(self.prim_ids[s]);
                        }
                    }
                } else {
                    stack.push(n.child[c]);
                }
            }
        }
    }

    /// Calls `f` with the input index of every triangle whose bounding box (grown by
    /// `inflate`) the segment `t_min ..= t_max` of `ray` passes through, nearer subtrees
    /// first, until `f` breaks. Returns whether it broke. This is the hook for ε-fat rays: with
    /// a tree built by [`Bvh::build_inflated`]`(…, ε)` every triangle within ε of the segment
    /// is a candidate.
    pub fn for_each_ray_candidate(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        mut f: impl FnMut(u32) -> ControlFlow<()>,
    ) -> bool {
        if self.nodes.is_empty()
            || !ray.is_finite()
            || !matches!(
                t_min.partial_cmp(&t_max),
                Some(Ordering::Less | Ordering::Equal)
            )
        {
            return false;
        }
        let r = RayData::new(ray, self.radius);
        let rf = RayF64::new(ray);
        let (t0, t1) = (f32_down(t_min), f32_up(t_max));
        let mut stack = Stack::<u32>::new();
        let mut node = 0u32;
        loop {
            let n = &self.nodes[node as usize];
            let (mask, tn) = r.lanes(n, t0, t1);
            let mut buf = [(0f32, 0u32); 4];
            let mut m = 0;
            let mut leaves = mask & n.leaf as u32;
            while leaves != 0 {
                let c = leaves.trailing_zeros() as usize;
                leaves &= leaves - 1;
                let first = MAX_LEAF * n.child[c] as usize;
                for s in first..first + n.count[c] as usize {
                    if ray_box(&rf, &self.prim_bounds[s], t_min, t_max)
                        && f(self.prim_ids[s]).is_break()
                    {
                        return true;
                    }
                }
            }
            let mut inner = mask & !(n.leaf as u32);
            while inner != 0 {
                let c = inner.trailing_zeros() as usize;
                inner &= inner - 1;
                buf[m] = (tn[c], n.child[c]);
                m += 1;
            }
            if m == 0 {
                match stack.pop() {
                    Some(x) => node = x,
                    None => return false,
                }
                continue;
            }
            sort_far_to_near(&mut buf, m);
            for &(_, child) in &buf[..m - 1] {
                stack.push(child);
            }
            node = buf[m - 1].1;
        }
    }

    /// [`Bvh::any_hit`] that also counts the nodes visited and the leaf packets tested:
    /// `(hit, nodes, packets)` (for benchmarks and tuning).
    pub fn any_hit_stats(&self, ray: &Ray, t_min: f64, t_max: f64) -> (bool, usize, usize) {
        let mut counters = [0usize; 2];
        let hit = self.any_hit_core(ray, t_min, t_max, |_| false, &mut counters);
        (hit, counters[0], counters[1])
    }
}

impl Bvh {
    /// Calls `f` with the input index of every triangle whose box (grown by `inflate`)
    /// `overlaps` accepts, descending only into nodes whose boxes it accepts: a query for
    /// any convex region (e.g. a swath plane thickened by ε) given a conservative box test.
    pub fn query_where(&self, overlaps: impl Fn(&Aabb) -> bool, mut f: impl FnMut(u32)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = Stack::<u32>::new();
        stack.push(0);
        while let Some(node) = stack.pop() {
            let n = &self.nodes[node as usize];
            for c in 0..4 {
                if !overlaps(&n.lane_box(c)) {
                    continue;
                }
                if n.leaf & (1 << c) != 0 {
                    let first = MAX_LEAF * n.child[c] as usize;
                    for s in first..first + n.count[c] as usize {
                        if overlaps(&self.prim_bounds[s]) {
                            f(self.prim_ids[s]);
                        }
                    }
                } else {
                    stack.push(n.child[c]);
                }
            }
        }
    }
}

impl Bvh {
    /// Calls `f` with `(key, triangle)` for every triangle whose box (grown by `inflate`)
    /// `entry` accepts, in nondecreasing order of `key` = `entry` of that box, visiting
    /// nodes best-first by `entry` of their boxes, until `f` breaks; returns whether it
    /// broke. `entry` maps a box to where a query region first meets it (e.g. the entry
    /// parameter of an ε-fat segment) or `None`; it must not decrease from a box to a box
    /// inside it. Lets a fat ray visit faces in order of distance from its origin and stop
    /// at its blocker. Ties are broken by slot, so the order is deterministic.
    pub fn for_each_by_entry(
        &self,
        entry: impl Fn(&Aabb) -> Option<f64>,
        mut f: impl FnMut(f64, u32) -> ControlFlow<()>,
    ) -> bool {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        #[derive(PartialEq)]
        struct Key(f64);
        impl Eq for Key {}
        impl PartialOrd for Key {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        impl Ord for Key {
            fn cmp(&self, o: &Self) -> Ordering {
                self.0.total_cmp(&o.0)
            }
        }
        if self.nodes.is_empty() {
            return false;
        }
        // (key, 0 = triangle slot / 1 = node, index): triangles first at equal keys.
        let mut heap = BinaryHeap::new();
        heap.push(Reverse((Key(f64::NEG_INFINITY), 1u8, 0u32)));
        while let Some(Reverse((Key(k), kind, i))) = heap.pop() {
            if kind == 0 {
                if f(k, self.prim_ids[i as usize]).is_break() {
                    return true;
                }
                continue;
            }
            let n = &self.nodes[i as usize];
            for c in 0..4 {
                let Some(t) = entry(&n.lane_box(c)) else {
                    continue;
                };
                let t = t.max(k);
                if n.leaf & (1 << c) != 0 {
                    let first = MAX_LEAF * n.child[c] as usize;
                    for slot in first..first + n.count[c] as usize {
                        if let Some(tp) = entry(&self.prim_bounds[slot]) {
                            heap.push(Reverse((Key(tp.max(t)), 0, slot as u32)));
                        }
                    }
                } else {
                    heap.push(Reverse((Key(t), 1, n.child[c])));
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::ray::{intersect_triangle, is_degenerate};
    use proptest::prelude::*;

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn f(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn v(&mut self, s: f64) -> DVec3 {
            DVec3::new(self.f() - 0.5, self.f() - 0.5, self.f() - 0.5) * s
        }
    }

    fn random_tris(rng: &mut Rng, n: usize, size: f64) -> Vec<[DVec3; 3]> {
        (0..n)
            .map(|_| {
                let c = rng.v(10.0);
                [c + rng.v(size), c + rng.v(size), c + rng.v(size)]
            })
            .collect()
    }

    fn brute_closest(tris: &[[DVec3; 3]], ray: &Ray, t0: f64, t1: f64) -> Option<(f64, u32)> {
        let mut best: Option<(f64, u32)> = None;
        for (i, t) in tris.iter().enumerate() {
            if let Some((th, _, _)) = intersect_triangle(ray, t, t0, t1) {
                if best.is_none() || th < best.unwrap().0 {
                    best = Some((th, i as u32));
                }
            }
        }
        best
    }

    fn check_structure(bvh: &Bvh, tris: &[[DVec3; 3]]) {
        // Every non-degenerate triangle exactly once; each inside its leaf's box; every
        // child box inside its parent's.
        let mut seen = vec![false; tris.len()];
        let mut stack = vec![(
            0u32,
            1u32,
            Aabb::from_points(&[DVec3::splat(-1e300), DVec3::splat(1e300)]),
        )];
        let mut max_depth = 0;
        let mut slots = 0;
        while let Some((node, d, parent)) = stack.pop() {
            let n = &bvh.nodes[node as usize];
            for c in 0..4 {
                let bx = n.lane_box(c);
                if n.leaf & (1 << c) != 0 {
                    max_depth = max_depth.max(d);
                    let first = MAX_LEAF * n.child[c] as usize;
                    let count = n.count[c] as usize;
                    assert!(count <= MAX_LEAF);
                    if count > 0 {
                        assert!(parent.min.cmple(bx.min).all() && parent.max.cmpge(bx.max).all());
                    }
                    slots += count;
                    for s in first..first + count {
                        let id = bvh.prim_ids[s] as usize;
                        assert!(!seen[id]);
                        seen[id] = true;
                        for p in &tris[id] {
                            assert!(bx.min.cmple(*p).all() && bx.max.cmpge(*p).all());
                        }
                    }
                } else {
                    assert!(parent.min.cmple(bx.min).all() && parent.max.cmpge(bx.max).all());
                    stack.push((n.child[c], d + 1, bx));
                }
            }
        }
        assert_eq!(slots, bvh.len());
        for (i, t) in tris.iter().enumerate() {
            assert_eq!(seen[i], !is_degenerate(t), "triangle {i}");
        }
        assert_eq!(max_depth, bvh.depth());
    }

    #[test]
    fn bvh_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Bvh>();
    }

    #[test]
    fn structure_and_determinism() {
        let mut rng = Rng(12345);
        let tris = random_tris(&mut rng, 20_000, 0.3);
        let a = Bvh::build(&tris);
        check_structure(&a, &tris);
        // Same tree with one thread.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = pool.install(|| Bvh::build(&tris));
        assert_eq!(a.nodes, b.nodes);
        assert_eq!(a.prim_ids, b.prim_ids);
        assert_eq!(a.corners, b.corners);
        // (Bit patterns: vertex 0 is NaN.)
        assert_eq!(format!("{:?}", a.verts), format!("{:?}", b.verts));
    }

    #[test]
    fn empty_and_all_degenerate() {
        let bvh = Bvh::build(&[]);
        let r = Ray::new(DVec3::ZERO, DVec3::X);
        assert!(bvh.is_empty());
        assert!(!bvh.any_hit(&r, 0.0, f64::INFINITY));
        assert!(bvh.closest_hit(&r, 0.0, f64::INFINITY).is_none());
        let mut n = 0;
        bvh.query_aabb(
            &Aabb::from_points(&[DVec3::splat(-1e9), DVec3::splat(1e9)]),
            |_| n += 1,
        );
        assert_eq!(n, 0);
        let d = [[DVec3::ZERO, DVec3::X, DVec3::X * 2.0]; 3];
        let bvh = Bvh::build(&d);
        assert!(bvh.is_empty());
        assert_eq!(bvh.input_len(), 3);
        assert!(!bvh.any_hit(&Ray::new(DVec3::new(0.5, 0.0, 1.0), -DVec3::Z), 0.0, 10.0));
    }

    #[test]
    fn single_triangle_and_small_trees() {
        let t = [[DVec3::ZERO, DVec3::X, DVec3::Y]];
        let bvh = Bvh::build(&t);
        assert_eq!(bvh.node_count(), 1);
        let r = Ray::new(DVec3::new(0.2, 0.2, 1.0), -DVec3::Z);
        let h = bvh.closest_hit(&r, 0.0, 10.0).unwrap();
        assert_eq!((h.t, h.prim, h.u, h.v), (1.0, 0, 0.2, 0.2));
        assert!(bvh.any_hit(&r, 0.0, 10.0));
        assert!(!bvh.any_hit(&r, 0.0, 1.0));
        assert!(!bvh.any_hit_filtered(&r, 0.0, 10.0, |p| p == 0));
    }

    #[test]
    fn degenerate_triangles_are_skipped_but_ids_kept() {
        let t = [
            [DVec3::ZERO, DVec3::X, DVec3::X * 3.0], // collinear
            [DVec3::ZERO, DVec3::X, DVec3::Y],       // real
            [DVec3::ZERO, DVec3::ZERO, DVec3::ZERO], // point
            [DVec3::new(f64::NAN, 0.0, 0.0), DVec3::X, DVec3::Y], // NaN
            [DVec3::Z * -1.0, DVec3::X - DVec3::Z, DVec3::Y - DVec3::Z], // real, below
        ];
        let bvh = Bvh::build(&t);
        assert_eq!(bvh.len(), 2);
        let r = Ray::new(DVec3::new(0.1, 0.0, 1.0), -DVec3::Z);
        let h = bvh.closest_hit(&r, 0.0, 10.0).unwrap();
        assert_eq!(h.prim, 1);
        let h = bvh
            .closest_hit(&Ray::new(DVec3::new(0.1, 0.1, 1.0), -DVec3::Z), 1.5, 10.0)
            .unwrap();
        assert_eq!(h.prim, 4);
        // A ray through the collinear triangle's line hits only the real triangle's edge.
        let r = Ray::new(DVec3::new(0.5, 1e-300, 1.0), -DVec3::Z);
        assert_eq!(bvh.closest_hit(&r, 0.0, 10.0).map(|h| h.prim), Some(1));
    }

    #[test]
    fn axis_parallel_rays() {
        // A grid of axis-aligned unit squares in all three orientations, rays along axes,
        // including rays lying exactly in box faces (0 · ∞ in the slab test).
        let mut tris = Vec::new();
        for i in 0..5 {
            let o = i as f64;
            // z = o plane square [0,1]²
            let (a, b, c, d) = (
                DVec3::new(0.0, 0.0, o),
                DVec3::new(1.0, 0.0, o),
                DVec3::new(1.0, 1.0, o),
                DVec3::new(0.0, 1.0, o),
            );
            tris.push([a, b, c]);
            tris.push([a, c, d]);
            // x = o + 10 plane square
            let s = |y: f64, z: f64| DVec3::new(o + 10.0, y, z);
            tris.push([s(0.0, 0.0), s(1.0, 0.0), s(1.0, 1.0)]);
            tris.push([s(0.0, 0.0), s(1.0, 1.0), s(0.0, 1.0)]);
        }
        let bvh = Bvh::build(&tris);
        for (o, d) in [
            (DVec3::new(0.5, 0.5, -1.0), DVec3::Z),
            (DVec3::new(0.5, 0.5, 10.0), -DVec3::Z),
            (DVec3::new(0.0, 0.0, -1.0), DVec3::Z), // through a corner, in box faces
            (DVec3::new(1.0, 0.5, -1.0), DVec3::Z), // along a box face
            (DVec3::new(0.5, 1.0, -1.0), DVec3::Z),
            (DVec3::new(0.0, 0.5, 0.5), DVec3::X), // from inside the z-squares' column
            (DVec3::new(-5.0, 0.0, 0.0), DVec3::X), // exactly along edges of boxes
            (DVec3::new(-5.0, 1.0, 1.0), DVec3::X),
            (DVec3::new(12.5, 0.5, 0.5), -DVec3::X),
            (DVec3::new(0.5, -3.0, 2.0), DVec3::Y), // in the plane z = 2: det 0, no hit
            (DVec3::new(0.5, -3.0, 2.5), DVec3::Y),
        ] {
            let r = Ray::new(o, d);
            for t1 in [f64::INFINITY, 3.5] {
                let brute = brute_closest(&tris, &r, 0.0, t1);
                let h = bvh.closest_hit(&r, 0.0, t1);
                assert_eq!(h.map(|h| h.t), brute.map(|b| b.0), "{o} {d} {t1}");
                assert_eq!(bvh.any_hit(&r, 0.0, t1), brute.is_some());
            }
        }
        let r = Ray::new(DVec3::new(0.5, 0.5, -1.0), DVec3::Z);
        assert_eq!(bvh.closest_hit(&r, 0.0, 100.0).unwrap().t, 1.0);
        let r = Ray::new(DVec3::new(-5.0, 0.5, 0.5), DVec3::X);
        assert_eq!(bvh.closest_hit(&r, 0.0, 100.0).unwrap().t, 15.0);
    }

    #[test]
    fn no_leak_through_shared_edges() {
        // Fans of triangles around shared edges/vertices with rays aimed exactly at points on
        // shared edges and at shared vertices, from many directions.
        let mut rng = Rng(99);
        for _ in 0..200 {
            let a = rng.v(4.0);
            let b = rng.v(4.0);
            let c = rng.v(4.0);
            let d = rng.v(4.0);
            // Triangles (a, b, c) and (b, a, d) share edge a–b.
            let tris = [[a, b, c], [b, a, d]];
            let bvh = Bvh::build(&tris);
            for _ in 0..50 {
                let s = rng.f();
                let target = if rng.next().is_multiple_of(8) {
                    a
                } else {
                    a + (b - a) * s
                };
                let origin = target + rng.v(10.0);
                let dir = target - origin;
                let r = Ray::new(origin, dir);
                // The target lies on both triangles' closures: a hit is required whichever
                // side the ray comes from.
                assert!(bvh.any_hit(&r, 0.0, 2.0), "leak at {target}");
                let h = bvh.closest_hit(&r, 0.0, 2.0).expect("closest");
                assert!((h.t - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn grazing_shared_edge_of_mesh() {
        // A closed regular tetrahedron-like fan (octahedron): rays through every edge midpoint
        // and vertex from the centre outward must hit.
        let v = [
            DVec3::X,
            -DVec3::X,
            DVec3::Y,
            -DVec3::Y,
            DVec3::Z,
            -DVec3::Z,
        ];
        let mut tris = Vec::new();
        for &(i, j) in &[(0, 2), (2, 1), (1, 3), (3, 0)] {
            tris.push([v[i], v[j], v[4]]);
            tris.push([v[j], v[i], v[5]]);
        }
        let bvh = Bvh::build(&tris);
        for i in 0..6 {
            assert!(bvh.any_hit(&Ray::new(DVec3::ZERO, v[i]), 0.0, 2.0));
            for j in 0..6 {
                if v[i].dot(v[j]) == 0.0 {
                    let m = (v[i] + v[j]) * 0.5;
                    let r = Ray::new(DVec3::ZERO, m);
                    let h = bvh.closest_hit(&r, 0.0, 10.0).unwrap();
                    assert!((h.t - 1.0).abs() < 1e-12);
                    // From outside, inward through the edge midpoint.
                    let r = Ray::new(m * 3.0, -m);
                    assert!(bvh.any_hit(&r, 0.0, 10.0));
                    // Grazing: tangent to the (convex) surface, touching only the edge.
                    let dir = m.cross(v[j] - v[i]);
                    let r = Ray::new(m - dir * 5.0, dir);
                    let h = bvh.closest_hit(&r, 0.0, 10.0).expect("grazing ray leaked");
                    assert!((h.t - 5.0).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn by_entry_visits_every_accepted_triangle_in_key_order() {
        let mut rng = Rng(11);
        let tris = random_tris(&mut rng, 400, 0.3);
        let bvh = Bvh::build(&tris);
        // Key: distance of the box's nearest point from a plane x = −2 (a sweep along x),
        // accepting boxes whose y range contains 0.
        let entry = |b: &Aabb| (b.min.y <= 0.0 && b.max.y >= 0.0).then_some(b.min.x + 2.0);
        let mut seen = Vec::new();
        bvh.for_each_by_entry(entry, |k, t| {
            seen.push((k, t));
            ControlFlow::Continue(())
        });
        assert!(seen.windows(2).all(|w| w[0].0 <= w[1].0));
        let mut got: Vec<u32> = seen.iter().map(|x| x.1).collect();
        got.sort_unstable();
        let mut want: Vec<u32> = (0..tris.len() as u32)
            .filter(|&i| !is_degenerate(&tris[i as usize]))
            .filter(|&i| entry(&Aabb::from_points(tris[i as usize].iter())).is_some())
            .collect();
        want.sort_unstable();
        assert_eq!(got, want);
        // Breaking stops the walk.
        let mut n = 0;
        assert!(bvh.for_each_by_entry(entry, |_, _| {
            n += 1;
            if n == 3 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        }));
        assert_eq!(n, 3);
    }

    #[test]
    fn query_aabb_matches_brute_force() {
        let mut rng = Rng(7);
        let mut tris = random_tris(&mut rng, 3000, 0.5);
        tris.push([DVec3::ZERO, DVec3::X, DVec3::X * 2.0]); // degenerate: never reported
        for inflate in [0.0, 0.05] {
            let bvh = Bvh::build_inflated(&tris, inflate);
            check_structure(&bvh, &tris);
            for _ in 0..100 {
                let c = rng.v(10.0);
                let q = Aabb::from_points(&[c, c + rng.v(2.0)]);
                let mut got = Vec::new();
                bvh.query_aabb(&q, |p| got.push(p));
                got.sort_unstable();
                // `query_where` with the same box test finds the same triangles.
                let mut got_where = Vec::new();
                bvh.query_where(|b| overlaps(b, &q), |p| got_where.push(p));
                got_where.sort_unstable();
                assert_eq!(got_where, got);
                let want: Vec<u32> = (0..tris.len() as u32)
                    .filter(|&i| {
                        let t = &tris[i as usize];
                        !is_degenerate(t)
                            && overlaps(&Aabb::from_points(t.iter()).inflated(inflate), &q)
                    })
                    .collect();
                assert_eq!(got, want);
            }
        }
    }

    #[test]
    fn ray_candidates_cover_fat_neighbourhood() {
        let mut rng = Rng(3);
        let tris = random_tris(&mut rng, 2000, 0.4);
        let eps = 0.05;
        let bvh = Bvh::build_inflated(&tris, eps);
        let exact = Bvh::build(&tris);
        for _ in 0..200 {
            let o = rng.v(12.0);
            let d = rng.v(2.0);
            let r = Ray::new(o, d);
            let mut got = Vec::new();
            bvh.for_each_ray_candidate(&r, 0.0, 1.0, |p| {
                got.push(p);
                ControlFlow::Continue(())
            });
            got.sort_unstable();
            // Every triangle whose vertex is within eps of the segment must be a candidate.
            for (i, t) in tris.iter().enumerate() {
                let near = t.iter().any(|p| {
                    let s = ((*p - o).dot(d) / d.length_squared()).clamp(0.0, 1.0);
                    (o + d * s).distance(*p) < eps
                });
                if near {
                    assert!(got.binary_search(&(i as u32)).is_ok());
                }
            }
            // And exact closest_hit is unaffected by inflation.
            assert_eq!(
                bvh.closest_hit(&r, 0.0, 1.0).map(|h| h.t),
                exact.closest_hit(&r, 0.0, 1.0).map(|h| h.t)
            );
        }
    }

    fn arb_vec(s: f64) -> impl Strategy<Value = DVec3> {
        (-s..s, -s..s, -s..s).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    fn arb_tris() -> impl Strategy<Value = Vec<[DVec3; 3]>> {
        prop::collection::vec(
            (
                arb_vec(5.0),
                arb_vec(1.5),
                arb_vec(1.5),
                arb_vec(1.5),
                0u8..16,
            )
                .prop_map(|(c, a, b, d, kind)| match kind {
                    // Some axis-aligned and some degenerate triangles among random ones.
                    0 => [c + a, c + b, c + a + (b - a) * 0.5],
                    1 => [
                        c,
                        c + DVec3::new(a.x, 0.0, 0.0),
                        c + DVec3::new(0.0, b.y, 0.0),
                    ],
                    _ => [c + a, c + b, c + d],
                }),
            0..300,
        )
    }

    fn arb_ray() -> impl Strategy<Value = Ray> {
        (arb_vec(8.0), arb_vec(1.0), 0u8..8).prop_map(|(o, d, kind)| {
            let d = match kind {
                0 => DVec3::new(d.x, 0.0, 0.0),
                1 => DVec3::new(0.0, d.y, d.z),
                _ => d,
            };
            Ray::new(o, d)
        })
    }

    /// Checks every query of the BVH against brute force over `tris` for `rays`.
    fn check_against_brute_force(
        tris: &[[DVec3; 3]],
        rays: &[Ray],
        t0: f64,
        t1: f64,
        inflate: f64,
    ) -> Result<(), TestCaseError> {
        let bvh = Bvh::build_inflated(tris, inflate);
        let mut queries = Vec::new();
        let mut expected = Vec::new();
        for r in rays {
            let brute = brute_closest(tris, r, t0, t1);
            let h = bvh.closest_hit(r, t0, t1);
            prop_assert_eq!(h.map(|h| h.t), brute.map(|b| b.0));
            if let Some(h) = h {
                let (t, u, v) = intersect_triangle(r, &tris[h.prim as usize], t0, t1).unwrap();
                prop_assert_eq!((t, u, v), (h.t, h.u, h.v));
            }
            prop_assert_eq!(bvh.any_hit(r, t0, t1), brute.is_some());
            prop_assert_eq!(bvh.any_hit_stats(r, t0, t1).0, brute.is_some());
            queries.push((*r, t0, t1));
            expected.push(brute.is_some());
            // Filtering out the closest hit's triangle: any other hit?
            if let Some((_, p)) = brute {
                let other = tris
                    .iter()
                    .enumerate()
                    .any(|(i, t)| i as u32 != p && intersect_triangle(r, t, t0, t1).is_some());
                prop_assert_eq!(bvh.any_hit_filtered(r, t0, t1, |q| q == p), other);
            }
        }
        // Batched queries, with a few trivial ones mixed in.
        queries.push((Ray::new(DVec3::ZERO, DVec3::X), 1.0, 1.0));
        expected.push(false);
        queries.push((Ray::new(DVec3::splat(f64::NAN), DVec3::X), 0.0, 1.0));
        expected.push(false);
        let mut got = vec![true; queries.len()];
        bvh.any_hit_batch(&queries, &mut got);
        prop_assert_eq!(&got, &expected);
        // Batched with a filter skipping every triangle: nothing is hit.
        bvh.any_hit_batch_filtered(&queries, &mut got, |_, _| true);
        prop_assert!(got.iter().all(|&g| !g));
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn matches_brute_force(
            tris in arb_tris(),
            rays in prop::collection::vec(arb_ray(), 1..40),
            t0 in prop::sample::select(vec![0.0, 0.5]),
            t1 in prop::sample::select(vec![1.0, 5.0, f64::INFINITY]),
            inflate in prop::sample::select(vec![0.0, 0.1]),
        ) {
            check_against_brute_force(&tris, &rays, t0, t1, inflate)?;
        }

        /// Far from the origin, small triangles (below f32 resolution there) and rays with
        /// tiny direction components (1/d beyond f32 range): the f32 box tests must stay
        /// conservative.
        #[test]
        fn matches_brute_force_far_and_tiny(
            tris in arb_tris(),
            rays in prop::collection::vec(arb_ray(), 1..40),
            offset in prop::sample::select(vec![1e5, -3e7]),
            scale in prop::sample::select(vec![1e-3, 1e-6]),
            tiny in prop::sample::select(vec![1e-30, 1e-45, 1e-300]),
        ) {
            let o = DVec3::new(offset, -0.5 * offset, 0.25 * offset);
            let tris: Vec<[DVec3; 3]> =
                tris.iter().map(|t| t.map(|p| o + p * scale)).collect();
            let rays: Vec<Ray> = rays
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let mut d = r.dir;
                    if i % 3 == 0 {
                        d.y = tiny;
                    }
                    Ray::new(o + r.origin * scale, d)
                })
                .collect();
            check_against_brute_force(&tris, &rays, 0.0, f64::INFINITY, 0.0)?;
        }
    }
}
