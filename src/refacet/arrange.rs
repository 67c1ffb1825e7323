//! The planar arrangement of one face: boundary nodes (corners, edge splits), interior nodes
//! (segment endpoints, crossings) and, per input segment, a chain of nodes. Refined until no
//! two chain edges cross and no node lies within the tolerance of a chain edge, so that the
//! constraints handed to spade never conflict.

use std::collections::HashMap;

use glam::DVec2;

use super::predicates::orient2d;
use super::{FaceInput, RefacetError, RefacetStats, Segment2, MAX_ROUNDS};

/// `merge_tol` is raised to at least this times the longest edge (float rounding).
const TOL_FLOOR_REL: f64 = 1e-12;
/// A crossing kept as an interior point must be at least this (times the longest edge)
/// inside every edge line: far above rounding, so it is strictly inside the boundary polygon.
const MARGIN_REL: f64 = 1e-13;
/// Endpoints on an edge may snap this many tolerances to a split or corner (counted).
const FAR_SNAP: f64 = 4.0;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum NodeKind {
    Corner(u8),
    Split { edge: u8, t: f64 },
    Interior,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Node {
    pub p: DVec2,
    pub kind: NodeKind,
}

impl Node {
    /// The boundary edges the node lies on, as a bit set.
    fn edge_mask(&self) -> u8 {
        match self.kind {
            NodeKind::Corner(k) => (1 << k) | (1 << ((k + 2) % 3)),
            NodeKind::Split { edge, .. } => 1 << edge,
            NodeKind::Interior => 0,
        }
    }
}

struct Chain {
    seg: usize,
    tag: u32,
    /// The clipped input segment: a chain only takes in nodes near *it*, so a chain cannot
    /// drift, node by node, onto a nearly parallel neighbour.
    orig: [DVec2; 2],
    nodes: Vec<u32>,
}

pub(super) fn dist_to_segment(p: DVec2, [a, b]: [DVec2; 2]) -> f64 {
    let d = b - a;
    let l2 = d.length_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).length()
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Origin {
    /// A segment endpoint: on an edge only at a split or corner.
    Endpoint,
    /// A segment crossing the boundary polygon: same rule.
    EdgeCrossing,
    /// Two segments crossing: may stay interior if strictly inside.
    Crossing,
}

/// A node to insert on a chain edge.
#[derive(Clone, Copy)]
struct Insert {
    edge: u32,
    node: u32,
    /// Parameter along the edge from its smaller to its larger node index.
    param: f64,
    /// Made by a crossing: must be inserted even if the chain already visits the node.
    crossing: bool,
}

/// What the triangulation needs, in output order.
pub(super) struct Planar {
    /// Corners, splits in edge order, then the interior nodes in use.
    pub nodes: Vec<Node>,
    /// The boundary cycle, counter-clockwise from corner 0.
    pub polygon: Vec<u32>,
    /// Interior and boundary chain edges (smaller index first), sorted, with their tags.
    pub constraints: Vec<([u32; 2], Vec<u32>)>,
}

pub(super) struct Arrangement {
    tol: f64,
    margin: f64,
    corners: [DVec2; 3],
    edge_len: [f64; 3],
    nodes: Vec<Node>,
    /// Edge k's boundary path: corner k, its splits in order, corner k+1.
    edge_paths: [Vec<u32>; 3],
    polygon: Vec<u32>,
    /// Interior nodes by `tol`-sized cell.
    interior_cells: HashMap<(i64, i64), Vec<u32>>,
    chains: Vec<Chain>,
    /// The previous round's edges (sorted) and node count at its start: pairs of old edges
    /// and (old edge, old node) were tested then and cannot have changed (nodes never move,
    /// edges are fixed by their ends), so later rounds test only what is new.
    prev_edges: Vec<(u32, u32)>,
    prev_nodes: usize,
}

/// spade refuses coordinates with 0 < |x| < MIN_ALLOWED_VALUE: flush them to 0, once, before
/// any predicate sees them.
fn flush(p: DVec2) -> DVec2 {
    let f = |x: f64| {
        if x != 0.0 && x.abs() < spade::MIN_ALLOWED_VALUE {
            0.0
        } else {
            x
        }
    };
    DVec2::new(f(p.x), f(p.y))
}

fn minmax(a: u32, b: u32) -> (u32, u32) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

impl Arrangement {
    pub fn new(input: &FaceInput, merge_tol: f64) -> Self {
        let c = input.corners.map(flush);
        let edge_len = [0, 1, 2].map(|k| (c[(k + 1) % 3] - c[k]).length());
        let longest = edge_len[0].max(edge_len[1]).max(edge_len[2]);
        let mut nodes: Vec<Node> = (0..3)
            .map(|k| Node {
                p: c[k],
                kind: NodeKind::Corner(k as u8),
            })
            .collect();
        let mut edge_paths: [Vec<u32>; 3] = Default::default();
        for k in 0..3 {
            let k1 = (k + 1) % 3;
            edge_paths[k].push(k as u32);
            for &t in &input.edge_splits[k] {
                edge_paths[k].push(nodes.len() as u32);
                nodes.push(Node {
                    // The same weights as the recipe (1 − t, t): neighbours agree.
                    p: flush(c[k] * (1.0 - t) + c[k1] * t),
                    kind: NodeKind::Split { edge: k as u8, t },
                });
            }
            edge_paths[k].push(k1 as u32);
        }
        let polygon = edge_paths
            .iter()
            .flat_map(|p| p[..p.len() - 1].iter().copied())
            .collect();
        Arrangement {
            tol: merge_tol.max(TOL_FLOOR_REL * longest),
            margin: MARGIN_REL * longest,
            corners: c,
            edge_len,
            nodes,
            edge_paths,
            polygon,
            interior_cells: HashMap::new(),
            chains: Vec::new(),
            prev_edges: Vec::new(),
            prev_nodes: 0,
        }
    }

    fn pos(&self, n: u32) -> DVec2 {
        self.nodes[n as usize].p
    }

    fn mask(&self, n: u32) -> u8 {
        self.nodes[n as usize].edge_mask()
    }

    /// Both nodes on one boundary edge: the chain edge between them runs along the boundary.
    fn on_boundary(&self, (a, b): (u32, u32)) -> bool {
        self.mask(a) & self.mask(b) != 0
    }

    /// Signed distance to edge k's line, positive inside.
    fn dist_to_edge(&self, k: usize, p: DVec2) -> f64 {
        let c = self.corners;
        (c[(k + 1) % 3] - c[k]).perp_dot(p - c[k]) / self.edge_len[k]
    }

    /// Clips a segment to the triangle grown by `tol / 2` (Liang–Barsky on the three edge
    /// half-planes, plus a cap across each acute corner so the grown tip stays near the
    /// corner). Segments along an edge whose float positions fall just outside are kept; the
    /// clipped ends are within `tol` of an edge and snap to its corners and splits.
    fn clip(&self, a: DVec2, b: DVec2) -> Option<(DVec2, DVec2)> {
        let c = self.corners;
        let d = b - a;
        let grow = 0.5 * self.tol;
        let (mut s0, mut s1) = (0.0f64, 1.0f64);
        let mut planes: Vec<(DVec2, DVec2, f64)> = Vec::with_capacity(6);
        for k in 0..3 {
            // Inward normal n of edge k: n·(p − c_k) ≥ −grow.
            let e = (c[(k + 1) % 3] - c[k]) / self.edge_len[k];
            planes.push((c[k], e.perp(), grow));
        }
        for k in 0..3 {
            let e0 = (c[(k + 1) % 3] - c[k]).normalize();
            let e1 = (c[(k + 2) % 3] - c[k]).normalize();
            if e0.dot(e1) > 0.0 {
                planes.push((c[k], (e0 + e1).normalize(), grow));
            }
        }
        for (o, n, g) in planes {
            let fa = n.dot(a - o) + g;
            let fb = n.dot(b - o) + g;
            if fa >= 0.0 && fb >= 0.0 {
                continue;
            }
            if fa < 0.0 && fb < 0.0 {
                return None;
            }
            let s = fa / (fa - fb);
            if fa < 0.0 {
                s0 = s0.max(s);
            } else {
                s1 = s1.min(s);
            }
        }
        if !(s0 < s1) {
            return None;
        }
        let na = if s0 > 0.0 { flush(a + d * s0) } else { a };
        let nb = if s1 < 1.0 { flush(a + d * s1) } else { b };
        Some((na, nb))
    }

    /// A point near the boundary goes to a corner or split. `Ok(None)`: not near the boundary
    /// (or a crossing that may stay interior). `Err((edge, distance))`: no split close enough.
    fn place_boundary(
        &self,
        p: DVec2,
        origin: Origin,
        stats: &mut RefacetStats,
    ) -> Result<Option<u32>, (u8, f64)> {
        let mut best: Option<(f64, u32)> = None;
        let mut nearest_edge = (f64::INFINITY, 0u8);
        let mut min_d = f64::INFINITY;
        for k in 0..3 {
            let d = self.dist_to_edge(k, p);
            min_d = min_d.min(d);
            if !(d <= self.tol) {
                continue;
            }
            if d.abs() < nearest_edge.0 {
                nearest_edge = (d.abs(), k as u8);
            }
            for &n in &self.edge_paths[k] {
                let dist = (self.pos(n) - p).length();
                if best.is_none_or(|(bd, bn)| dist < bd || (dist == bd && n < bn)) {
                    best = Some((dist, n));
                }
            }
        }
        let Some((dist, n)) = best else {
            return Ok(None);
        };
        if dist <= self.tol {
            return Ok(Some(n));
        }
        if origin == Origin::Crossing && min_d > self.margin {
            return Ok(None);
        }
        if dist <= FAR_SNAP * self.tol {
            stats.endpoints_snapped_far += 1;
            return Ok(Some(n));
        }
        Err((nearest_edge.1, dist))
    }

    fn cell(&self, p: DVec2) -> (i64, i64) {
        (
            (p.x / self.tol).floor() as i64,
            (p.y / self.tol).floor() as i64,
        )
    }

    /// The nearest interior node within `tol` (ties to the lower index).
    fn nearest_interior(&self, p: DVec2) -> Option<u32> {
        let (kx, ky) = self.cell(p);
        let mut best: Option<(f64, u32)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                let Some(list) = self.interior_cells.get(&(kx + dx, ky + dy)) else {
                    continue;
                };
                for &n in list {
                    let d = (self.pos(n) - p).length();
                    if d <= self.tol && best.is_none_or(|(bd, bn)| d < bd || (d == bd && n < bn)) {
                        best = Some((d, n));
                    }
                }
            }
        }
        best.map(|b| b.1)
    }

    fn new_interior(&mut self, p: DVec2) -> u32 {
        let id = self.nodes.len() as u32;
        self.nodes.push(Node {
            p,
            kind: NodeKind::Interior,
        });
        let key = self.cell(p);
        self.interior_cells.entry(key).or_default().push(id);
        id
    }

    /// Interior points → nodes: each joins an existing node within `tol`; the rest are merged
    /// among themselves by union-find over "closer than `tol`" and each cluster becomes one
    /// node at its most central member. The partition does not depend on any iteration order.
    fn place_interior(&mut self, pts: &[DVec2], stats: &mut RefacetStats) -> Vec<u32> {
        let mut out = vec![u32::MAX; pts.len()];
        let mut pending = Vec::new();
        for (i, &p) in pts.iter().enumerate() {
            match self.nearest_interior(p) {
                Some(n) => {
                    out[i] = n;
                    stats.points_merged += 1;
                }
                None => pending.push(i),
            }
        }
        if pending.is_empty() {
            return out;
        }
        // Cells of tol/2: points sharing a cell are closer than tol; points closer than tol
        // are at most two cells apart.
        let h = self.tol * 0.5;
        let key = |p: DVec2| ((p.x / h).floor() as i64, (p.y / h).floor() as i64);
        let mut cells: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (k, &i) in pending.iter().enumerate() {
            cells.entry(key(pts[i])).or_default().push(k);
        }
        let mut keys: Vec<(i64, i64)> = cells.keys().copied().collect();
        keys.sort_unstable();
        let mut dsu = Dsu::new(pending.len());
        for key in &keys {
            let m = &cells[key];
            for &k in &m[1..] {
                dsu.union(m[0], k);
            }
        }
        let tol2 = self.tol * self.tol;
        for key in &keys {
            let m = &cells[key];
            for dx in -2..=2 {
                for dy in -2..=2 {
                    let other = (key.0 + dx, key.1 + dy);
                    if other <= *key {
                        continue;
                    }
                    let Some(o) = cells.get(&other) else {
                        continue;
                    };
                    if dsu.find(m[0]) == dsu.find(o[0]) {
                        continue;
                    }
                    'pairs: for &a in m {
                        for &b in o {
                            if (pts[pending[a]] - pts[pending[b]]).length_squared() <= tol2 {
                                dsu.union(a, b);
                                break 'pairs;
                            }
                        }
                    }
                }
            }
        }
        // Clusters in order of their smallest member (the root). The representative is the
        // member nearest the coordinate-wise median: a real point (so inside the face), and
        // in a dense fan it sits in the core, not pulled by the long tail of crossings of
        // nearly parallel pairs that union-find chains in.
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); pending.len()];
        for k in 0..pending.len() {
            let r = dsu.find(k);
            members[r].push(k);
        }
        let mut node_of = vec![u32::MAX; pending.len()];
        for (root, m) in members.iter().enumerate() {
            if m.is_empty() {
                continue;
            }
            let p = |k: usize| pts[pending[k]];
            let rep = if m.len() == 1 {
                p(m[0])
            } else {
                let mut xs: Vec<f64> = m.iter().map(|&k| p(k).x).collect();
                let mut ys: Vec<f64> = m.iter().map(|&k| p(k).y).collect();
                xs.sort_by(f64::total_cmp);
                ys.sort_by(f64::total_cmp);
                let med = DVec2::new(xs[(xs.len() - 1) / 2], ys[(ys.len() - 1) / 2]);
                let mut best = m[0];
                for &k in &m[1..] {
                    if (p(k) - med).length_squared() < (p(best) - med).length_squared() {
                        best = k;
                    }
                }
                p(best)
            };
            stats.points_merged += m.len() as u64 - 1;
            node_of[root] = match self.nearest_interior(rep) {
                Some(n) => {
                    stats.points_merged += 1;
                    n
                }
                None => self.new_interior(rep),
            };
        }
        for (k, &i) in pending.iter().enumerate() {
            out[i] = node_of[dsu.find(k)];
        }
        out
    }

    /// Clips the segments and places their endpoints: one two-node chain per segment left.
    pub fn add_segments(
        &mut self,
        segs: &[Segment2],
        stats: &mut RefacetStats,
    ) -> Result<(), RefacetError> {
        let mut pending_pts = Vec::new();
        let mut pending_slots = Vec::new();
        for (i, s) in segs.iter().enumerate() {
            let Some((a, b)) = self.clip(flush(s.a), flush(s.b)) else {
                stats.segments_outside += 1;
                continue;
            };
            if (b - a).length() < self.tol {
                stats.segments_dropped_short += 1;
                continue;
            }
            let chain = self.chains.len();
            let mut ends = [u32::MAX; 2];
            for (e, p) in [a, b].into_iter().enumerate() {
                match self.place_boundary(p, Origin::Endpoint, stats) {
                    Ok(Some(n)) => ends[e] = n,
                    Ok(None) => {
                        pending_pts.push(p);
                        pending_slots.push((chain, e));
                    }
                    Err((edge, distance)) => {
                        return Err(RefacetError::MissingSplit {
                            segment: i,
                            tag: s.tag,
                            edge,
                            point: p,
                            distance,
                            tol: self.tol,
                        })
                    }
                }
            }
            self.chains.push(Chain {
                seg: i,
                tag: s.tag,
                orig: [a, b],
                nodes: ends.to_vec(),
            });
        }
        let ids = self.place_interior(&pending_pts, stats);
        for (&(chain, e), id) in pending_slots.iter().zip(ids) {
            self.chains[chain].nodes[e] = id;
        }
        let mut chains = std::mem::take(&mut self.chains);
        chains.retain(|c| {
            let keep = c.nodes[0] != c.nodes[1];
            if !keep {
                stats.segments_dropped_short += 1;
            }
            keep
        });
        for c in &mut chains {
            c.nodes = self.normalize(&c.nodes);
        }
        self.chains = chains;
        Ok(())
    }

    /// Replaces chain edges that run along a boundary edge by that edge's boundary path, and
    /// removes repeated nodes.
    fn normalize(&self, nodes: &[u32]) -> Vec<u32> {
        let mut out = Vec::with_capacity(nodes.len());
        out.push(nodes[0]);
        for w in nodes.windows(2) {
            let (a, b) = (w[0], w[1]);
            if a == b {
                continue;
            }
            let common = self.mask(a) & self.mask(b);
            if common != 0 {
                let path = &self.edge_paths[common.trailing_zeros() as usize];
                let ia = path.iter().position(|&n| n == a).unwrap_or(0);
                let ib = path.iter().position(|&n| n == b).unwrap_or(0);
                if ia < ib {
                    out.extend_from_slice(&path[ia + 1..ib]);
                } else if ib < ia {
                    out.extend(path[ib + 1..ia].iter().rev());
                }
            }
            if out.last() != Some(&b) {
                out.push(b);
            }
        }
        out
    }

    fn chain_edges(&self) -> Vec<(u32, u32)> {
        let mut edges: Vec<(u32, u32)> = self
            .chains
            .iter()
            .flat_map(|c| c.nodes.windows(2))
            .filter(|w| w[0] != w[1])
            .map(|w| minmax(w[0], w[1]))
            .collect();
        edges.sort_unstable();
        edges.dedup();
        edges
    }

    /// The first chain using edge `e` (for error messages).
    fn chain_of_edge(&self, e: (u32, u32)) -> (usize, u32) {
        self.chains
            .iter()
            .find(|c| c.nodes.windows(2).any(|w| minmax(w[0], w[1]) == e))
            .map(|c| (c.seg, c.tag))
            .unwrap_or((usize::MAX, 0))
    }

    /// The crossing point of (a, b) and (c, d) if they cross properly (exact signs). Edges
    /// whose ends all lie within `tol` of the other's line overlap, they do not cross: where
    /// rounding puts their crossing is arbitrary (it moves with an ulp of the face frame), and
    /// the overlap is resolved by the ends' incidences instead.
    fn proper_crossing(&self, (a, b): (u32, u32), (c, d): (u32, u32)) -> Option<DVec2> {
        let (p, q, r, s) = (self.pos(a), self.pos(b), self.pos(c), self.pos(d));
        let opposite = |x: f64, y: f64| (x > 0.0 && y < 0.0) || (x < 0.0 && y > 0.0);
        let (or, os) = (orient2d(p, q, r), orient2d(p, q, s));
        if !opposite(or, os) {
            return None;
        }
        let op = orient2d(r, s, p);
        let oq = orient2d(r, s, q);
        if !opposite(op, oq) {
            return None;
        }
        // orient2d is twice the triangle's area: distance × the base's length.
        let near = |o: f64, base: f64| o.abs() <= self.tol * base;
        let (pq, rs) = ((q - p).length(), (s - r).length());
        if near(or, pq) && near(os, pq) && near(op, rs) && near(oq, rs) {
            return None;
        }
        let t = (op / (op - oq)).clamp(0.0, 1.0);
        Some(flush(p + (q - p) * t))
    }

    /// Parameter on (a, b) if node n lies within `tol` of its interior and is not within
    /// `tol` of its ends (those count as the end itself).
    fn incidence(&self, n: u32, (a, b): (u32, u32)) -> Option<f64> {
        if n == a || n == b {
            return None;
        }
        let (pa, pb, pn) = (self.pos(a), self.pos(b), self.pos(n));
        let d = pb - pa;
        let l2 = d.length_squared();
        if !(l2 > 0.0) {
            return None;
        }
        let t = (pn - pa).dot(d) / l2;
        if !(t > 0.0 && t < 1.0) {
            return None;
        }
        if d.perp_dot(pn - pa).abs() > self.tol * l2.sqrt() {
            return None;
        }
        if (pn - pa).length() <= self.tol || (pn - pb).length() <= self.tol {
            return None;
        }
        Some(t)
    }

    fn param(&self, n: u32, (a, b): (u32, u32)) -> f64 {
        let (pa, pb) = (self.pos(a), self.pos(b));
        let d = pb - pa;
        (self.pos(n) - pa).dot(d) / d.length_squared()
    }

    /// Rounds until nothing changes (or [`MAX_ROUNDS`]).
    pub fn refine(&mut self, stats: &mut RefacetStats) -> Result<(), RefacetError> {
        for _ in 0..MAX_ROUNDS {
            stats.rounds += 1;
            if !self.round(stats)? {
                return Ok(());
            }
        }
        stats.rounds_capped += 1;
        Ok(())
    }

    /// One round: find crossings and near-incidences on the current chain edges, place the
    /// crossing points, split the chains. Returns whether any chain changed.
    fn round(&mut self, stats: &mut RefacetStats) -> Result<bool, RefacetError> {
        let edges = self.chain_edges();
        if edges.is_empty() {
            return Ok(false);
        }
        let n_chain = edges.len();
        let n = self.polygon.len();
        let mut all = edges.clone();
        all.extend((0..n).map(|i| minmax(self.polygon[i], self.polygon[(i + 1) % n])));
        // Fixed edges are never split: the polygon, and chain edges along it.
        let fixed: Vec<bool> = all
            .iter()
            .enumerate()
            .map(|(i, &e)| i >= n_chain || self.on_boundary(e))
            .collect();

        let c = self.corners;
        let pad = 2.0 * self.tol;
        let lo = c[0].min(c[1]).min(c[2]) - DVec2::splat(pad);
        let hi = c[0].max(c[1]).max(c[2]) + DVec2::splat(pad);
        let mut grid = Grid::new(lo, hi, all.len());
        for (i, &(a, b)) in all.iter().enumerate() {
            grid.add_segment(i as u32, self.pos(a), self.pos(b), pad);
        }
        let new: Vec<bool> = all
            .iter()
            .map(|e| self.prev_edges.binary_search(e).is_err())
            .collect();
        let old_nodes = self.prev_nodes as u32;
        self.prev_nodes = self.nodes.len();

        let mut inserts = Vec::new();
        grid.for_each_node_pair(&self.nodes, |e, node| {
            let e = e as usize;
            if fixed[e] || (!new[e] && node < old_nodes) {
                return;
            }
            if let Some(param) = self.incidence(node, all[e]) {
                inserts.push(Insert {
                    edge: e as u32,
                    node,
                    param,
                    crossing: false,
                });
            }
        });

        let mut cands = Vec::new();
        grid.for_each_pair(&new, |i, j| {
            let (i, j) = (i as usize, j as usize);
            if fixed[i] && fixed[j] {
                return;
            }
            let ((a, b), (c, d)) = (all[i], all[j]);
            if a == c || a == d || b == c || b == d {
                return;
            }
            if let Some(x) = self.proper_crossing(all[i], all[j]) {
                cands.push((i, j, x));
            }
        });
        stats.crossings += cands.len() as u64;

        let mut resolved = Vec::with_capacity(cands.len());
        let mut pending_pts = Vec::new();
        let mut pending_idx = Vec::new();
        for (ci, &(i, j, x)) in cands.iter().enumerate() {
            let origin = if fixed[i] || fixed[j] {
                Origin::EdgeCrossing
            } else {
                Origin::Crossing
            };
            match self.place_boundary(x, origin, stats) {
                Ok(Some(node)) => resolved.push((ci, node)),
                Ok(None) => {
                    pending_pts.push(x);
                    pending_idx.push(ci);
                }
                Err((edge, distance)) => {
                    let free = if fixed[i] { j } else { i };
                    let (segment, tag) = self.chain_of_edge(all[free]);
                    return Err(RefacetError::MissingSplit {
                        segment,
                        tag,
                        edge,
                        point: x,
                        distance,
                        tol: self.tol,
                    });
                }
            }
        }
        let ids = self.place_interior(&pending_pts, stats);
        resolved.extend(pending_idx.into_iter().zip(ids));
        for (ci, node) in resolved {
            let (i, j, _) = cands[ci];
            for e in [i, j] {
                let (a, b) = all[e];
                if fixed[e] || node == a || node == b {
                    continue;
                }
                inserts.push(Insert {
                    edge: e as u32,
                    node,
                    param: self.param(node, all[e]),
                    crossing: true,
                });
            }
        }
        // Edges found crossing are split now, but another chain's insert may re-create one
        // in the same round: they count as new if they come back. (Edges whose near-node
        // inserts were refused by a chain's band stay old: retesting them finds the same.)
        let mut touched = vec![false; all.len()];
        for &(i, j, _) in &cands {
            touched[i] = true;
            touched[j] = true;
        }
        self.prev_edges = all
            .iter()
            .zip(&touched)
            .filter(|(_, &t)| !t)
            .map(|(&e, _)| e)
            .collect();
        self.prev_edges.sort_unstable();
        Ok(self.apply(&edges, inserts))
    }

    /// Splits the chains at the inserts. Returns whether any chain changed.
    fn apply(&mut self, edges: &[(u32, u32)], mut inserts: Vec<Insert>) -> bool {
        if inserts.is_empty() {
            return false;
        }
        inserts.sort_by(|x, y| x.edge.cmp(&y.edge).then(x.node.cmp(&y.node)));
        inserts.dedup_by(|later, earlier| {
            let same = later.edge == earlier.edge && later.node == earlier.node;
            if same {
                earlier.crossing |= later.crossing;
            }
            same
        });
        inserts.sort_by(|x, y| {
            x.edge
                .cmp(&y.edge)
                .then(x.param.total_cmp(&y.param))
                .then(x.node.cmp(&y.node))
        });
        let mut start = vec![0usize; edges.len() + 1];
        for ins in &inserts {
            start[ins.edge as usize + 1] += 1;
        }
        for i in 0..edges.len() {
            start[i + 1] += start[i];
        }

        let mut stamp = vec![u32::MAX; self.nodes.len()];
        let mut changed = false;
        let mut chains = std::mem::take(&mut self.chains);
        let (nodes, tol) = (&self.nodes, self.tol);
        for (ci, chain) in chains.iter_mut().enumerate() {
            let ci = ci as u32;
            for &n in &chain.nodes {
                stamp[n as usize] = ci;
            }
            let mut out = Vec::with_capacity(chain.nodes.len() + 2);
            out.push(chain.nodes[0]);
            for w in chain.nodes.windows(2) {
                let (a, b) = (w[0], w[1]);
                if a != b {
                    let Ok(e) = edges.binary_search(&minmax(a, b)) else {
                        unreachable!("chain edge missing from the edge list");
                    };
                    let group = &inserts[start[e]..start[e + 1]];
                    let orig = chain.orig;
                    let mut take = |ins: &Insert| {
                        // A near node joins only if it is in this chain's ε-band; a crossing
                        // node always (else the constraints would cross).
                        let near_ok = ins.crossing
                            || (stamp[ins.node as usize] != ci
                                && dist_to_segment(nodes[ins.node as usize].p, orig) <= tol);
                        if !near_ok || out.last() == Some(&ins.node) {
                            return;
                        }
                        stamp[ins.node as usize] = ci;
                        out.push(ins.node);
                    };
                    if a < b {
                        group.iter().for_each(&mut take);
                    } else {
                        group.iter().rev().for_each(&mut take);
                    }
                }
                if out.last() != Some(&b) {
                    out.push(b);
                }
            }
            let out = self.normalize(&out);
            if out != chain.nodes {
                changed = true;
                chain.nodes = out;
            }
        }
        self.chains = chains;
        changed
    }

    /// Drops short sub-segments and unused interior nodes; renumbers for output.
    pub fn finish(self, stats: &mut RefacetStats) -> Planar {
        let mut keyed: Vec<((u32, u32), u32)> = Vec::new();
        let mut dropped: Vec<(u32, u32)> = Vec::new();
        for chain in &self.chains {
            for w in chain.nodes.windows(2) {
                if w[0] == w[1] {
                    continue;
                }
                let e = minmax(w[0], w[1]);
                if !self.on_boundary(e) && (self.pos(e.0) - self.pos(e.1)).length() < self.tol {
                    dropped.push(e);
                    continue;
                }
                keyed.push((e, chain.tag));
            }
        }
        dropped.sort_unstable();
        dropped.dedup();
        stats.subsegments_dropped_short += dropped.len() as u64;
        keyed.sort_unstable();
        keyed.dedup();

        let mut used: Vec<bool> = self
            .nodes
            .iter()
            .map(|n| n.kind != NodeKind::Interior)
            .collect();
        for &((a, b), _) in &keyed {
            used[a as usize] = true;
            used[b as usize] = true;
        }
        let mut remap = vec![u32::MAX; self.nodes.len()];
        let mut nodes = Vec::new();
        for (i, node) in self.nodes.iter().enumerate() {
            if used[i] {
                remap[i] = nodes.len() as u32;
                nodes.push(*node);
            }
        }
        let mut constraints: Vec<([u32; 2], Vec<u32>)> = Vec::new();
        for ((a, b), tag) in keyed {
            let e = [remap[a as usize], remap[b as usize]];
            match constraints.last_mut() {
                Some((last, tags)) if *last == e => tags.push(tag),
                _ => constraints.push((e, vec![tag])),
            }
        }
        Planar {
            nodes,
            polygon: self.polygon.iter().map(|&n| remap[n as usize]).collect(),
            constraints,
        }
    }
}

struct Dsu(Vec<usize>);

impl Dsu {
    fn new(n: usize) -> Self {
        Dsu((0..n).collect())
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]];
            x = self.0[x];
        }
        x
    }

    /// The smaller root wins, so every root is its cluster's smallest member.
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.0[hi] = lo;
        }
    }
}

/// A uniform grid over the face for the broad phase: about one cell per edge, each edge
/// registered in the cells its padded sweep touches, so a fan through one point costs its
/// real crossings and not all pairs of the face.
struct Grid {
    lo: DVec2,
    cell: DVec2,
    g: usize,
    cells: Vec<Vec<u32>>,
    /// Per segment, the cells it was registered in.
    seg_cells: Vec<Vec<u32>>,
}

impl Grid {
    const MAX_SIDE: usize = 256;

    fn new(lo: DVec2, hi: DVec2, items: usize) -> Self {
        let g = ((items as f64).sqrt().ceil() as usize).clamp(1, Self::MAX_SIDE);
        let ext = (hi - lo).max(DVec2::splat(f64::MIN_POSITIVE));
        Grid {
            lo,
            cell: ext / g as f64,
            g,
            cells: vec![Vec::new(); g * g],
            seg_cells: Vec::new(),
        }
    }

    fn index(&self, v: f64, lo: f64, cell: f64) -> usize {
        let c = ((v - lo) / cell).floor();
        if !(c > 0.0) {
            0
        } else if c >= (self.g - 1) as f64 {
            self.g - 1
        } else {
            c as usize
        }
    }

    fn col(&self, x: f64) -> usize {
        self.index(x, self.lo.x, self.cell.x)
    }

    fn row(&self, y: f64) -> usize {
        self.index(y, self.lo.y, self.cell.y)
    }

    /// Segments must be added with ids 0, 1, 2, … in order.
    fn add_segment(&mut self, id: u32, a: DVec2, b: DVec2, pad: f64) {
        debug_assert_eq!(id as usize, self.seg_cells.len());
        let mut mine = Vec::new();
        let c0 = self.col(a.x.min(b.x) - pad);
        let c1 = self.col(a.x.max(b.x) + pad);
        let d = b - a;
        for c in c0..=c1 {
            let (ylo, yhi) = if c0 == c1 || d.x == 0.0 {
                (a.y.min(b.y), a.y.max(b.y))
            } else {
                // The part of the segment over this column (padded).
                let x0 = if c == 0 {
                    f64::NEG_INFINITY
                } else {
                    self.lo.x + c as f64 * self.cell.x - pad
                };
                let x1 = if c == self.g - 1 {
                    f64::INFINITY
                } else {
                    self.lo.x + (c + 1) as f64 * self.cell.x + pad
                };
                let (sa, sb) = ((x0 - a.x) / d.x, (x1 - a.x) / d.x);
                let s0 = sa.min(sb).max(0.0);
                let s1 = sa.max(sb).min(1.0);
                if s0 > s1 {
                    continue;
                }
                let (y0, y1) = (a.y + d.y * s0, a.y + d.y * s1);
                (y0.min(y1), y0.max(y1))
            };
            let r0 = self.row(ylo - pad);
            let r1 = self.row(yhi + pad);
            for r in r0..=r1 {
                self.cells[r * self.g + c].push(id);
                mine.push((r * self.g + c) as u32);
            }
        }
        self.seg_cells.push(mine);
    }

    /// Calls `f(i, j)` (i < j) once for each pair of segments sharing a cell of which at
    /// least one is `new`: no sort, no duplicate list (a mark per segment), so a fan through
    /// one cell costs its pairs once.
    fn for_each_pair(&self, new: &[bool], mut f: impl FnMut(u32, u32)) {
        let mut mark = vec![u32::MAX; self.seg_cells.len()];
        for (i, cells) in self.seg_cells.iter().enumerate() {
            if !new[i] {
                continue;
            }
            let i = i as u32;
            for &c in cells {
                for &j in &self.cells[c as usize] {
                    // A pair of two new segments is reported from its smaller one.
                    if j == i || (new[j as usize] && j < i) || mark[j as usize] == i {
                        continue;
                    }
                    mark[j as usize] = i;
                    f(i.min(j), i.max(j));
                }
            }
        }
    }

    /// Calls `f(edge, node)` for the pairs sharing a cell; each pair once (a node is in one
    /// cell). Not collected: a dense fan makes millions of pairs.
    fn for_each_node_pair(&self, nodes: &[Node], mut f: impl FnMut(u32, u32)) {
        let mut by_cell: Vec<Vec<u32>> = vec![Vec::new(); self.cells.len()];
        for (i, n) in nodes.iter().enumerate() {
            by_cell[self.row(n.p.y) * self.g + self.col(n.p.x)].push(i as u32);
        }
        for (cell, ns) in self.cells.iter().zip(&by_cell) {
            for &e in cell {
                for &n in ns {
                    f(e, n);
                }
            }
        }
    }
}
