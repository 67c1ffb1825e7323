//! Cost of one exact soft evaluation (`SoftShader::evaluate`) on the bunny + ground under
//! the README's 0.12 m rect light: ms per evaluation and occluder triangles projected per
//! evaluation, over about 500 input vertices of each instance.
//! `cargo run --release --example soft_time`.

use epsbake::accel::Bvh;
use epsbake::{BakeOptions, Method};
fn main() {
    let mut scene = epsbake::scene::load(std::path::Path::new(
        "../shared/scenes/stanford-bunny/bun_zipper.glb",
    ))
    .unwrap();
    scene = epsbake::scene::with_ground_plane(scene, 3.0).unwrap();
    let opts = BakeOptions {
        method: Method::Analytic,
        area_lights: vec![epsbake::scene::emitters::parse_area_light(
            "pos=0.013,0.487,0.018,normal=0,-1,0,width=0.12,height=0.12",
        )
        .unwrap()],
        ..Default::default()
    };
    let lights = epsbake::resolve_lights(&scene, &opts).unwrap();
    let tol = epsbake::geom::Tolerance::resolve(opts.epsilon, scene.bounds.diagonal());
    let plan = epsbake::plan::run(&scene, &lights, &opts.plan);
    let tris = plan.occluder_triangles(&scene);
    let bvh = Bvh::build(&tris);
    let soft = epsbake::shade::soft::SoftShader::new(&lights, &tris, &bvh, &tol);
    let e = epsbake::scene::Emitter::of(&lights[0], tol.eps).unwrap();
    for inst in 0..2 {
        let ps = &scene.instances[inst].positions;
        let step = (ps.len() / 500).max(1);
        let t = std::time::Instant::now();
        let mut proj = 0;
        let mut n = 0;
        let mut vis = 0.0;
        for p in ps.iter().step_by(step) {
            let rp = epsbake::reference::ReceiverPoint {
                position: *p,
                normal: epsbake::geom::DVec3::Y,
                oriented: false,
            };
            let (irr, _, st) = soft.evaluate(&rp, &e);
            proj += st.projected;
            n += 1;
            vis += irr.visibility(false);
        }
        println!(
            "inst {inst}: {n} evals, {:.3} ms/eval, {:.1} projected/eval, mean vis {:.3}",
            t.elapsed().as_secs_f64() * 1e3 / n as f64,
            proj as f64 / n as f64,
            vis / n as f64
        );
    }
}
