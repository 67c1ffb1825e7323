//! BVH construction: a binary tree by binned SAH (in parallel, deterministic), then collapsed
//! into the 4-wide nodes that [`super::Bvh`] traverses.

use glam::DVec3;

use crate::geom::Aabb;

/// Maximum triangles per leaf: a leaf is one packet of two triangles tested together.
pub const MAX_LEAF: usize = 2;
/// SAH bins per axis (fewer for nodes with fewer triangles).
const BINS: usize = 32;
/// SAH cost of one node traversal relative to one leaf test (a packet of `MAX_LEAF`
/// triangles tested together); a subtree of `n` triangles costs about `n / MAX_LEAF` leaf
/// tests.
const COST_TRAVERSAL: f64 = 1.0;
const COST_LEAF: f64 = 1.0;
/// Below this depth splits are SAH; deeper, object-median (bounds the binary depth by
/// `MAX_SAH_DEPTH + 32`).
const MAX_SAH_DEPTH: u32 = 48;
/// Upper bound of the binary tree's depth in interior levels.
pub(crate) const MAX_DEPTH: usize = MAX_SAH_DEPTH as usize + 33;
/// Subtrees at least this large are built in parallel.
const PARALLEL_MIN: usize = 4096;

/// A box as plain arrays with NaN-free fast min/max (inputs are finite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct B {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

impl B {
    pub const EMPTY: B = B {
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
    };

    #[inline(always)]
    fn grow(&mut self, o: &B) {
        for a in 0..3 {
            self.lo[a] = if o.lo[a] < self.lo[a] {
                o.lo[a]
            } else {
                self.lo[a]
            };
            self.hi[a] = if o.hi[a] > self.hi[a] {
                o.hi[a]
            } else {
                self.hi[a]
            };
        }
    }

    #[inline(always)]
    fn grow_point(&mut self, p: &[f64; 3]) {
        for (a, &x) in p.iter().enumerate() {
            self.lo[a] = if x < self.lo[a] { x } else { self.lo[a] };
            self.hi[a] = if x > self.hi[a] { x } else { self.hi[a] };
        }
    }

    #[inline(always)]
    fn half_area(&self) -> f64 {
        let e = [
            self.hi[0] - self.lo[0],
            self.hi[1] - self.lo[1],
            self.hi[2] - self.lo[2],
        ];
        if e[0] < 0.0 || e[1] < 0.0 || e[2] < 0.0 {
            return 0.0;
        }
        e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
    }

    pub fn is_empty(&self) -> bool {
        !(self.lo[0] <= self.hi[0] && self.lo[1] <= self.hi[1] && self.lo[2] <= self.hi[2])
    }

    pub fn from_aabb(b: &Aabb) -> B {
        B {
            lo: b.min.to_array(),
            hi: b.max.to_array(),
        }
    }

    pub fn to_aabb(self) -> Aabb {
        Aabb {
            min: DVec3::from_array(self.lo),
            max: DVec3::from_array(self.hi),
        }
    }
}

/// What the build needs per triangle, moved around with it while partitioning (so that the
/// build reads memory sequentially).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PrimRef {
    /// Node-box bounds of the triangle (already grown as the tree needs them); its centre is
    /// the centroid the splits bin.
    pub b: B,
    /// Index in the input slice.
    pub id: u32,
}

impl PrimRef {
    #[inline(always)]
    fn centroid(&self, a: usize) -> f64 {
        0.5 * (self.b.lo[a] + self.b.hi[a])
    }
}

/// The largest f32 ≤ x (−∞ for NaN).
#[inline]
pub(crate) fn f32_down(x: f64) -> f32 {
    if x.is_nan() {
        return f32::NEG_INFINITY;
    }
    let f = x as f32;
    if (f as f64) <= x {
        f
    } else {
        next_toward_neg_inf(f)
    }
}

/// The smallest f32 ≥ x (+∞ for NaN).
#[inline]
pub(crate) fn f32_up(x: f64) -> f32 {
    if x.is_nan() {
        return f32::INFINITY;
    }
    let f = x as f32;
    if (f as f64) >= x {
        f
    } else {
        -next_toward_neg_inf(-f)
    }
}

fn next_toward_neg_inf(f: f32) -> f32 {
    if f == f32::NEG_INFINITY {
        return f;
    }
    if f == 0.0 {
        return -f32::from_bits(1);
    }
    let b = f.to_bits();
    if f > 0.0 {
        f32::from_bits(b - 1)
    } else {
        f32::from_bits(b + 1)
    }
}

/// A child link of the binary tree: an interior node or a leaf (triangle slot range).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Link {
    Node(u32),
    Leaf { first: u32, count: u32 },
}

/// A binary node: its two children's boxes (f32, rounded outward) and links.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Node2 {
    pub lo: [[f32; 3]; 2],
    pub hi: [[f32; 3]; 2],
    pub link: [Link; 2],
    /// Split axis: child 0 holds the lower centroids along it.
    pub axis: u8,
}

#[derive(Clone, Copy)]
struct ChildRef {
    bounds: B,
    link: Link,
}

fn rounded(b: &B) -> ([f32; 3], [f32; 3]) {
    if b.is_empty() {
        ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3])
    } else {
        (b.lo.map(f32_down), b.hi.map(f32_up))
    }
}

impl Node2 {
    fn new(c: [ChildRef; 2], axis: u8) -> Node2 {
        let (l0, h0) = rounded(&c[0].bounds);
        let (l1, h1) = rounded(&c[1].bounds);
        Node2 {
            lo: [l0, l1],
            hi: [h0, h1],
            link: [c[0].link, c[1].link],
            axis,
        }
    }
}

/// The binary tree: nodes in depth-first order (root first when `root` is a node), and the
/// input indices reordered into leaf order.
pub(crate) struct Tree2 {
    pub nodes: Vec<Node2>,
    /// The root link and its (rounded) box.
    pub root: Link,
    pub root_lo: [f32; 3],
    pub root_hi: [f32; 3],
    pub root_bounds: B,
    pub order: Vec<u32>,
}

/// Builds the binary tree over `refs` (the triangles to include).
pub(crate) fn build_tree2(mut refs: Vec<PrimRef>) -> Tree2 {
    let mut nodes = Vec::with_capacity(refs.len() / 2 + 1);
    let root = build_level(&mut refs, 0, 1, &mut nodes, &mut Scratch::new());
    let (root_lo, root_hi) = rounded(&root.bounds);
    Tree2 {
        nodes,
        root: root.link,
        root_lo,
        root_hi,
        root_bounds: root.bounds,
        order: refs.iter().map(|r| r.id).collect(),
    }
}

fn build_level(
    refs: &mut [PrimRef],
    offset: u32,
    depth: u32,
    out: &mut Vec<Node2>,
    scratch: &mut Scratch,
) -> ChildRef {
    let mut bounds = B::EMPTY;
    let mut cb = B::EMPTY;
    for r in refs.iter() {
        bounds.grow(&r.b);
        cb.grow_point(&[r.centroid(0), r.centroid(1), r.centroid(2)]);
    }
    let n = refs.len();
    let (mid, axis) = match choose_split(refs, &bounds, &cb, depth, scratch) {
        None => {
            return ChildRef {
                bounds,
                link: Link::Leaf {
                    first: offset,
                    count: n as u32,
                },
            }
        }
        Some(split) => split,
    };
    let me = out.len();
    out.push(Node2::new(
        [ChildRef {
            bounds: B::EMPTY,
            link: Link::Node(0),
        }; 2],
        0,
    ));
    let (l, r) = refs.split_at_mut(mid);
    let roff = offset + mid as u32;
    let (cl, cr) = if n >= PARALLEL_MIN {
        let ((mut cl, lv), (mut cr, rv)) = rayon::join(
            || {
                let mut v = Vec::new();
                let c = build_level(l, offset, depth + 1, &mut v, scratch);
                (c, v)
            },
            || {
                let mut v = Vec::new();
                let c = build_level(r, roff, depth + 1, &mut v, &mut Scratch::new());
                (c, v)
            },
        );
        let base = out.len() as u32;
        append_shifted(out, lv, base);
        shift(&mut cl.link, base);
        let base = out.len() as u32;
        append_shifted(out, rv, base);
        shift(&mut cr.link, base);
        (cl, cr)
    } else {
        let cl = build_level(l, offset, depth + 1, out, scratch);
        let cr = build_level(r, roff, depth + 1, out, scratch);
        (cl, cr)
    };
    out[me] = Node2::new([cl, cr], axis);
    ChildRef {
        bounds,
        link: Link::Node(me as u32),
    }
}

fn shift(link: &mut Link, base: u32) {
    if let Link::Node(i) = link {
        *i += base;
    }
}

fn append_shifted(out: &mut Vec<Node2>, nodes: Vec<Node2>, base: u32) {
    out.extend(nodes.into_iter().map(|mut node| {
        for l in &mut node.link {
            shift(l, base);
        }
        node
    }));
}

/// Per-thread bins of `choose_split`, reused from node to node.
struct Scratch {
    bin_bounds: [[B; BINS]; 3],
    bin_count: [[u32; BINS]; 3],
}

impl Scratch {
    fn new() -> Box<Scratch> {
        Box::new(Scratch {
            bin_bounds: [[B::EMPTY; BINS]; 3],
            bin_count: [[0; BINS]; 3],
        })
    }
}

/// Decides leaf (`None`) or split; on a split, partitions `refs` and returns the size of the
/// left part (in `1..n`) and the split axis.
fn choose_split(
    refs: &mut [PrimRef],
    bounds: &B,
    cb: &B,
    depth: u32,
    scratch: &mut Scratch,
) -> Option<(usize, u8)> {
    let n = refs.len();
    if n <= 1 {
        return None;
    }
    let extent = [
        cb.hi[0] - cb.lo[0],
        cb.hi[1] - cb.lo[1],
        cb.hi[2] - cb.lo[2],
    ];
    if depth > MAX_SAH_DEPTH {
        return Some(median_split(refs, extent));
    }
    let bins = n.clamp(2, BINS);
    let mut scale = [0.0; 3];
    for a in 0..3 {
        if extent[a] > 0.0 && extent[a].is_finite() {
            scale[a] = bins as f64 / extent[a];
        }
    }
    // Binned SAH over all three axes in one pass over the triangles.
    let Scratch {
        bin_bounds,
        bin_count,
    } = scratch;
    for a in 0..3 {
        bin_bounds[a][..bins].fill(B::EMPTY);
        bin_count[a][..bins].fill(0);
    }
    for r in refs.iter() {
        for a in 0..3 {
            let k = bin_of(r.centroid(a), cb.lo[a], scale[a], bins);
            bin_count[a][k] += 1;
            bin_bounds[a][k].grow(&r.b);
        }
    }
    let mut best: Option<(f64, usize, usize)> = None; // (cost, axis, split bin)
    for a in 0..3 {
        if scale[a] == 0.0 {
            continue;
        }
        // right_area[s], right_count[s]: bins s.. ; splits at s in 1..bins.
        let mut right_area = [0f64; BINS];
        let mut right_count = [0u32; BINS];
        let mut acc = B::EMPTY;
        let mut cnt = 0;
        for s in (1..bins).rev() {
            acc.grow(&bin_bounds[a][s]);
            cnt += bin_count[a][s];
            right_area[s] = acc.half_area();
            right_count[s] = cnt;
        }
        let mut acc = B::EMPTY;
        let mut cnt = 0;
        for s in 1..bins {
            acc.grow(&bin_bounds[a][s - 1]);
            cnt += bin_count[a][s - 1];
            if cnt == 0 || right_count[s] == 0 {
                continue;
            }
            let cost = acc.half_area() * cnt as f64 + right_area[s] * right_count[s] as f64;
            let better = match best {
                Some((c, _, _)) => cost < c,
                None => true,
            };
            if better {
                best = Some((cost, a, s));
            }
        }
    }
    let area = bounds.half_area();
    let leaf_cost = COST_LEAF * n.div_ceil(MAX_LEAF) as f64;
    match best {
        Some((cost, axis, split)) => {
            let split_cost = if area > 0.0 {
                COST_TRAVERSAL + COST_LEAF / MAX_LEAF as f64 * cost / area
            } else {
                COST_TRAVERSAL + leaf_cost
            };
            if n <= MAX_LEAF && leaf_cost <= split_cost {
                return None;
            }
            let (lo, s) = (cb.lo[axis], scale[axis]);
            let mid = partition(refs, |r| bin_of(r.centroid(axis), lo, s, bins) < split);
            debug_assert!(mid > 0 && mid < n);
            Some((mid, axis as u8))
        }
        None if n <= MAX_LEAF => None,
        // All centroids coincide: split by position in the list.
        None => Some((n / 2, 0)),
    }
}

#[inline(always)]
fn bin_of(c: f64, lo: f64, scale: f64, bins: usize) -> usize {
    // Saturating conversion (negative or NaN → 0), to i32 since that is cheap on x86.
    let b = ((c - lo) * scale) as i32;
    b.clamp(0, bins as i32 - 1) as usize
}

/// In-place partition, elements with `pred` first. Deterministic.
fn partition(refs: &mut [PrimRef], pred: impl Fn(&PrimRef) -> bool) -> usize {
    let mut i = 0;
    let mut j = refs.len();
    while i < j {
        if pred(&refs[i]) {
            i += 1;
        } else {
            j -= 1;
            refs.swap(i, j);
        }
    }
    i
}

/// Object median along the longest centroid axis (ties by input index).
fn median_split(refs: &mut [PrimRef], ext: [f64; 3]) -> (usize, u8) {
    let axis = if ext[0] >= ext[1] && ext[0] >= ext[2] {
        0
    } else if ext[1] >= ext[2] {
        1
    } else {
        2
    };
    let mid = refs.len() / 2;
    refs.select_nth_unstable_by(mid, |a, b| {
        a.centroid(axis)
            .total_cmp(&b.centroid(axis))
            .then(a.id.cmp(&b.id))
    });
    (mid, axis as u8)
}

/// A 4-wide node: per child lane, its box (f32, conservative) and link.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct Node4 {
    /// `b[0..3]`: lower x, y, z per lane; `b[3..6]`: upper x, y, z per lane.
    pub b: [[f32; 4]; 6],
    /// Interior lane: node index. Leaf lane: its triangle packet.
    pub child: [u32; 4],
    /// Leaf lane: triangle count (0 for an empty lane).
    pub count: [u8; 4],
    /// Bit `c`: lane `c` is a leaf (or empty).
    pub leaf: u8,
    /// Per ray-direction octant (bit `a` set: negative direction along axis `a`), each
    /// lane's position (bits `2c..2c+2`, 0 = nearest) in the front-to-back order of the binary
    /// splits the lanes came from.
    pub rank: [u8; 8],
    _pad: [u8; 3],
}

impl Node4 {
    pub const EMPTY: Node4 = Node4 {
        b: [
            [f32::INFINITY; 4],
            [f32::INFINITY; 4],
            [f32::INFINITY; 4],
            [f32::NEG_INFINITY; 4],
            [f32::NEG_INFINITY; 4],
            [f32::NEG_INFINITY; 4],
        ],
        child: [0; 4],
        count: [0; 4],
        leaf: 0b1111,
        rank: [0b11_10_01_00; 8],
        _pad: [0; 3],
    };

    fn set(&mut self, c: usize, lo: [f32; 3], hi: [f32; 3], link: Link) {
        for a in 0..3 {
            self.b[a][c] = lo[a];
            self.b[a + 3][c] = hi[a];
        }
        match link {
            Link::Node(i) => {
                self.child[c] = i;
                self.count[c] = 0;
                self.leaf &= !(1 << c);
            }
            Link::Leaf { first, count } => {
                self.child[c] = first;
                self.count[c] = count as u8;
                self.leaf |= 1 << c;
            }
        }
    }

    /// Lane `c`'s box in f64.
    pub fn lane_box(&self, c: usize) -> Aabb {
        Aabb {
            min: DVec3::new(
                self.b[0][c] as f64,
                self.b[1][c] as f64,
                self.b[2][c] as f64,
            ),
            max: DVec3::new(
                self.b[3][c] as f64,
                self.b[4][c] as f64,
                self.b[5][c] as f64,
            ),
        }
    }
}

/// The 4-wide tree: nodes (root = node 0), the leaves' triangle ranges (`(first, count)` in
/// `Tree2::order`) indexed by packet, and the depth in 4-wide levels.
pub(crate) struct Tree4 {
    pub nodes: Vec<Node4>,
    pub leaves: Vec<(u32, u32)>,
    pub depth: u32,
}

/// SAH costs of the collapse: visiting a 4-wide node (four box tests) and testing a leaf
/// packet, per unit of box surface.
const COLLAPSE_NODE: f64 = 1.0;
const COLLAPSE_LEAF: f64 = 1.0;

fn half_area(lo: &[f32; 3], hi: &[f32; 3]) -> f64 {
    let e = [0, 1, 2].map(|a| (hi[a] as f64 - lo[a] as f64).max(0.0));
    e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
}

/// Per binary node `i` and lane budget `k` (2..=4): the least SAH cost of spreading its two
/// children over at most `k` lanes (`cost[i][k]`), and how many lanes go to child 0.
struct CollapseTable {
    cost: Vec<[f64; 5]>,
    split: Vec<[u8; 5]>,
}

impl CollapseTable {
    /// Cost of binary child link `link` (box area `area`) within at most `k ≥ 1` lanes, and
    /// whether it is opened (spread over several lanes) rather than kept as one lane.
    fn link(&self, link: Link, area: f64, k: usize) -> (f64, bool) {
        match link {
            Link::Leaf { .. } => (area * COLLAPSE_LEAF, false),
            Link::Node(m) => {
                let keep = area * COLLAPSE_NODE + self.cost[m as usize][4];
                if k >= 2 && self.cost[m as usize][k] < keep {
                    (self.cost[m as usize][k], true)
                } else {
                    (keep, false)
                }
            }
        }
    }

    /// Bottom-up over the binary tree (children come after parents in `t.nodes`).
    fn new(t: &Tree2) -> CollapseTable {
        let n = t.nodes.len();
        let mut table = CollapseTable {
            cost: vec![[f64::INFINITY; 5]; n],
            split: vec![[0; 5]; n],
        };
        for i in (0..n).rev() {
            let nd = &t.nodes[i];
            let a0 = half_area(&nd.lo[0], &nd.hi[0]);
            let a1 = half_area(&nd.lo[1], &nd.hi[1]);
            for k in 2..=4 {
                let mut best = (f64::INFINITY, 1u8);
                for j in 1..k {
                    let c = table.link(nd.link[0], a0, j).0 + table.link(nd.link[1], a1, k - j).0;
                    if c < best.0 {
                        best = (c, j as u8);
                    }
                }
                table.cost[i][k] = best.0;
                table.split[i][k] = best.1;
            }
        }
        table
    }
}

/// Collapses the binary tree into 4-wide nodes, SAH-optimally (bottom-up dynamic programming
/// over how many of a node's four lanes each binary subtree gets, in the spirit of Ylitie et
/// al. 2017). Leaves are numbered (as packets) in depth-first order.
pub(crate) fn collapse(t: &Tree2) -> Tree4 {
    let mut out = Tree4 {
        nodes: Vec::with_capacity(t.nodes.len() / 2 + 1),
        leaves: Vec::with_capacity(t.nodes.len() + 1),
        depth: 1,
    };
    match t.root {
        Link::Leaf { first, count } => {
            let mut n = Node4::EMPTY;
            out.leaves.push((first, count));
            n.set(0, t.root_lo, t.root_hi, Link::Leaf { first: 0, count });
            out.nodes.push(n);
        }
        Link::Node(i) => {
            let table = CollapseTable::new(t);
            out.depth = collapse_node(t, &table, i, &mut out);
        }
    }
    out
}

/// The binary subtree a 4-wide node is collapsed from: lanes and the splits above them.
enum Item {
    Lane([f32; 3], [f32; 3], Link),
    Split(u8, usize, usize),
}

/// Spreads binary node `node`'s children over `k` lanes as the table says, into `arena`;
/// returns the arena index of the split item.
fn spread(t: &Tree2, table: &CollapseTable, node: u32, k: usize, arena: &mut Vec<Item>) -> usize {
    let nd = &t.nodes[node as usize];
    let me = arena.len();
    arena.push(Item::Split(nd.axis, 0, 0));
    let j = table.split[node as usize][k] as usize;
    let mut kids = [0usize; 2];
    for (c, budget) in [(0, j), (1, k - j)] {
        let area = half_area(&nd.lo[c], &nd.hi[c]);
        let (_, open) = table.link(nd.link[c], area, budget);
        kids[c] = match (open, nd.link[c]) {
            (true, Link::Node(m)) => spread(t, table, m, budget, arena),
            _ => {
                arena.push(Item::Lane(nd.lo[c], nd.hi[c], nd.link[c]));
                arena.len() - 1
            }
        };
    }
    arena[me] = Item::Split(nd.axis, kids[0], kids[1]);
    me
}

fn collapse_node(t: &Tree2, table: &CollapseTable, node: u32, out: &mut Tree4) -> u32 {
    let me = out.nodes.len();
    out.nodes.push(Node4::EMPTY);
    let mut arena = Vec::with_capacity(8);
    spread(t, table, node, 4, &mut arena);
    // Lanes in left-to-right order, and the front-to-back order per octant.
    fn walk(arena: &[Item], k: usize, octant: Option<usize>, out: &mut Vec<usize>) {
        match arena[k] {
            Item::Lane(..) => out.push(k),
            Item::Split(axis, l, r) => {
                let flip = octant.is_some_and(|o| (o >> axis) & 1 == 1);
                let (a, b) = if flip { (r, l) } else { (l, r) };
                walk(arena, a, octant, out);
                walk(arena, b, octant, out);
            }
        }
    }
    let mut lanes = Vec::with_capacity(4);
    walk(&arena, 0, None, &mut lanes);
    let mut node4 = Node4::EMPTY;
    for oct in 0..8 {
        let mut seq = Vec::with_capacity(4);
        walk(&arena, 0, Some(oct), &mut seq);
        let mut code = 0u8;
        let mut used = 0u8;
        for (pos, k) in seq.iter().enumerate() {
            let lane = lanes.iter().position(|x| x == k).expect("lane") as u8;
            code |= lane << (2 * pos);
            used |= 1 << lane;
        }
        // Unused (empty) lanes fill the remaining positions.
        let mut pos = seq.len();
        for lane in 0..4u8 {
            if used & (1 << lane) == 0 {
                code |= lane << (2 * pos);
                pos += 1;
            }
        }
        // Invert: position of each lane.
        let mut rank = 0u8;
        for pos in 0..4 {
            let lane = (code >> (2 * pos)) & 3;
            rank |= (pos as u8) << (2 * lane);
        }
        node4.rank[oct] = rank;
    }
    // Leaf lanes first, so that a node's packets are adjacent.
    for (c, &k) in lanes.iter().enumerate() {
        if let Item::Lane(lo, hi, Link::Leaf { first, count }) = arena[k] {
            out.leaves.push((first, count));
            let packet = out.leaves.len() as u32 - 1;
            node4.set(
                c,
                lo,
                hi,
                Link::Leaf {
                    first: packet,
                    count,
                },
            );
        }
    }
    let mut depth = 0;
    for (c, &k) in lanes.iter().enumerate() {
        if let Item::Lane(lo, hi, Link::Node(i)) = arena[k] {
            let idx = out.nodes.len() as u32;
            depth = depth.max(collapse_node(t, table, i, out));
            node4.set(c, lo, hi, Link::Node(idx));
        }
    }
    out.nodes[me] = node4;
    depth + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_rounding_is_conservative() {
        for x in [0.1, -0.1, 1e-40, -1e-40, 0.0, 3.0, 1e39, -1e39, 16777217.0] {
            assert!((f32_down(x) as f64) <= x && (f32_up(x) as f64) >= x, "{x}");
        }
        assert_eq!(f32_down(f64::NAN), f32::NEG_INFINITY);
        assert_eq!(f32_up(f64::NAN), f32::INFINITY);
    }

    #[test]
    fn node4_is_two_cache_lines() {
        assert_eq!(std::mem::size_of::<Node4>(), 128);
    }
}
