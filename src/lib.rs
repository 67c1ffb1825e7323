//! epsbake: bakes analytic shadows into glTF assets.
//!
//! Data flows one way: [`scene`] (load) → [`mesh`] + [`accel`] (prepare) → [`plan`] →
//! visibility → refacet → shade ([`reference`] is the sampled bake) → [`output`] (write).
//! [`bake_file`] runs the whole pipeline; `main.rs` only parses arguments and calls it.

// `!(x < y)` is how this code says "not less, or NaN": the NaN-safe comparison we mean.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// The MSRV rose to 1.88 with i_overlay, which arms this lint; `% n != 0` reads fine.

pub mod accel;
pub mod baked;
pub mod geom;
pub mod info;
pub mod mesh;
pub mod output;
pub mod plan;
pub mod preview;
pub mod refacet;
pub mod reference;
pub mod scene;
pub mod shade;
pub mod sweep;
pub mod visibility;

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use crate::accel::Bvh;
use crate::baked::{BakedGeometry, BakedPrimitive};
use crate::geom::{EpsilonSpec, Tolerance};
use crate::output::{LightReport, Report, Timings, WriteError};
use crate::plan::{Plan, PlanOptions};
use crate::reference::SampledOptions;
use crate::scene::{Light, LightKind, LightSource, LoadError, Scene};

/// Progress of long stages, shown by the CLI as a bar on a terminal. Library callers that
/// want nothing pass [`NoProgress`].
pub trait Progress: Sync {
    fn start(&self, stage: &str, total: u64);
    fn inc(&self, n: u64);
    fn finish(&self);
}

pub struct NoProgress;

impl Progress for NoProgress {
    fn start(&self, _: &str, _: u64) {}
    fn inc(&self, _: u64) {}
    fn finish(&self) {}
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Robust epsilon visibility: shadow boundaries of hard lights, faces split along them.
    Analytic,
    /// Per-vertex ray sampling.
    Sampled,
}

impl Method {
    pub fn name(&self) -> &'static str {
        match self {
            Method::Analytic => "analytic",
            Method::Sampled => "sampled",
        }
    }
}

#[derive(Debug, Clone)]
pub struct BakeOptions {
    pub method: Method,
    pub epsilon: EpsilonSpec,
    pub sampled: SampledOptions,
    pub plan: PlanOptions,
    /// `--sun X,Y,Z`: extra directional lights travelling along these world directions.
    pub suns: Vec<DVec3>,
    /// Use the file's own lights (`--no-scene-lights` clears it).
    pub scene_lights: bool,
    /// `--ground-plane`: add a ground square this many times the scene's width (0: none).
    pub ground_plane: f64,
    /// `--sun-angle DEG`: angular diameter of the `--sun`s (0: hard suns).
    pub sun_angle_deg: f64,
    /// `--area-light`: rect lights added on the command line.
    pub area_lights: Vec<scene::emitters::AreaLightSpec>,
    /// `--emissive-lights`: emissive primitives are area lights.
    pub emissive_lights: bool,
    /// `--tolerance`: largest interpolation error of soft shadows (analytic bake).
    pub tolerance: f64,
    /// `--area-events`: which events of polygonal area lights split the receivers before
    /// they are shaded (analytic bake; [`visibility::area`]; default none).
    pub area_events: visibility::area::AreaEvents,
}

impl Default for BakeOptions {
    fn default() -> Self {
        BakeOptions {
            method: Method::Analytic,
            epsilon: EpsilonSpec::default(),
            sampled: SampledOptions {
                subdivide: 0,
                samples: 64,
                one_sided: false,
            },
            plan: PlanOptions::default(),
            suns: Vec::new(),
            scene_lights: true,
            ground_plane: 0.0,
            sun_angle_deg: 0.0,
            area_lights: Vec::new(),
            emissive_lights: false,
            tolerance: Tolerance::DEFAULT_SHADE,
            area_events: visibility::area::AreaEvents::Off,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error("{0}")]
    Options(String),
}

/// The lights a bake uses, in report order: the file's (unless disabled), its emissive
/// primitives (`--emissive-lights`), then `--sun`s and `--area-light`s.
pub fn resolve_lights(scene: &Scene, opts: &BakeOptions) -> Result<Vec<Light>, BakeError> {
    let mut lights = if opts.scene_lights {
        scene.lights.clone()
    } else {
        Vec::new()
    };
    if opts.emissive_lights {
        let all: Vec<usize> = (0..scene.instances.len()).collect();
        let eps = Tolerance::resolve(opts.epsilon, scene.bounds.diagonal()).eps;
        lights.extend(scene::emissive_lights(scene, &all, eps));
    }
    let sun_kind = match scene::lights::check_sun_angle(opts.sun_angle_deg) {
        Ok(Some(angular_diameter)) => LightKind::SoftSun { angular_diameter },
        Ok(None) => LightKind::Directional,
        Err(p) => return Err(BakeError::Options(format!("--sun-angle {p}"))),
    };
    for (i, d) in opts.suns.iter().enumerate() {
        let len = d.length();
        if !(len.is_finite() && len > 0.0) {
            return Err(BakeError::Options(format!(
                "--sun {},{},{}: the direction must be a finite, non-zero vector",
                d.x, d.y, d.z
            )));
        }
        let direction = *d / len;
        let (x_axis, y_axis) = direction.any_orthonormal_pair();
        lights.push(Light {
            name: format!("sun {i}"),
            source: LightSource::CommandLine,
            kind: sun_kind,
            color: DVec3::ONE,
            intensity: 1.0,
            position: DVec3::ZERO,
            direction,
            x_axis,
            y_axis,
            range: None,
            polygon: Vec::new(),
        });
    }
    for (i, spec) in opts.area_lights.iter().enumerate() {
        let light = spec
            .light(i, scene.origin)
            .map_err(|p| BakeError::Options(format!("--area-light: {p}")))?;
        lights.push(light);
    }
    Ok(lights)
}

/// Everything the bake made, before writing.
pub struct Bake {
    pub lights: Vec<Light>,
    pub tolerance: Tolerance,
    pub plan: Plan,
    pub primitives: Vec<BakedPrimitive>,
    pub topology: mesh::TopologySummary,
    /// The analytic stages' counts (the paper's Table 1), for `--method analytic`.
    pub analytic: Option<shade::AnalyticStats>,
    pub prepare_s: f64,
    pub bake_s: f64,
}

impl Bake {
    /// Output triangles over every baked primitive (re-facetized or passed through).
    pub fn output_triangles(&self, scene: &Scene) -> usize {
        self.primitives
            .iter()
            .map(|b| {
                b.geometry
                    .mesh(&scene.instances[b.instance].triangles)
                    .1
                    .len()
            })
            .sum()
    }

    /// Issue 3's measuring stick, as the tests and `examples/far_wrong.rs` use it: light
    /// `light` against the sampled truth ([`reference::truth::compare`]) at `points` random
    /// points on the receivers (seed 42), 64 rays per point, a point within 3ε of a true
    /// boundary counting as near.
    pub fn truth_check(
        &self,
        scene: &Scene,
        light: usize,
        points: usize,
    ) -> reference::truth::ErrorReport {
        let occluders = Bvh::build(&self.plan.occluder_triangles(scene));
        reference::truth::compare(
            scene,
            &self.primitives,
            &self.lights,
            light,
            &occluders,
            &self.tolerance,
            64,
            points,
            3.0 * self.tolerance.eps,
            42,
        )
    }
}

/// Prepare, plan and bake a loaded scene.
pub fn bake(scene: &Scene, opts: &BakeOptions, progress: &dyn Progress) -> Result<Bake, BakeError> {
    if opts.sampled.subdivide > reference::subdivide::MAX_LEVEL {
        return Err(BakeError::Options(format!(
            "--subdivide {}: at most {} levels (each level multiplies triangles by 4)",
            opts.sampled.subdivide,
            reference::subdivide::MAX_LEVEL
        )));
    }
    let lights = resolve_lights(scene, opts)?;
    let mut tolerance = Tolerance::resolve(opts.epsilon, scene.bounds.diagonal());
    if !(opts.tolerance > 0.0 && opts.tolerance <= 1.0) {
        return Err(BakeError::Options(format!(
            "--tolerance {}: must be in (0, 1] (an error of the baked value)",
            opts.tolerance
        )));
    }
    tolerance.shade = opts.tolerance;
    if !(tolerance.eps.is_finite() && tolerance.eps >= 0.0) {
        return Err(BakeError::Options(format!(
            "epsilon {} must be a finite, non-negative length",
            tolerance.eps
        )));
    }

    let t0 = Instant::now();
    let plan = plan::run(scene, &lights, &opts.plan);
    let prepared = mesh::prepare(scene, tolerance.eps);
    let occluder_bvh = || Bvh::build(&plan.occluder_triangles(scene));

    if opts.method == Method::Analytic {
        // The analytic bake builds the occluders' BVH after its visibility stage, which has
        // one of its own (the two need not be held at once), so it counts in `bake_s`.
        let prepare_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let (primitives, stats) = shade::bake_analytic(
            scene,
            &prepared,
            &plan,
            &lights,
            occluder_bvh,
            &tolerance,
            opts.sampled.samples,
            opts.area_events,
            progress,
        );
        return Ok(Bake {
            lights,
            tolerance,
            plan,
            primitives,
            topology: prepared.summary,
            analytic: Some(stats),
            prepare_s,
            bake_s: t1.elapsed().as_secs_f64(),
        });
    }
    let bvh = occluder_bvh();
    let prepare_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let geometry: Vec<_> = plan
        .receivers
        .par_iter()
        .map(|&i| reference::output_geometry(&scene.instances[i], &opts.sampled))
        .collect();
    let total: u64 = geometry.iter().map(|(_, r)| r.len() as u64).sum();
    progress.start("baking", total);
    let primitives: Vec<BakedPrimitive> = plan
        .receivers
        .par_iter()
        .zip(geometry)
        .map(|(&i, geometry)| {
            reference::bake_instance(
                i,
                &scene.instances[i],
                &prepared.instances[i],
                geometry,
                &lights,
                &bvh,
                &tolerance,
                &opts.sampled,
                progress,
            )
        })
        .collect();
    progress.finish();
    Ok(Bake {
        lights,
        tolerance,
        plan,
        primitives,
        topology: prepared.summary,
        analytic: None,
        prepare_s,
        bake_s: t1.elapsed().as_secs_f64(),
    })
}

/// load → bake → write, with the report.
pub fn bake_file(
    input: &Path,
    output: &Path,
    opts: &BakeOptions,
    progress: &dyn Progress,
) -> Result<Report, BakeError> {
    let start = Instant::now();
    let mut scene = scene::load(input)?;
    if opts.ground_plane > 0.0 {
        scene = scene::with_ground_plane(scene, opts.ground_plane)?;
    }
    let load_s = start.elapsed().as_secs_f64();
    output::check_output_path(&scene, output)?;
    let bake = bake(&scene, opts, progress)?;
    let t = Instant::now();
    let write = output::write(&scene, &bake.primitives, output)?;
    let write_s = t.elapsed().as_secs_f64();
    let mut report = report(&scene, opts, &bake, Some(output.to_path_buf()));
    report.write = write;
    report.timings = Timings {
        load_s,
        prepare_s: bake.prepare_s,
        bake_s: bake.bake_s,
        write_s,
        total_s: start.elapsed().as_secs_f64(),
    };
    Ok(report)
}

fn report(scene: &Scene, opts: &BakeOptions, bake: &Bake, output: Option<PathBuf>) -> Report {
    let tris = |list: &[usize]| -> usize {
        list.iter()
            .map(|&i| scene.instances[i].triangles.len())
            .sum()
    };
    let mut output_triangles = 0;
    let mut output_vertices = 0;
    for b in &bake.primitives {
        output_vertices += b.geometry.vertex_count();
        output_triangles += match &b.geometry {
            BakedGeometry::Original { .. } => scene.instances[b.instance].triangles.len(),
            BakedGeometry::Refaceted { triangles, .. } => triangles.len(),
        };
    }
    let mut warnings = scene.warnings.clone();
    if !bake.plan.posed_skipped.is_empty() {
        warnings.push(format!(
            "{} skinned, morphed or animated instance(s) left out of the bake (--include-animated bakes animated nodes at rest)",
            bake.plan.posed_skipped.len()
        ));
    }
    if bake.lights.is_empty() {
        warnings.push("no lights: the file has none (or --no-scene-lights) and no --sun was given; nothing baked".into());
    }
    Report {
        input: scene.file.path.display().to_string(),
        output: output.map(|o| o.display().to_string()),
        method: opts.method.name(),
        epsilon: bake.tolerance.eps,
        epsilon_rel: bake.tolerance.eps / bake.tolerance.scene_diagonal,
        scene_diagonal: bake.tolerance.scene_diagonal,
        lights: bake
            .lights
            .iter()
            .enumerate()
            .map(|(i, l)| LightReport::new(i, l))
            .collect(),
        receiver_instances: bake.plan.receivers.len(),
        occluder_instances: bake.plan.occluders.len(),
        receiver_triangles: tris(&bake.plan.receivers),
        occluder_triangles: tris(&bake.plan.occluders),
        output_triangles,
        output_vertices,
        shadow_rays: bake.primitives.iter().map(|b| b.shadow_rays).sum(),
        topology: bake.topology,
        analytic: bake.analytic,
        write: Default::default(),
        timings: Default::default(),
        warnings,
    }
}
