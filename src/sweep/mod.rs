//! `epsbake sweep`: what a setting costs and gains. For one input, the analytic bake at each
//! ε and the sampled bake at each `--subdivide` level, each measured against one ground
//! truth drawn once (same points for every setting): time per stage, peak memory, output
//! size, error statistics, the paper's Table-1 counts. Written as a terminal table,
//! `sweep.json`, `sweep.csv`, two plots and an error map per setting.

pub mod locate;
pub mod memory;
pub mod plot;
pub mod truth;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use serde::Serialize;

use crate::accel::Bvh;
use crate::baked::BakedGeometry;
use crate::geom::{EpsilonSpec, Tolerance};
use crate::output::{write_atomic, WriteError};
use crate::preview::{render, Camera, ColoredTriangle, RasterOptions};
use crate::scene::{LoadError, Scene};
use crate::visibility::area::AreaEvents;
use crate::{BakeError, BakeOptions, Method, NoProgress};
use locate::BakedLocator;
use truth::{TruthGrid, TruthPoint, TruthSettings};

#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Lights, selection, ground plane, area-light samples: as `bake`. Method, ε and
    /// subdivision are set per setting.
    pub bake: BakeOptions,
    /// ε values (fraction of the scene diagonal) for the analytic bake.
    pub epsilon_rel: Vec<f64>,
    /// `--subdivide` levels for the sampled baseline.
    pub subdivide_levels: Vec<u32>,
    /// Shading tolerances (`--tolerance`) for the analytic bake: one bake per (ε, tolerance).
    /// Empty: `bake.tolerance` only. Scenes without soft lights use the first value only
    /// (the tolerance changes nothing there).
    pub tolerances: Vec<f64>,
    pub truth: TruthSettings,
    /// Error-map cells (the receivers subdivided to at most this many triangles); 0: no maps.
    pub map_cells: usize,
    pub map_size: (u32, u32),
    /// Bakes per setting; times are their median (outputs are identical).
    pub runs: usize,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            bake: BakeOptions::default(),
            epsilon_rel: vec![1e-5, 1e-4, 1e-3],
            subdivide_levels: vec![0, 1, 2],
            tolerances: Vec::new(),
            truth: TruthSettings {
                points: 20_000,
                rays: 256,
                seed: 7,
            },
            map_cells: 40_000,
            map_size: (480, 360),
            runs: 1,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error(transparent)]
    Bake(#[from] BakeError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error("{0}")]
    Options(String),
}

/// Error of the baked shadow factor (`COLOR_0`'s) against the truth at the sweep's points.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ErrorStats {
    /// Points measured (the light reaches them unoccluded, and they lie on the bake).
    pub points: usize,
    pub mean_abs: f64,
    pub p95_abs: f64,
    pub max_abs: f64,
    /// Mean of baked − truth, and its standard error: a bias shows as |mean| ≫ SE.
    pub mean_signed: f64,
    pub signed_standard_error: f64,
    /// Hard lights only: fraction of the receivers' area whose baked value is on the other
    /// side of ½ from the truth.
    pub misclassified_area: Option<f64>,
    /// Points with no baked triangle under them (should be 0).
    pub unlocated: usize,
}

/// The paper's Table-1 counts (analytic bakes).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Table1 {
    pub silhouette_edges: u64,
    pub esl: u64,
    pub desl: u64,
    pub swaths: u64,
    pub discontinuity_segments: u64,
    pub faces_split: u64,
    pub refacet_failed: u64,
    /// The paper's "mface" (multi-face blockers used): fat rays stopped by a multi-face
    /// (`VisibilityStats::multi_face_blocks`).
    pub mface: u64,
    /// Multi-face structures built by fat rays (`VisibilityStats::multi_faces`).
    pub multi_faces_built: u64,
    /// Fat rays stopped by a blocker fan (`VisibilityStats::blocker_fans`).
    pub blocker_fans: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SettingResult {
    /// e.g. "analytic eps=1e-4" or "sampled K=2".
    pub label: String,
    pub method: &'static str,
    pub epsilon_rel: f64,
    pub epsilon: f64,
    pub subdivide: u32,
    /// Analytic: the shading tolerance (`--tolerance`) of this bake; sampled: none.
    pub tolerance: Option<f64>,
    pub prepare_s: f64,
    pub bake_s: f64,
    /// Analytic: the visibility stage and refacet + shade, inside `bake_s`.
    pub visibility_s: Option<f64>,
    pub refacet_shade_s: Option<f64>,
    pub total_s: f64,
    /// The process's resident peak during this setting's bake (KiB), and how much of it the
    /// bake added over what was resident before (scene, truth).
    pub peak_rss_kib: u64,
    pub bake_rss_kib: u64,
    pub output_triangles: usize,
    pub output_vertices: usize,
    pub error: ErrorStats,
    pub table1: Option<Table1>,
    /// The error map's file name in the output directory.
    pub error_map: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    pub input: String,
    pub ground_plane: f64,
    pub lights: Vec<String>,
    pub hard_lights_only: bool,
    /// The shading tolerances the analytic bakes ran at.
    pub tolerances: Vec<f64>,
    /// The area-light events the analytic bakes traced (`--area-events`): "off", "corners",
    /// "edges" or "all".
    pub area_events: &'static str,
    /// Set when `--tolerance` listed several values but the scene has no soft light, so
    /// one bake per ε stood for all of them.
    pub tolerance_note: Option<String>,
    pub receiver_triangles: usize,
    pub occluder_triangles: usize,
    pub scene_diagonal: f64,
    pub truth_points: usize,
    pub truth_rays: u32,
    pub truth_seed: u64,
    /// Points where no light arrives even unoccluded, left out of every error.
    pub truth_unlit_points: usize,
    pub truth_s: f64,
    pub load_s: f64,
    /// Bakes per setting (times are medians).
    pub runs: usize,
    /// Peaks are per setting (false: the system refused to reset the high-water mark, so
    /// each peak is the process's so far).
    pub peak_per_setting: bool,
    pub settings: Vec<SettingResult>,
}

/// Measures the locator's values against the truth points.
pub fn measure(points: &[TruthPoint], locator: &BakedLocator, hard_only: bool) -> ErrorStats {
    let mut abs = Vec::with_capacity(points.len());
    let (mut sum, mut sum2, mut wrong, mut unlocated) = (0.0, 0.0, 0usize, 0usize);
    for p in points {
        let Some(truth) = p.factor else { continue };
        let Some(baked) = locator.value_at(p.instance, p.position) else {
            unlocated += 1;
            continue;
        };
        let d = baked - truth;
        abs.push(d.abs());
        sum += d;
        sum2 += d * d;
        wrong += ((baked >= 0.5) != (truth >= 0.5)) as usize;
    }
    abs.sort_by(f64::total_cmp);
    let n = abs.len();
    if n == 0 {
        return ErrorStats {
            unlocated,
            ..Default::default()
        };
    }
    let mean = sum / n as f64;
    let var = if n > 1 {
        ((sum2 - n as f64 * mean * mean) / (n as f64 - 1.0)).max(0.0)
    } else {
        0.0
    };
    ErrorStats {
        points: n,
        mean_abs: abs.iter().sum::<f64>() / n as f64,
        p95_abs: abs[(n * 95 / 100).min(n - 1)],
        max_abs: abs[n - 1],
        mean_signed: mean,
        signed_standard_error: (var / n as f64).sqrt(),
        misclassified_area: hard_only.then(|| wrong as f64 / n as f64),
        unlocated,
    }
}

/// What one sweep needs from its input, prepared once.
pub struct SweepInput {
    pub scene: Scene,
    pub lights: Vec<crate::scene::Light>,
    pub receivers: Vec<usize>,
    pub points: Vec<TruthPoint>,
    pub grid: Option<TruthGrid>,
    pub load_s: f64,
    pub truth_s: f64,
}

/// Loads the input and draws the truth (points, and the error map's cells).
pub fn prepare(input: &Path, opts: &SweepOptions) -> Result<SweepInput, SweepError> {
    let t = Instant::now();
    let mut scene = crate::scene::load(input)?;
    if opts.bake.ground_plane > 0.0 {
        scene = crate::scene::with_ground_plane(scene, opts.bake.ground_plane)?;
    }
    let load_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let lights = crate::resolve_lights(&scene, &opts.bake)?;
    if lights.is_empty() {
        return Err(SweepError::Options(
            "no lights: the file has none (or --no-scene-lights) and no --sun was given".into(),
        ));
    }
    let plan = crate::plan::run(&scene, &lights, &opts.bake.plan);
    let tolerance = Tolerance::resolve(EpsilonSpec::default(), scene.bounds.diagonal());
    let occluders = Bvh::build(&plan.occluder_triangles(&scene));
    let points = truth::draw_points(
        &scene,
        &plan.receivers,
        &lights,
        &occluders,
        &tolerance,
        &opts.truth,
    );
    let grid = (opts.map_cells > 0).then(|| {
        truth::draw_grid(
            &scene,
            &plan.receivers,
            &lights,
            &occluders,
            &tolerance,
            &opts.truth,
            opts.map_cells,
        )
    });
    Ok(SweepInput {
        scene,
        lights,
        receivers: plan.receivers,
        points,
        grid,
        load_s,
        truth_s: t.elapsed().as_secs_f64(),
    })
}

/// The shading tolerances the analytic bakes run at: `--tolerance`'s list (default: the
/// bake's tolerance), collapsed to its first value when the scene has no soft light.
pub fn effective_tolerances(opts: &SweepOptions, soft: bool) -> Vec<f64> {
    let mut list = if opts.tolerances.is_empty() {
        vec![opts.bake.tolerance]
    } else {
        opts.tolerances.clone()
    };
    if !soft {
        list.truncate(1);
    }
    list
}

/// The settings of a sweep, in order: analytic per ε and tolerance, then sampled per level.
pub fn settings(opts: &SweepOptions, tolerances: &[f64]) -> Vec<BakeOptions> {
    let mut out = Vec::new();
    for &e in &opts.epsilon_rel {
        for &t in tolerances {
            let mut b = opts.bake.clone();
            b.method = Method::Analytic;
            b.epsilon = EpsilonSpec::Relative(e);
            b.tolerance = t;
            out.push(b);
        }
    }
    for &k in &opts.subdivide_levels {
        let mut b = opts.bake.clone();
        b.method = Method::Sampled;
        b.sampled.subdivide = k;
        out.push(b);
    }
    out
}

/// A setting's label; `with_tolerance`: analytic labels name the tolerance too (when the
/// sweep runs at another tolerance than the default, or several).
pub fn label(b: &BakeOptions, with_tolerance: bool) -> String {
    let tol = if with_tolerance {
        format!(" tol={:e}", b.tolerance)
    } else {
        String::new()
    };
    match (b.method, b.epsilon) {
        (Method::Analytic, EpsilonSpec::Relative(r)) => format!("analytic eps={r:e}{tol}"),
        (Method::Analytic, EpsilonSpec::Absolute(a)) => format!("analytic eps={a:e} abs{tol}"),
        (Method::Sampled, _) => format!("sampled K={}", b.sampled.subdivide),
    }
}

/// A file-name-safe form of a label.
fn slug(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Bakes one setting and measures it; the error map (PNG bytes) alongside. The caller
/// resets the memory high-water mark first ([`memory::reset_peak`]).
pub fn run_setting(
    input: &SweepInput,
    bake_opts: &BakeOptions,
    opts: &SweepOptions,
    with_tolerance: bool,
) -> Result<(SettingResult, Option<Vec<u8>>), SweepError> {
    let scene = &input.scene;
    let hard_only = input.lights.iter().all(|l| !l.kind.is_area());
    let before = memory::resident_kib();
    let mut times = Vec::new();
    let mut stage_times = Vec::new();
    let mut kept: Option<crate::Bake> = None;
    let mut peak = 0;
    for _ in 0..opts.runs.max(1) {
        // The previous run's result goes first, so the peak is that of one bake.
        drop(kept.take());
        let t = Instant::now();
        let b = crate::bake(scene, bake_opts, &NoProgress)?;
        times.push(t.elapsed().as_secs_f64());
        peak = peak.max(memory::peak_kib());
        stage_times.push(StageTimes {
            prepare_s: b.prepare_s,
            bake_s: b.bake_s,
            visibility_s: b.analytic.map(|a| a.visibility_s),
            refacet_shade_s: b.analytic.map(|a| a.refacet_shade_s),
        });
        kept = Some(b);
    }
    let bake = kept.expect("at least one run");
    let total_s = median(&times);
    let stage = |f: fn(&StageTimes) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = stage_times.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| median(&v))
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
    let locator = BakedLocator::new(scene, &bake.primitives);
    let error = measure(&input.points, &locator, hard_only);
    let label = label(bake_opts, with_tolerance);
    let map = match &input.grid {
        Some(grid) => Some(error_map_png(scene, grid, &locator, opts.map_size)?),
        None => None,
    };
    let stats = bake.analytic;
    let result = SettingResult {
        error_map: map
            .as_ref()
            .map(|_| format!("errormap_{}.png", slug(&label))),
        label,
        method: bake_opts.method.name(),
        epsilon_rel: bake.tolerance.eps / bake.tolerance.scene_diagonal,
        epsilon: bake.tolerance.eps,
        subdivide: if bake_opts.method == Method::Sampled {
            bake_opts.sampled.subdivide
        } else {
            0
        },
        tolerance: (bake_opts.method == Method::Analytic).then_some(bake.tolerance.shade),
        prepare_s: stage(|s| Some(s.prepare_s)).unwrap_or(0.0),
        bake_s: stage(|s| Some(s.bake_s)).unwrap_or(0.0),
        visibility_s: stage(|s| s.visibility_s),
        refacet_shade_s: stage(|s| s.refacet_shade_s),
        total_s,
        peak_rss_kib: peak,
        bake_rss_kib: peak.saturating_sub(before),
        output_triangles,
        output_vertices,
        error,
        table1: stats.map(|s| Table1 {
            silhouette_edges: s.visibility.silhouette_edges,
            esl: s.visibility.esls,
            desl: s.visibility.degenerate_esls,
            swaths: s.visibility.swaths,
            discontinuity_segments: s.visibility.discontinuity_segments,
            faces_split: s.faces_split,
            refacet_failed: s.faces_refacet_failed,
            mface: s.visibility.multi_face_blocks,
            multi_faces_built: s.visibility.multi_faces,
            blocker_fans: s.visibility.blocker_fans,
        }),
    };
    Ok((result, map))
}

/// One bake's stage times (analytic stages only for analytic bakes).
struct StageTimes {
    prepare_s: f64,
    bake_s: f64,
    visibility_s: Option<f64>,
    refacet_shade_s: Option<f64>,
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A colour ramp for |error| ∈ [0, 1] (dark blue → purple → orange → pale yellow, after
/// matplotlib's inferno; not black at 0, so shading shows the shape), linear RGB.
pub fn error_color(e: f64) -> DVec3 {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [0.03, 0.05, 0.2]),
        (0.25, [0.12, 0.01, 0.2]),
        (0.5, [0.6, 0.06, 0.1]),
        (0.75, [0.96, 0.3, 0.01]),
        (1.0, [0.98, 0.98, 0.45]),
    ];
    let e = if e.is_nan() { 1.0 } else { e.clamp(0.0, 1.0) };
    for w in STOPS.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if e <= b {
            let t = (e - a) / (b - a);
            return DVec3::from_array(ca).lerp(DVec3::from_array(cb), t);
        }
    }
    DVec3::from_array(STOPS[4].1)
}

/// The receivers' error-map cells coloured by |baked − truth| at their centroids, the
/// rest of the scene in grey, from the default view.
pub fn error_map_png(
    scene: &Scene,
    grid: &TruthGrid,
    locator: &BakedLocator,
    (w, h): (u32, u32),
) -> Result<Vec<u8>, SweepError> {
    let camera = Camera::framing(scene);
    let grey = DVec3::splat(0.25);
    // Lighter where a face looks at the camera, so shapes of one error colour stay visible.
    let shade = |corners: &[DVec3; 3]| {
        let n = (corners[1] - corners[0])
            .cross(corners[2] - corners[0])
            .normalize_or_zero();
        0.5 + 0.5 * n.dot((camera.eye - corners[0]).normalize_or_zero()).abs()
    };
    let mut tris: Vec<ColoredTriangle> = Vec::with_capacity(grid.cells.len());
    for (cell, corners) in grid.cells.iter().zip(&grid.corners) {
        let color = match (cell.factor, locator.value_at(cell.instance, cell.position)) {
            (Some(t), Some(b)) => error_color((b - t).abs()),
            _ => grey,
        };
        tris.push(ColoredTriangle {
            corners: *corners,
            colors: [color * shade(corners); 3],
        });
    }
    let receiving: std::collections::HashSet<usize> =
        grid.cells.iter().map(|c| c.instance).collect();
    for (i, inst) in scene.instances.iter().enumerate() {
        if receiving.contains(&i) {
            continue;
        }
        for t in &inst.triangles {
            let corners = t.map(|v| inst.positions[v as usize]);
            tris.push(ColoredTriangle {
                corners,
                colors: [grey * shade(&corners); 3],
            });
        }
    }
    render(&tris, &camera, &RasterOptions::new(w, h, false))
        .to_png()
        .map_err(SweepError::Options)
}

/// Runs the whole sweep: prepare, every setting (reported to `each` as it finishes), and
/// writes `sweep.json`, `sweep.csv`, the plots and the error maps into `out_dir`.
pub fn sweep_file(
    input: &Path,
    out_dir: &Path,
    opts: &SweepOptions,
    each: &mut dyn FnMut(&SettingResult),
) -> Result<SweepReport, SweepError> {
    check_options(opts)?;
    let prepared = prepare(input, opts)?;
    std::fs::create_dir_all(out_dir).map_err(|e| WriteError::Output {
        path: out_dir.to_path_buf(),
        problem: format!("cannot create the output directory: {e}"),
    })?;
    let mut results = Vec::new();
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let mut peak_per_setting = true;
    let soft = prepared.lights.iter().any(|l| l.kind.is_area());
    let tolerances = effective_tolerances(opts, soft);
    let given = if opts.tolerances.is_empty() {
        1
    } else {
        opts.tolerances.len()
    };
    let tolerance_note = (tolerances.len() < given).then(|| {
        format!(
            "no soft light: --tolerance changes nothing here, so one analytic bake per ε \
             (tolerance {}) stands for all {given} values",
            tolerances[0]
        )
    });
    let with_tolerance = tolerances.len() > 1 || tolerances[0] != BakeOptions::default().tolerance;
    for b in settings(opts, &tolerances) {
        peak_per_setting &= memory::reset_peak();
        let (r, map) = run_setting(&prepared, &b, opts, with_tolerance)?;
        if let (Some(name), Some(png)) = (&r.error_map, map) {
            files.push((out_dir.join(name), png));
        }
        each(&r);
        results.push(r);
    }
    let scene = &prepared.scene;
    let tris = |list: &[usize]| -> usize {
        list.iter()
            .map(|&i| scene.instances[i].triangles.len())
            .sum()
    };
    let plan = crate::plan::run(scene, &prepared.lights, &opts.bake.plan);
    let report = SweepReport {
        input: input.display().to_string(),
        ground_plane: opts.bake.ground_plane,
        lights: prepared
            .lights
            .iter()
            .map(|l| format!("{} ({})", l.name, l.kind.name()))
            .collect(),
        hard_lights_only: !soft,
        tolerances,
        area_events: match opts.bake.area_events {
            AreaEvents::Off => "off",
            AreaEvents::Corners => "corners",
            AreaEvents::CornersAndEdges => "edges",
            AreaEvents::All => "all",
        },
        tolerance_note,
        receiver_triangles: tris(&prepared.receivers),
        occluder_triangles: tris(&plan.occluders),
        scene_diagonal: scene.bounds.diagonal(),
        truth_points: prepared
            .points
            .iter()
            .filter(|p| p.factor.is_some())
            .count(),
        truth_rays: opts.truth.rays,
        truth_seed: opts.truth.seed,
        truth_unlit_points: prepared
            .points
            .iter()
            .filter(|p| p.factor.is_none())
            .count(),
        truth_s: prepared.truth_s,
        load_s: prepared.load_s,
        runs: opts.runs.max(1),
        peak_per_setting,
        settings: results,
    };
    let json =
        serde_json::to_string_pretty(&report).map_err(|e| SweepError::Options(e.to_string()))?;
    files.push((out_dir.join("sweep.json"), json.into_bytes()));
    files.push((out_dir.join("sweep.csv"), csv(&report).into_bytes()));
    let title = input
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    for (name, png) in plot::plots(&report, &title).map_err(SweepError::Options)? {
        files.push((out_dir.join(name), png));
    }
    let refs: Vec<(&Path, &[u8])> = files
        .iter()
        .map(|(p, b)| (p.as_path(), b.as_slice()))
        .collect();
    write_atomic(&out_dir.join("sweep.json"), &refs)?;
    Ok(report)
}

fn check_options(opts: &SweepOptions) -> Result<(), SweepError> {
    if opts.epsilon_rel.is_empty() && opts.subdivide_levels.is_empty() {
        return Err(SweepError::Options(
            "nothing to sweep: give --epsilon-rel or --subdivide-levels values".into(),
        ));
    }
    if let Some(e) = opts
        .epsilon_rel
        .iter()
        .find(|e| !(e.is_finite() && **e >= 0.0))
    {
        return Err(SweepError::Options(format!(
            "--epsilon-rel {e}: each value must be a finite, non-negative fraction"
        )));
    }
    if let Some(k) = opts
        .subdivide_levels
        .iter()
        .find(|&&k| k > crate::reference::subdivide::MAX_LEVEL)
    {
        return Err(SweepError::Options(format!(
            "--subdivide-levels {k}: at most {} levels",
            crate::reference::subdivide::MAX_LEVEL
        )));
    }
    if let Some(t) = opts.tolerances.iter().find(|t| !(**t > 0.0 && **t <= 1.0)) {
        return Err(SweepError::Options(format!(
            "--tolerance {t}: each value must be in (0, 1] (an error of the baked value)"
        )));
    }
    if opts.truth.points == 0 || opts.truth.rays == 0 {
        return Err(SweepError::Options(
            "--truth-points and --truth-rays must be at least 1".into(),
        ));
    }
    Ok(())
}

const CSV_HEADER: &str = "label,method,epsilon_rel,epsilon,subdivide,tolerance,prepare_s,bake_s,visibility_s,refacet_shade_s,total_s,peak_rss_kib,bake_rss_kib,output_triangles,output_vertices,points,mean_abs,p95_abs,max_abs,mean_signed,signed_standard_error,misclassified_area,silhouette_edges,esl,desl,swaths,discontinuity_segments,faces_split,refacet_failed,mface,multi_faces_built,blocker_fans";

pub fn csv(report: &SweepReport) -> String {
    let opt = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for r in &report.settings {
        let t = r.table1;
        let c = |f: fn(&Table1) -> u64| t.as_ref().map(|t| f(t).to_string()).unwrap_or_default();
        let e = &r.error;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.label,
            r.method,
            r.epsilon_rel,
            r.epsilon,
            r.subdivide,
            opt(r.tolerance),
            r.prepare_s,
            r.bake_s,
            opt(r.visibility_s),
            opt(r.refacet_shade_s),
            r.total_s,
            r.peak_rss_kib,
            r.bake_rss_kib,
            r.output_triangles,
            r.output_vertices,
            e.points,
            e.mean_abs,
            e.p95_abs,
            e.max_abs,
            e.mean_signed,
            e.signed_standard_error,
            opt(e.misclassified_area),
            c(|t| t.silhouette_edges),
            c(|t| t.esl),
            c(|t| t.desl),
            c(|t| t.swaths),
            c(|t| t.discontinuity_segments),
            c(|t| t.faces_split),
            c(|t| t.refacet_failed),
            c(|t| t.mface),
            c(|t| t.multi_faces_built),
            c(|t| t.blocker_fans),
        );
    }
    s
}

/// The terminal table: one line per setting.
pub fn table_header() -> String {
    format!(
        "{:<30} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>7} {:>7} {:>7} {:>7}",
        "setting",
        "time s",
        "peak MB",
        "tris",
        "verts",
        "mean err",
        "p95 err",
        "max err",
        "miscl.",
        "ESL",
        "dESL",
        "swaths",
        "mface"
    )
}

pub fn table_row(r: &SettingResult) -> String {
    let t = r.table1.unwrap_or_default();
    let count = |v: u64| {
        if r.table1.is_some() {
            v.to_string()
        } else {
            "-".into()
        }
    };
    format!(
        "{:<30} {:>8.3} {:>8.1} {:>9} {:>9} {:>9.5} {:>9.5} {:>9.5} {:>8} {:>7} {:>7} {:>7} {:>7}",
        r.label,
        r.total_s,
        r.peak_rss_kib as f64 / 1024.0,
        r.output_triangles,
        r.output_vertices,
        r.error.mean_abs,
        r.error.p95_abs,
        r.error.max_abs,
        r.error
            .misclassified_area
            .map(|m| format!("{m:.5}"))
            .unwrap_or_else(|| "-".into()),
        count(t.esl),
        count(t.desl),
        count(t.swaths),
        count(t.mface),
    )
}
