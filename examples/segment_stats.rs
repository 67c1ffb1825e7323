//! Where an analytic bake's output triangles come from: per receiver face, its boundary
//! segments, their interior endpoints, and how many touch a collinear neighbour end to end.
//! `cargo run --release --example segment_stats -- FILE [--ground-plane] [--sun X,Y,Z]`.

use std::collections::BTreeMap;

use epsbake::geom::{DVec3, Tolerance};
use epsbake::visibility::{hard_boundaries, Discontinuity, FaceRef, SceneFaces, TracePoint};
use epsbake::{BakeOptions, NoProgress};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = std::path::PathBuf::from(&args[1]);
    let ground = args.iter().any(|a| a == "--ground-plane");
    let sun = args
        .iter()
        .position(|a| a == "--sun")
        .map(|i| {
            let v: Vec<f64> = args[i + 1].split(',').map(|x| x.parse().unwrap()).collect();
            DVec3::new(v[0], v[1], v[2])
        })
        .unwrap_or(DVec3::new(0.3, -1.0, 0.2));
    let mut scene = epsbake::scene::load(&path).unwrap();
    if ground {
        scene = epsbake::scene::with_ground_plane(scene, 3.0).unwrap();
    }
    let opts = BakeOptions {
        suns: vec![sun],
        scene_lights: false,
        ..Default::default()
    };
    let lights = epsbake::resolve_lights(&scene, &opts).unwrap();
    let tol = Tolerance::resolve(opts.epsilon, scene.bounds.diagonal());
    let plan = epsbake::plan::run(&scene, &lights, &opts.plan);
    let prepared = epsbake::mesh::prepare(&scene, tol.eps);
    let faces = SceneFaces::new(
        &prepared,
        &plan.receivers,
        &plan.occluders,
        tol.scene_diagonal,
    );
    let (discs, stats) = hard_boundaries(&faces, &plan.occluders, &lights, tol.eps);
    let mut by_face: BTreeMap<FaceRef, Vec<&Discontinuity>> = BTreeMap::new();
    for d in &discs {
        by_face.entry(d.receiver).or_default().push(d);
    }
    let l = lights[0].direction;
    let (mut interior_ends, mut edge_ends, mut vertex_ends) = (0, 0, 0);
    let mut touching_collinear = 0;
    let mut hist = BTreeMap::new();
    let (mut lit_side, mut back_side) = (0, 0);
    let mut short = 0;
    for (f, segs) in &by_face {
        *hist.entry(segs.len()).or_insert(0) += 1;
        let n = prepared.instances[f.instance as usize].face_normals[f.face as usize];
        if n.dot(-l) > 0.0 {
            lit_side += 1;
        } else {
            back_side += 1;
        }
        for (i, s) in segs.iter().enumerate() {
            for p in [&s.a, &s.b] {
                match p {
                    TracePoint::Interior(_) => interior_ends += 1,
                    TracePoint::Edge { .. } => edge_ends += 1,
                    TracePoint::Vertex { .. } => vertex_ends += 1,
                }
            }
            let (a, b) = (s.a.position(), s.b.position());
            if (a - b).length() < 10.0 * tol.eps {
                short += 1;
            }
            for t in &segs[i + 1..] {
                let (c, d) = (t.a.position(), t.b.position());
                let share = [(a, c), (a, d), (b, c), (b, d)]
                    .iter()
                    .any(|(p, q)| (*p - *q).length() < 1e-9 * tol.scene_diagonal);
                let dir = (b - a).normalize_or_zero();
                let off = |p: DVec3| (p - a - dir * (p - a).dot(dir)).length();
                if share && off(c) < 1e-9 * tol.scene_diagonal && off(d) < 1e-9 * tol.scene_diagonal
                {
                    touching_collinear += 1;
                }
            }
        }
    }
    let bake = epsbake::bake(&scene, &opts, &NoProgress).unwrap();
    let a = bake.analytic.unwrap();
    let input: usize = plan
        .receivers
        .iter()
        .map(|&i| scene.instances[i].triangles.len())
        .sum();
    let output: usize = bake
        .primitives
        .iter()
        .map(|b| match &b.geometry {
            epsbake::baked::BakedGeometry::Original { .. } => {
                scene.instances[b.instance].triangles.len()
            }
            epsbake::baked::BakedGeometry::Refaceted { triangles, .. } => triangles.len(),
        })
        .sum();
    println!(
        "input {input} output {output} ({:.2}x) faces split {}",
        output as f64 / input as f64,
        a.faces_split
    );
    println!("segments {} on {} faces ({lit_side} facing the light, {back_side} not); swaths {} silhouettes {}",
        discs.len(), by_face.len(), stats.swaths, stats.silhouette_edges);
    println!("endpoints: interior {interior_ends}, on edges {edge_ends}, at vertices {vertex_ends}; shorter than 10 eps: {short}");
    println!("pairs of collinear segments meeting end to end on one face: {touching_collinear}");
    println!("segments per face: {hist:?}");
    println!(
        "output triangles on split faces: {}",
        output - (input - a.faces_split as usize)
    );
}
