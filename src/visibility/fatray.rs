//! Fat-ray casting (the paper's section 4.2.1 and section 5): a line of radius ε leaves the
//! light; the faces it meets are visited in order of distance along it, each stab is
//! classified ([`super::predicates::classify_stab`]), and every element the line touches
//! without being blocked is collected, until a blocker stops it:
//!
//! - a **full stab** of an occluder face;
//! - an **edge stab** of an edge whose faces lie on both sides of the plane through it and
//!   the line (the edge test, [`super::silhouette::classify_edge`]);
//! - a **vertex stab** of a vertex whose projected face wedges close a full turn (the vertex
//!   test, [`super::silhouette::classify_vertex`]);
//! - a **multi-face**: a multi stab (a face smaller than ε, a sliver) grows, through the
//!   topology, into the connected faces within ε of the line joined across edges that are
//!   not silhouettes for it; the set blocks when the line pierces it and no edge where the
//!   set ends (a silhouette or a border) comes within ε: the fat line is inside the set's
//!   projected contour;
//! - a **blocker fan**: unconnected faces (other components, or faces not joined through
//!   the topology) met within an ε depth of each other whose projections, seen from the
//!   line, cover the whole turn around it (surface contact, a crack narrower than ε).
//!
//! Elements met at the blocker's own depth (within ε) are still collected: a line through
//! an edge resting on the ground meets the edge and the ground together.

use std::collections::{BTreeMap, BTreeSet};
use std::ops::ControlFlow;

use glam::DVec3;

use super::family::LineFamily;
use super::predicates::{
    classify_stab, edge_line_distance, face_line_distance, is_edge_on, pierces, subtended_arc,
    vertex_line_distance, Arc, CrossSection, Line, Stab, StabKind,
};
use super::silhouette::{classify_edge, classify_vertex, surface_continues, EdgeRole, VertexRole};
use super::{FaceRef, SceneFaces};
use crate::geom::Aabb;
use crate::mesh::NONE;

/// A generator or blocker element: a welded vertex or an edge of an instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Element {
    Vertex { instance: u32, vertex: u32 },
    Edge { instance: u32, edge: u32 },
}

/// What stopped a fat ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockerKind {
    Face,
    Edge,
    Vertex,
    MultiFace,
    BlockerFan,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Blocker {
    pub kind: BlockerKind,
    /// Line parameter where it blocks.
    pub t: f64,
    /// A face of the blocker (global id).
    pub face: u32,
    /// The blocker's own elements within ε of the line (the blocking edge or vertex, the
    /// multi-face's elements): a native generator among them is met where the line ends.
    pub elements: Vec<Element>,
}

/// The result of a cast.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cast {
    /// Elements touched without blocking, in the order met, with their line parameters.
    pub stabbed: Vec<(Element, f64)>,
    pub blocker: Option<Blocker>,
    /// Multi-face structures built during the cast (blocking or not).
    pub multi_faces: u32,
}

impl Cast {
    /// Whether `e` was met before the blocker (or is the blocker's own element). An edge
    /// also counts as met through a stabbed endpoint (the line then touches the edge at
    /// that vertex: a vertex stab, which names the vertex only).
    pub fn met(&self, e: &Element, faces: &SceneFaces) -> bool {
        let has = |x: &Element| {
            self.stabbed.iter().any(|(s, _)| s == x)
                || self
                    .blocker
                    .as_ref()
                    .is_some_and(|b| b.elements.contains(x))
        };
        if has(e) {
            return true;
        }
        match *e {
            Element::Edge { instance, edge } => {
                let v = faces.prepared.instances[instance as usize].topology.edges[edge as usize].v;
                v.iter()
                    .any(|&vertex| has(&Element::Vertex { instance, vertex }))
            }
            Element::Vertex { .. } => false,
        }
    }

    /// Whether the blocker was a multi-face or a blocker fan.
    pub fn blocked_by(&self, kind: BlockerKind) -> bool {
        self.blocker.as_ref().is_some_and(|b| b.kind == kind)
    }
}

/// A fat ray: `line` between parameters `t_min` and `t_max`, radius `eps` (scene units, the
/// paper's ε).
#[derive(Debug, Clone, Copy)]
pub struct FatRay {
    pub line: Line,
    pub t_min: f64,
    pub t_max: f64,
    pub eps: f64,
}

impl FatRay {
    /// The line of `family` through `p`, from the light to beyond the scene (`reach`, the
    /// scene's diagonal, bounds the distance between any two scene points).
    pub fn from_light(family: &LineFamily, p: DVec3, reach: f64, eps: f64) -> Option<FatRay> {
        match *family {
            LineFamily::Parallel { dir } => {
                let line = Line::new(p - dir * (2.0 * reach), dir)?;
                Some(FatRay {
                    line,
                    t_min: 0.0,
                    t_max: 4.0 * reach,
                    eps,
                })
            }
            LineFamily::Point { pos } => {
                let line = Line::new(pos, p - pos)?;
                Some(FatRay {
                    line,
                    t_min: 0.0,
                    t_max: (p - pos).length() + 2.0 * reach,
                    eps,
                })
            }
        }
    }

    /// Where the segment, grown by ε, may first meet box `b` (slab test on `b` grown by ε):
    /// the entry parameter, or `None`. A face within ε of the line inside `b` has its stab
    /// parameter at or after this entry.
    fn entry(&self, b: &Aabb) -> Option<f64> {
        if b.is_empty() {
            return None;
        }
        let e = self.eps;
        let (o, d) = (self.line.origin, self.line.dir);
        let (mut t0, mut t1) = (self.t_min - e, self.t_max + e);
        for k in 0..3 {
            let (lo, hi, ok, dk) = (b.min[k] - e, b.max[k] + e, o[k], d[k]);
            if dk == 0.0 {
                if ok < lo || ok > hi {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / dk;
            let (mut a, mut c) = ((lo - ok) * inv, (hi - ok) * inv);
            if a > c {
                std::mem::swap(&mut a, &mut c);
            }
            t0 = t0.max(a);
            t1 = t1.min(c);
            if t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }

    /// The stab of face `g` if the fat ray meets it within its range.
    fn stab(&self, faces: &SceneFaces, g: u32) -> Option<Stab> {
        let s = classify_stab(&faces.tris[g as usize], &self.line, self.eps);
        (s.kind != StabKind::None && s.t >= self.t_min && s.t <= self.t_max).then_some(s)
    }
}

/// Every face the fat ray stabs (global id, stab), in visiting order (along the line, then
/// nearer the line, then by id), by a pass over all faces: the reference the ordered
/// traversal of [`cast`] must agree with.
pub fn stabbed_faces(faces: &SceneFaces, ray: &FatRay) -> Vec<(u32, Stab)> {
    let mut out: Vec<(u32, Stab)> = (0..faces.tris.len() as u32)
        .filter_map(|g| ray.stab(faces, g).map(|s| (g, s)))
        .collect();
    out.sort_by(stab_order);
    out
}

/// The order of visits: along the line, then (at equal depth, e.g. faces meeting at a
/// vertex) nearer the line first, then by id.
fn stab_order(
    x: &(u32, super::predicates::Stab),
    y: &(u32, super::predicates::Stab),
) -> std::cmp::Ordering {
    x.1.t
        .total_cmp(&y.1.t)
        .then(x.1.distance.total_cmp(&y.1.distance))
        .then(x.0.cmp(&y.0))
}

/// One interaction that did not block, kept for the blocker fan: where it is, which
/// connected piece it belongs to, and the directions its faces cover around the line.
struct Slice {
    t: f64,
    piece: (u32, u32),
    arcs: Vec<Arc>,
}

struct Caster<'a> {
    faces: &'a SceneFaces<'a>,
    ray: &'a FatRay,
    dir_family: LineFamily,
    edge_roles: BTreeMap<(u32, u32), EdgeRole>,
    decided: BTreeSet<Element>,
    /// Faces already taken by a multi-face (global ids).
    in_multi: BTreeSet<u32>,
    slices: Vec<Slice>,
    cast: Cast,
}

/// A pending stab, ordered for a min-heap by [`stab_order`].
struct Pending((u32, Stab));

impl PartialEq for Pending {
    fn eq(&self, o: &Self) -> bool {
        stab_order(&self.0, &o.0) == std::cmp::Ordering::Equal
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Pending {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        stab_order(&o.0, &self.0)
    }
}

impl<'a> Caster<'a> {
    fn new(faces: &'a SceneFaces<'a>, ray: &'a FatRay) -> Caster<'a> {
        Caster {
            faces,
            ray,
            dir_family: LineFamily::Parallel { dir: ray.line.dir },
            edge_roles: BTreeMap::new(),
            decided: BTreeSet::new(),
            in_multi: BTreeSet::new(),
            slices: Vec::new(),
            cast: Cast::default(),
        }
    }

    /// Visits one stab unless the cast is over: `false` once past the blocker by ε.
    fn step(&mut self, g: u32, stab: &Stab) -> bool {
        if let Some(b) = &self.cast.blocker {
            if stab.t > b.t + self.ray.eps {
                return false;
            }
        }
        self.visit(g, stab.kind, stab.t);
        true
    }

    fn finish(self) -> (Cast, CastCounters) {
        let mut counters = CastCounters::default();
        if let Some(b) = &self.cast.blocker {
            match b.kind {
                BlockerKind::MultiFace => counters.multi_face_blocks += 1,
                BlockerKind::BlockerFan => counters.blocker_fans += 1,
                _ => {}
            }
        }
        counters.multi_faces = self.cast.multi_faces;
        (self.cast, counters)
    }
}

/// Casts `ray` through the scene: the BVH yields faces by where the fat segment enters
/// their boxes, so a stab is visited once no face still to come can be nearer, and the walk
/// ends ε past the blocker. Deterministic: stabs are visited in (parameter, distance, id)
/// order, the order of [`stabbed_faces`].
pub fn cast(faces: &SceneFaces, ray: &FatRay) -> (Cast, CastCounters) {
    let mut c = Caster::new(faces, ray);
    let mut pending: std::collections::BinaryHeap<Pending> = std::collections::BinaryHeap::new();
    let mut over = false;
    faces.bvh.for_each_by_entry(
        |b| ray.entry(b),
        |key, g| {
            // Every face still to come has its stab at or after `key`.
            while pending.peek().is_some_and(|p| p.0 .1.t < key) {
                let Pending((h, st)) = pending.pop().unwrap();
                if !c.step(h, &st) {
                    over = true;
                    return ControlFlow::Break(());
                }
            }
            // Nothing from here on is within ε of the blocker's depth.
            if c.cast.blocker.as_ref().is_some_and(|b| key > b.t + ray.eps) {
                over = true;
                return ControlFlow::Break(());
            }
            if let Some(st) = ray.stab(faces, g) {
                pending.push(Pending((g, st)));
            }
            ControlFlow::Continue(())
        },
    );
    if !over {
        while let Some(Pending((h, st))) = pending.pop() {
            if !c.step(h, &st) {
                break;
            }
        }
    }
    c.finish()
}

/// [`cast`] over [`stabbed_faces`] (every face classified, then sorted): the brute-force
/// reference.
pub fn cast_brute(faces: &SceneFaces, ray: &FatRay) -> (Cast, CastCounters) {
    let mut c = Caster::new(faces, ray);
    for (g, st) in stabbed_faces(faces, ray) {
        if !c.step(g, &st) {
            break;
        }
    }
    c.finish()
}

/// What a cast used (for the report).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CastCounters {
    pub multi_faces: u32,
    pub multi_face_blocks: u32,
    pub blocker_fans: u32,
}

impl Caster<'_> {
    fn mesh(&self, instance: u32) -> &crate::mesh::InstanceMesh {
        &self.faces.prepared.instances[instance as usize]
    }

    fn global(&self, instance: u32, face: u32) -> Option<u32> {
        self.faces
            .faces
            .binary_search(&FaceRef { instance, face })
            .ok()
            .map(|g| g as u32)
    }

    fn blocked(&self) -> bool {
        self.cast.blocker.is_some()
    }

    fn block(&mut self, kind: BlockerKind, t: f64, face: u32, elements: Vec<Element>) {
        if self.cast.blocker.is_none() {
            self.cast.blocker = Some(Blocker {
                kind,
                t,
                face,
                elements,
            });
        }
    }

    /// Edge `e`'s ends and the opposite corners of its (non-degenerate) faces.
    fn edge_geometry(&self, instance: u32, e: u32) -> (DVec3, DVec3, Vec<DVec3>) {
        let mesh = self.mesh(instance);
        let edge = &mesh.topology.edges[e as usize];
        let (a, b) = (
            mesh.weld.positions[edge.v[0] as usize],
            mesh.weld.positions[edge.v[1] as usize],
        );
        let opposite: Vec<DVec3> = mesh
            .topology
            .faces_of_edge(e)
            .iter()
            .filter(|&&f| !mesh.topology.is_zero_area(f))
            .filter_map(|&f| {
                let tri = mesh.triangles[f as usize];
                tri.iter()
                    .find(|v| **v != edge.v[0] && **v != edge.v[1])
                    .map(|c| mesh.weld.positions[*c as usize])
            })
            .collect();
        (a, b, opposite)
    }

    /// The edge test for the cast's line (ε-snapped, [`classify_edge`]).
    fn edge_role(&mut self, instance: u32, e: u32) -> EdgeRole {
        if let Some(r) = self.edge_roles.get(&(instance, e)) {
            return *r;
        }
        let (a, b, opposite) = self.edge_geometry(instance, e);
        let r = classify_edge(a, b, &opposite, &self.dir_family, self.ray.eps);
        self.edge_roles.insert((instance, e), r);
        r
    }

    /// Whether any face of edge `e` casts shadows.
    fn edge_occludes(&self, instance: u32, e: u32) -> bool {
        self.mesh(instance)
            .topology
            .faces_of_edge(e)
            .iter()
            .filter_map(|&f| self.global(instance, f))
            .any(|g| self.faces.is_occluder[g as usize])
    }

    /// The faces around welded vertex `v`, reached from face `f` across the edges at `v`.
    fn faces_around(&self, instance: u32, f: u32, v: u32) -> Vec<u32> {
        let topo = &self.mesh(instance).topology;
        let tris = &self.mesh(instance).triangles;
        let mut seen = BTreeSet::from([f]);
        let mut stack = vec![f];
        while let Some(x) = stack.pop() {
            let tri = tris[x as usize];
            for k in 0..3 {
                if tri[k] != v && tri[(k + 1) % 3] != v {
                    continue;
                }
                let e = topo.face_edges[x as usize][k];
                if e == NONE {
                    continue;
                }
                for &y in topo.faces_of_edge(e) {
                    if !topo.is_zero_area(y) && seen.insert(y) {
                        stack.push(y);
                    }
                }
            }
        }
        seen.into_iter().collect()
    }

    /// The directions around the line that `local_faces` cover, seen from `anchor` (the
    /// point of the element nearest the line: an element within ε counts as touching the
    /// line, so its faces are seen from where it touches).
    fn slice_of(
        &self,
        instance: u32,
        local_faces: &[u32],
        t: f64,
        anchor: DVec3,
        piece: u32,
    ) -> Slice {
        let mesh = self.mesh(instance);
        let cs = CrossSection::new(&self.ray.line, anchor);
        let a2 = cs.to_2d(anchor);
        let arcs = local_faces
            .iter()
            .filter_map(|&f| {
                subtended_arc(&mesh.face_positions(f as usize).map(|p| cs.to_2d(p) - a2))
            })
            .collect();
        Slice {
            t,
            piece: (instance, piece),
            arcs,
        }
    }

    /// A multi stab of face `g` that is not a graze of an edge-on face: the face is smaller
    /// than ε across the line, or a sliver.
    fn small_multi(&self, g: u32) -> bool {
        let tri = &self.faces.tris[g as usize];
        classify_stab(tri, &self.ray.line, self.ray.eps).kind == StabKind::Multi
            && !is_edge_on(tri, &self.ray.line)
    }

    /// A face of `local_faces` that the fat line stabs with a multi stab: then the element's
    /// own test does not see the whole neighbourhood, and the multi-face decides.
    fn multi_stabbed(&self, instance: u32, local_faces: &[u32]) -> Option<u32> {
        local_faces
            .iter()
            .filter_map(|&f| self.global(instance, f))
            .find(|&g| !self.in_multi.contains(&g) && self.small_multi(g))
    }

    /// Records a non-blocking interaction for the blocker fan and tests the fan: slices of
    /// at least two unconnected pieces within an ε depth of each other (each slice spans ±ε
    /// around its depth) that together cover the whole turn block the line.
    fn add_slice(&mut self, slice: Slice, face: u32) {
        let t = slice.t;
        self.slices.push(slice);
        if self.blocked() {
            return;
        }
        let eps = self.ray.eps;
        let active: Vec<&Slice> = self
            .slices
            .iter()
            .filter(|s| (s.t - t).abs() <= 2.0 * eps)
            .collect();
        let pieces: BTreeSet<(u32, u32)> = active.iter().map(|s| s.piece).collect();
        if pieces.len() < 2 {
            return;
        }
        let arcs: Vec<Arc> = active.iter().flat_map(|s| s.arcs.iter().copied()).collect();
        if super::predicates::covers_full_turn(&arcs) {
            self.block(BlockerKind::BlockerFan, t, face, Vec::new());
        }
    }

    fn stabbed(&mut self, e: Element, t: f64) {
        if !self.cast.stabbed.iter().any(|(x, _)| *x == e) {
            self.cast.stabbed.push((e, t));
        }
    }

    fn visit(&mut self, g: u32, kind: StabKind, t: f64) {
        if self.in_multi.contains(&g) {
            return;
        }
        let FaceRef { instance, face } = self.faces.faces[g as usize];
        let occluder = self.faces.is_occluder[g as usize];
        let tri = self.mesh(instance).triangles[face as usize];
        let piece = self.mesh(instance).topology.face_component[face as usize];
        match kind {
            StabKind::None => {}
            StabKind::Full => {
                if occluder {
                    self.block(BlockerKind::Face, t, g, Vec::new());
                }
            }
            StabKind::Edge(k) => {
                let e = self.mesh(instance).topology.face_edges[face as usize][k as usize];
                if e == NONE {
                    return;
                }
                let el = Element::Edge { instance, edge: e };
                if !self.decided.insert(el) {
                    return;
                }
                let fs: Vec<u32> = self.mesh(instance).topology.faces_of_edge(e).to_vec();
                if let Some(m) = self.multi_stabbed(instance, &fs) {
                    self.decided.remove(&el);
                    return self.multi_face(m, t);
                }
                match self.edge_role(instance, e) {
                    EdgeRole::Blocker if self.edge_occludes(instance, e) => {
                        self.block(BlockerKind::Edge, t, g, vec![el]);
                    }
                    _ => {
                        self.stabbed(el, t);
                        let mesh = self.mesh(instance);
                        let ev = mesh.topology.edges[e as usize].v;
                        let (pa, pb) = (
                            mesh.weld.positions[ev[0] as usize],
                            mesh.weld.positions[ev[1] as usize],
                        );
                        let (_, u) = edge_line_distance(pa, pb, &self.ray.line);
                        let s = self.slice_of(instance, &fs, t, pa + (pb - pa) * u, piece);
                        self.add_slice(s, g);
                    }
                }
            }
            StabKind::Vertex(k) => {
                let v = tri[k as usize];
                let el = Element::Vertex {
                    instance,
                    vertex: v,
                };
                if !self.decided.insert(el) {
                    return;
                }
                let around = self.faces_around(instance, face, v);
                let mesh = self.mesh(instance);
                let pos = mesh.weld.positions[v as usize];
                let wedges: Vec<[DVec3; 2]> = around
                    .iter()
                    .filter_map(|&f| {
                        let tri = mesh.triangles[f as usize];
                        let i = tri.iter().position(|x| *x == v)?;
                        Some([
                            mesh.weld.positions[tri[(i + 1) % 3] as usize],
                            mesh.weld.positions[tri[(i + 2) % 3] as usize],
                        ])
                    })
                    .collect();
                let occludes = around
                    .iter()
                    .filter_map(|&f| self.global(instance, f))
                    .any(|x| self.faces.is_occluder[x as usize]);
                if let Some(m) = self.multi_stabbed(instance, &around) {
                    self.decided.remove(&el);
                    return self.multi_face(m, t);
                }
                match classify_vertex(pos, &wedges, self.ray.line.dir) {
                    VertexRole::Blocker if occludes => {
                        self.block(BlockerKind::Vertex, t, g, vec![el]);
                    }
                    _ => {
                        self.stabbed(el, t);
                        let s = self.slice_of(instance, &around, t, pos, piece);
                        self.add_slice(s, g);
                    }
                }
            }
            StabKind::Multi if is_edge_on(&self.faces.tris[g as usize], &self.ray.line) => {
                // Grazing an edge-on face: it covers nothing; its edges within ε are met
                // one by one, each by the edge test.
                let tri = self.faces.tris[g as usize];
                for k in 0..3u8 {
                    let (d, _) = edge_line_distance(
                        tri[k as usize],
                        tri[(k as usize + 1) % 3],
                        &self.ray.line,
                    );
                    if d <= self.ray.eps {
                        self.visit(g, StabKind::Edge(k), t);
                    }
                }
            }
            StabKind::Multi => self.multi_face(g, t),
        }
    }

    /// The multi-face grown from face `g` (see the module documentation).
    fn multi_face(&mut self, g: u32, t: f64) {
        let FaceRef { instance, face } = self.faces.faces[g as usize];
        let eps = self.ray.eps;
        let line = self.ray.line;
        self.cast.multi_faces += 1;
        let mut set = BTreeSet::from([face]);
        let mut stack = vec![face];
        let mut contour_near = false;
        while let Some(f) = stack.pop() {
            for k in 0..3 {
                let e = self.mesh(instance).topology.face_edges[f as usize][k];
                if e == NONE {
                    continue;
                }
                let (pa, pb, opposite) = self.edge_geometry(instance, e);
                let continues = surface_continues(pa, pb, &opposite, line.dir);
                let mesh = self.mesh(instance);
                let ev = mesh.topology.edges[e as usize].v;
                let near = edge_line_distance(
                    mesh.weld.positions[ev[0] as usize],
                    mesh.weld.positions[ev[1] as usize],
                    &line,
                )
                .0 <= eps;
                if !continues {
                    // A silhouette or a border: the set's contour; within ε, the fat line
                    // is not inside it.
                    contour_near |= near;
                    continue;
                }
                for &h in mesh.topology.faces_of_edge(e) {
                    if set.contains(&h) || mesh.topology.is_zero_area(h) {
                        continue;
                    }
                    if face_line_distance(&mesh.face_positions(h as usize), &line) <= eps {
                        set.insert(h);
                        stack.push(h);
                    }
                }
            }
        }
        let mesh = self.mesh(instance);
        let globals: Vec<u32> = set
            .iter()
            .filter_map(|&f| self.global(instance, f))
            .collect();
        let occludes = globals.iter().any(|&x| self.faces.is_occluder[x as usize]);
        let pierced = set
            .iter()
            .any(|&f| pierces(&mesh.face_positions(f as usize), &line));
        // The set's elements within ε of the line.
        let mut elements: BTreeSet<Element> = BTreeSet::new();
        for &f in &set {
            let tri = mesh.triangles[f as usize];
            for (k, &v) in tri.iter().enumerate() {
                if vertex_line_distance(mesh.weld.positions[v as usize], &line) <= eps {
                    elements.insert(Element::Vertex {
                        instance,
                        vertex: v,
                    });
                }
                let e = mesh.topology.face_edges[f as usize][k];
                if e != NONE {
                    let ev = mesh.topology.edges[e as usize].v;
                    let (d, _) = edge_line_distance(
                        mesh.weld.positions[ev[0] as usize],
                        mesh.weld.positions[ev[1] as usize],
                        &line,
                    );
                    if d <= eps {
                        elements.insert(Element::Edge { instance, edge: e });
                    }
                }
            }
        }
        self.in_multi.extend(globals.iter().copied());
        let elements: Vec<Element> = elements.into_iter().collect();
        if occludes && pierced && !contour_near {
            self.block(BlockerKind::MultiFace, t, g, elements);
            return;
        }
        for el in &elements {
            self.decided.insert(*el);
            self.stabbed(*el, t);
        }
        let local: Vec<u32> = set.into_iter().collect();
        let piece = self.mesh(instance).topology.face_component[face as usize];
        let s = self.slice_of(instance, &local, t, line.at(t), piece);
        self.add_slice(s, g);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{prepared_exact as prepared, Prepared};

    const EPS: f64 = 0.01;

    fn scene(p: &Prepared) -> SceneFaces<'_> {
        let all: Vec<usize> = (0..p.instances.len()).collect();
        SceneFaces::new(p, &all, &all, 100.0)
    }

    /// An n × n grid of quads over [x0, x0 + size] × [z0, z0 + size] at height y.
    fn grid(n: u32, x0: f64, z0: f64, size: f64, y: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let h = size / n as f64;
                p.push(DVec3::new(x0 + h * i as f64, y, z0 + h * j as f64));
            }
        }
        let mut t = Vec::new();
        let id = |i: u32, j: u32| j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        (p, t)
    }

    /// An axis-aligned box (closed, 12 triangles).
    fn cuboid(lo: DVec3, hi: DVec3) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let p: Vec<DVec3> = (0..8)
            .map(|i| {
                DVec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                )
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        (p, t)
    }

    fn down_at(x: f64, z: f64) -> FatRay {
        FatRay::from_light(
            &LineFamily::Parallel { dir: DVec3::NEG_Y },
            DVec3::new(x, 0.0, z),
            100.0,
            EPS,
        )
        .unwrap()
    }

    #[test]
    fn full_stab_blocks_and_silhouette_edges_are_collected_in_order() {
        // A box over a ground grid. A line grazing the box's top edge at x = 1 travels down
        // its side (edge-on) and its bottom edge, then hits the ground.
        let p = prepared(&[
            cuboid(DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 2.0, 1.0)),
            grid(4, -4.0, -4.0, 8.0, 0.0),
        ]);
        let s = scene(&p);
        let (c, _) = cast(&s, &down_at(1.0 + 0.004, 0.5));
        let b = c.blocker.as_ref().expect("the ground blocks");
        assert_eq!(s.faces[b.face as usize].instance, 1);
        assert_eq!(b.kind, BlockerKind::Face);
        assert!((b.t - 200.0).abs() < 1e-9);
        // The box's two edges along z at x = 1, top (y = 2) then bottom (y = 1), and the
        // diagonal of its side face (edge-on, within ε): in order along the line.
        let ts: Vec<f64> = c.stabbed.iter().map(|(_, t)| *t).collect();
        assert!(ts.windows(2).all(|w| w[0] <= w[1]), "{ts:?}");
        let heights: Vec<(f64, f64)> = c
            .stabbed
            .iter()
            .filter_map(|(e, _)| match *e {
                Element::Edge { instance: 0, edge } => {
                    let m = &p.instances[0];
                    let v = m.topology.edges[edge as usize].v;
                    Some((
                        m.weld.positions[v[0] as usize].y,
                        m.weld.positions[v[1] as usize].y,
                    ))
                }
                _ => None,
            })
            .collect();
        let top = heights
            .iter()
            .position(|h| *h == (2.0, 2.0))
            .expect("top edge");
        let bottom = heights
            .iter()
            .position(|h| *h == (1.0, 1.0))
            .expect("bottom edge");
        assert!(top < bottom);
        assert_eq!(heights.len(), 3, "{heights:?}");
        // Through the box's top: blocked by its top face at y = 2.
        let (c, _) = cast(&s, &down_at(0.3, 0.6));
        let b = c.blocker.unwrap();
        assert_eq!(
            (b.kind, s.faces[b.face as usize].instance),
            (BlockerKind::Face, 0)
        );
        assert!((b.t - 198.0).abs() < 1e-9);
        assert!(c.stabbed.is_empty());
    }

    #[test]
    fn flat_interior_edges_and_vertices_block() {
        let p = prepared(&[grid(4, -4.0, -4.0, 8.0, 0.0)]);
        let s = scene(&p);
        // On a grid line between two cells (x = 0), away from vertices.
        let (c, _) = cast(&s, &down_at(0.003, 1.0));
        assert_eq!(c.blocker.as_ref().unwrap().kind, BlockerKind::Edge);
        assert!(c.met(&c.blocker.as_ref().unwrap().elements[0], &s));
        // At the grid vertex at the origin.
        let (c, _) = cast(&s, &down_at(0.002, -0.001));
        assert_eq!(c.blocker.unwrap().kind, BlockerKind::Vertex);
        // On the ground's border edge: a generator, the line passes.
        let (c, _) = cast(&s, &down_at(4.005, 1.0));
        assert!(c.blocker.is_none());
        assert_eq!(c.stabbed.len(), 1);
        // At its corner: a silhouette vertex.
        let (c, _) = cast(&s, &down_at(4.005, 4.002));
        assert!(c.blocker.is_none());
        assert!(matches!(c.stabbed[..], [(Element::Vertex { .. }, _)]));
    }

    #[test]
    fn multi_face_of_faces_smaller_than_eps() {
        // A 0.05-wide patch of 20 × 20 cells (each 0.0025 < ε) over nothing.
        let p = prepared(&[grid(20, 0.0, 0.0, 0.05, 0.0)]);
        let s = scene(&p);
        // Inside, farther than ε from its border: the multi-face blocks.
        let (c, k) = cast(&s, &down_at(0.025, 0.0251));
        assert_eq!(
            c.blocker.as_ref().map(|b| b.kind),
            Some(BlockerKind::MultiFace)
        );
        assert_eq!((k.multi_faces, k.multi_face_blocks), (1, 1));
        // Within ε of its border: the contour is in the fat line, the line passes, and it
        // met the border edges.
        let (c, k) = cast(&s, &down_at(0.025, 0.004));
        assert!(c.blocker.is_none(), "{:?}", c.blocker);
        assert_eq!((k.multi_faces, k.multi_face_blocks), (1, 0));
        let border = c.stabbed.iter().any(|(e, _)| match *e {
            Element::Edge { instance, edge } => {
                p.instances[instance as usize]
                    .topology
                    .faces_of_edge(edge)
                    .len()
                    == 1
            }
            _ => false,
        });
        assert!(border);
        // Outside, within ε: passes too.
        let (c, _) = cast(&s, &down_at(0.025, -0.004));
        assert!(c.blocker.is_none());
    }

    #[test]
    fn blocker_fan_closes_a_crack_narrower_than_eps() {
        // Two boxes side by side with a gap of 0.004 < ε between x = 1 and x = 1.004: a
        // vertical line down the crack meets two silhouette edges of different components
        // at the same depth, whose top faces together cover the whole turn.
        let p = prepared(&[
            cuboid(DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 2.0, 1.0)),
            cuboid(DVec3::new(1.004, 1.0, 0.0), DVec3::new(2.0, 2.0, 1.0)),
        ]);
        let s = scene(&p);
        let (c, k) = cast(&s, &down_at(1.002, 0.5));
        assert_eq!(
            c.blocker.as_ref().map(|b| b.kind),
            Some(BlockerKind::BlockerFan)
        );
        assert_eq!(k.blocker_fans, 1);
        assert!((c.blocker.unwrap().t - 198.0).abs() < 1e-9);
        // A crack wider than 2ε: both edges are met, nothing blocks.
        let p = prepared(&[
            cuboid(DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 2.0, 1.0)),
            cuboid(DVec3::new(1.03, 1.0, 0.0), DVec3::new(2.0, 2.0, 1.0)),
        ]);
        let s = scene(&p);
        let (c, k) = cast(&s, &down_at(1.015, 0.5));
        assert!(c.blocker.is_none() && k.blocker_fans == 0);
        // One box alone next to the line: its edges are generators, no fan.
        let p = prepared(&[cuboid(DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 2.0, 1.0))]);
        let s = scene(&p);
        let (c, _) = cast(&s, &down_at(1.002, 0.5));
        assert!(c.blocker.is_none());
        assert_eq!(
            c.stabbed.len(),
            3,
            "top, bottom, side diagonal: {:?}",
            c.stabbed
        );
    }

    #[test]
    fn cast_agrees_with_brute_force_classification() {
        // Every face the traversal visits is one a brute-force pass over all faces stabs,
        // and vice versa, in the same order.
        let p = prepared(&[
            cuboid(DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 2.0, 1.0)),
            grid(6, -3.0, -3.0, 6.0, 0.0),
            grid(10, 0.2, 0.2, 0.04, 3.0),
        ]);
        let s = scene(&p);
        let mut rng = 7u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut hits, mut multi) = (0, 0);
        for n in 0..300 {
            // Half the rays aim within 2ε of a vertex of the fine patch or the box's top.
            let (x, y, z) = match n % 3 {
                0 => (next() * 3.0 - 1.0, 0.5, next() * 3.0 - 1.0),
                1 => (
                    0.2 + 0.004 * (next() * 11.0).floor() + (next() - 0.5) * 0.02,
                    3.0,
                    0.2 + 0.004 * (next() * 11.0).floor() + (next() - 0.5) * 0.02,
                ),
                _ => ((next() * 2.0).floor() + (next() - 0.5) * 0.02, 2.0, next()),
            };
            let tilt = DVec3::new(next() - 0.5, -2.0, next() - 0.5);
            let ray = FatRay::from_light(
                &LineFamily::Parallel {
                    dir: tilt.normalize(),
                },
                DVec3::new(x, y, z),
                100.0,
                EPS,
            )
            .unwrap();
            let brute = stabbed_faces(&s, &ray);
            // The ordered traversal visits exactly what the brute-force pass does.
            let (c, k) = cast(&s, &ray);
            assert_eq!((&c, k), (&cast_brute(&s, &ray).0, cast_brute(&s, &ray).1));
            hits += c.stabbed.len() + c.blocker.is_some() as usize;
            multi += (k.multi_faces > 0) as usize;
            // The blocker, if any, is no nearer than the first stabbed face, and everything
            // stabbed lies within ε of the line.
            if let (Some(b), Some(first)) = (&c.blocker, brute.first()) {
                assert!(b.t >= first.1.t);
            }
            for (e, _) in &c.stabbed {
                let d = match *e {
                    Element::Vertex { instance, vertex } => vertex_line_distance(
                        p.instances[instance as usize].weld.positions[vertex as usize],
                        &ray.line,
                    ),
                    Element::Edge { instance, edge } => {
                        let m = &p.instances[instance as usize];
                        let v = m.topology.edges[edge as usize].v;
                        edge_line_distance(
                            m.weld.positions[v[0] as usize],
                            m.weld.positions[v[1] as usize],
                            &ray.line,
                        )
                        .0
                    }
                };
                assert!(d <= EPS, "{e:?} at {d}");
            }
        }
        assert!(hits > 150, "{hits} interactions");
        assert!(multi > 20, "{multi} casts built multi-faces");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Any line: the BVH-ordered cast equals the brute-force one, and what it reports
        /// does not depend on where along the line its origin is.
        #[test]
        fn ordered_cast_equals_brute_force(
            x in -1.5..2.5f64, z in -1.5..2.5f64, y in 0.0..3.5f64,
            dx in -1.0..1.0f64, dz in -1.0..1.0f64,
        ) {
            let p = prepared(&[
                cuboid(DVec3::new(0.0, 1.0, 0.0), DVec3::new(1.0, 2.0, 1.0)),
                cuboid(DVec3::new(1.004, 1.0, 0.0), DVec3::new(2.0, 2.0, 1.0)),
                grid(6, -3.0, -3.0, 6.0, 0.0),
                grid(12, 0.2, 0.2, 0.03, 3.0),
            ]);
            let s = scene(&p);
            let family = LineFamily::Parallel { dir: DVec3::new(dx, -2.0, dz).normalize() };
            let ray = FatRay::from_light(&family, DVec3::new(x, y, z), 100.0, EPS).unwrap();
            let ordered = cast(&s, &ray);
            proptest::prop_assert_eq!(&ordered, &cast_brute(&s, &ray));
            let far = FatRay::from_light(&family, DVec3::new(x, y, z), 150.0, EPS).unwrap();
            let (c, k) = cast(&s, &far);
            proptest::prop_assert_eq!(k, ordered.1);
            let names = |c: &Cast| c.stabbed.iter().map(|(e, _)| *e).collect::<Vec<_>>();
            proptest::prop_assert_eq!(names(&c), names(&ordered.0));
            // The same blocker (which of an edge's faces names it may differ at equal depth).
            proptest::prop_assert_eq!(
                c.blocker.map(|b| (b.kind, b.elements)),
                ordered.0.blocker.map(|b| (b.kind, b.elements))
            );
        }
    }
}
