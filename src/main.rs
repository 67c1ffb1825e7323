//! The `epsbake` command line: parses arguments, calls the library, maps the outcome to an
//! exit code (0 success, 2 error) and one line on stderr.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use epsbake::geom::{DVec3, EpsilonSpec};
use epsbake::plan::NameGlob;
use epsbake::visibility::area::AreaEvents;
use epsbake::{BakeOptions, Method, Progress};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

#[derive(Parser)]
#[command(name = "epsbake", version, about = "Bakes shadows into glTF assets")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bake the shadows of the scene's lights into vertex colours (COLOR_0, _SHADOWMASK).
    Bake(Box<BakeArgs>),
    /// Describe a file: meshes, instances, triangles, lights, bounds and topology.
    Info {
        input: PathBuf,
        /// Print JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Measure what each ε / subdivision costs and gains against a sampled ground truth.
    Sweep(Box<SweepArgs>),
    /// Render a (baked) file to PNG, shaded by COLOR_0: see the shadows without an engine.
    Preview(PreviewArgs),
}

#[derive(clap::Args)]
struct PreviewArgs {
    /// Input .gltf or .glb (usually a bake's output).
    input: PathBuf,
    /// Output .png [default: the input's path with .png].
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// View: eye=X,Y,Z,target=X,Y,Z,up=X,Y,Z,fov=DEG (world units; every key optional)
    /// [default: the file's first camera node, else a view framing the scene].
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    camera: Option<String>,
    #[arg(long, default_value_t = 800)]
    width: u32,
    #[arg(long, default_value_t = 600)]
    height: u32,
    /// Draw the triangle edges (the re-facetization along shadow boundaries).
    #[arg(long)]
    edges: bool,
    /// Print nothing but errors.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// Input .gltf or .glb.
    input: PathBuf,
    /// Output directory [default: INPUT's stem + "_sweep"].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Analytic bakes at these ε (fractions of the scene diagonal).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "1e-5,1e-4,1e-3",
        allow_hyphen_values = true
    )]
    epsilon_rel: Vec<f64>,
    /// Sampled baseline bakes at these --subdivide levels.
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "0,1,2"
    )]
    subdivide_levels: Vec<u32>,
    /// Analytic bakes at each of these shading tolerances too (soft lights; one per ε and
    /// tolerance) [default: the bake's, 0.01].
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    tolerance: Vec<f64>,
    /// Truth: random points on the receivers (drawn once, same for every setting).
    #[arg(long, value_name = "N", default_value_t = 20_000)]
    truth_points: usize,
    /// Truth: rays per point for area lights.
    #[arg(long, value_name = "N", default_value_t = 256)]
    truth_rays: u32,
    /// Truth: the seed of the points.
    #[arg(long, value_name = "N", default_value_t = 7)]
    seed: u64,
    /// Bakes per setting; times are medians.
    #[arg(long, value_name = "N", default_value_t = 1)]
    runs: usize,
    /// Error-map resolution: at most this many cells (0: no error maps).
    #[arg(long, value_name = "N", default_value_t = 40_000)]
    map_cells: usize,
    #[command(flatten)]
    scene: SceneArgs,
    /// Print sweep.json on stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// Print nothing but errors.
    #[arg(short, long)]
    quiet: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
}

fn sweep(args: SweepArgs) -> Result<(), String> {
    let bake = args.scene.bake_options()?;
    let opts = epsbake::sweep::SweepOptions {
        bake,
        epsilon_rel: args.epsilon_rel,
        subdivide_levels: args.subdivide_levels,
        tolerances: args.tolerance,
        truth: epsbake::sweep::truth::TruthSettings {
            points: args.truth_points,
            rays: args.truth_rays,
            seed: args.seed,
        },
        map_cells: args.map_cells,
        runs: args.runs,
        ..Default::default()
    };
    let out = args.out.unwrap_or_else(|| {
        let stem = args.input.file_stem().unwrap_or_default().to_string_lossy();
        args.input.with_file_name(format!("{stem}_sweep"))
    });
    let table = !args.quiet && !args.json;
    let run = || {
        let mut rows = 0;
        let mut each = |r: &epsbake::sweep::SettingResult| {
            if table {
                if rows == 0 {
                    eprintln!("{}", epsbake::sweep::table_header());
                }
                eprintln!("{}", epsbake::sweep::table_row(r));
            }
            rows += 1;
        };
        epsbake::sweep::sweep_file(&args.input, &out, &opts, &mut each)
    };
    let report = with_threads(args.threads, run)?.map_err(|e| e.to_string())?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    } else if !args.quiet {
        eprintln!(
            "truth: {} points ({} unlit), {} rays per point for area lights; written to {}",
            report.truth_points,
            report.truth_unlit_points,
            report.truth_rays,
            out.display()
        );
        if let Some(note) = &report.tolerance_note {
            eprintln!("{note}");
        }
    }
    Ok(())
}

fn preview(args: PreviewArgs) -> Result<(), String> {
    let opts = epsbake::preview::PreviewOptions {
        width: args.width,
        height: args.height,
        camera: args
            .camera
            .as_deref()
            .map(epsbake::preview::CameraSpec::parse)
            .transpose()?,
        edges: args.edges,
    };
    let output = args
        .output
        .unwrap_or_else(|| epsbake::preview::default_output(&args.input));
    let report =
        epsbake::preview::preview_file(&args.input, &output, &opts).map_err(|e| e.to_string())?;
    if !args.quiet {
        eprintln!(
            "{}: {}×{}, {} triangles, {}",
            report.output, report.width, report.height, report.triangles, report.view
        );
    }
    Ok(())
}

/// Which events of area lights `--area-events` traces.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum AreaEventsArg {
    /// The EV events of the emitter's corners alone.
    Corners,
    /// The EV events and the VE wedges of the emitter's edges.
    Edges,
    /// The EV events, the VE wedges and the EEE swaths.
    All,
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Analytic,
    Sampled,
}

/// The scene a bake sees, shared by `bake` and `sweep`: lights, selection, ground plane,
/// the sampled bake's area-light rays. `bake_options` is the one place they become
/// `BakeOptions`.
#[derive(clap::Args)]
struct SceneArgs {
    /// Add a directional light travelling along the world direction X,Y,Z (repeatable).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    sun: Vec<String>,
    /// Angular diameter in degrees of every --sun: a soft sun (0: hard).
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    sun_angle: f64,
    /// Add a rect light: pos=X,Y,Z,normal=X,Y,Z,width=W,height=H[,up=X,Y,Z][,intensity=I]
    /// (world units; emits along normal; height along up, default world +Y) (repeatable).
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    area_light: Vec<String>,
    /// Emissive primitives (emissiveFactor × KHR_materials_emissive_strength) are area lights.
    #[arg(long)]
    emissive_lights: bool,
    /// Ignore the lights in the file.
    #[arg(long)]
    no_scene_lights: bool,
    /// Sampled, area lights: rays per vertex.
    #[arg(long, value_name = "N", default_value_t = 64)]
    samples: u32,
    /// Receiving nodes: a glob over node names (a node matches if it or an ancestor does).
    #[arg(long, value_name = "GLOB")]
    receivers: Option<String>,
    /// Shadow-casting nodes: a glob over node names.
    #[arg(long, value_name = "GLOB")]
    occluders: Option<String>,
    /// Trust the winding: faces turned away from a light are in shadow.
    #[arg(long)]
    one_sided: bool,
    /// Add a ground square under the scene (SCALE × its width; default 3 when given without a
    /// value), baked with everything else: to see an asset's contact shadow on its own.
    #[arg(long, value_name = "SCALE", num_args = 0..=1, default_missing_value = "3")]
    ground_plane: Option<f64>,
    /// Bake nodes moved by animations too, at their rest transform.
    #[arg(long)]
    include_animated: bool,
    /// Analytic, area lights: first split the receivers along the events of emitters with at
    /// most 8 corners (rects, emissive quads), then shade and refine: `all` (the default
    /// value) the EV events, the VE wedges and the EEE swaths, `edges` the EV events and the
    /// VE wedges, `corners` the EV events alone. Disks, soft suns and larger polygons: the EV
    /// events of the penumbra and umbra outlines (any KIND), and with `edges` or `all` the VE
    /// cones through occluder vertices over the outline's grazed arcs.
    #[arg(long, value_enum, value_name = "KIND", num_args = 0..=1, require_equals = true, default_missing_value = "all")]
    area_events: Option<AreaEventsArg>,
}

impl SceneArgs {
    /// These flags as `BakeOptions`; method, ε, subdivision and tolerance keep their defaults
    /// (`bake` sets them from its own flags, `sweep` per setting).
    fn bake_options(&self) -> Result<BakeOptions, String> {
        let suns = self
            .sun
            .iter()
            .map(|s| parse_vec3(s))
            .collect::<Result<Vec<_>, _>>()?;
        let area_lights = self
            .area_light
            .iter()
            .map(|s| {
                epsbake::scene::emitters::parse_area_light(s)
                    .map_err(|p| format!("--area-light {s:?}: {p}"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut opts = BakeOptions {
            suns,
            scene_lights: !self.no_scene_lights,
            sun_angle_deg: self.sun_angle,
            area_lights,
            emissive_lights: self.emissive_lights,
            ground_plane: self.ground_plane.unwrap_or(0.0),
            area_events: match self.area_events {
                None => AreaEvents::Off,
                Some(AreaEventsArg::Corners) => AreaEvents::Corners,
                Some(AreaEventsArg::Edges) => AreaEvents::CornersAndEdges,
                Some(AreaEventsArg::All) => AreaEvents::All,
            },
            ..Default::default()
        };
        opts.sampled.samples = self.samples;
        opts.sampled.one_sided = self.one_sided;
        opts.plan.receivers = self.receivers.as_deref().map(NameGlob::new);
        opts.plan.occluders = self.occluders.as_deref().map(NameGlob::new);
        opts.plan.include_animated = self.include_animated;
        Ok(opts)
    }
}

#[derive(clap::Args)]
struct BakeArgs {
    /// Input .gltf or .glb.
    input: PathBuf,
    /// Output .glb, or .gltf (with a sibling .bin).
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    scene: SceneArgs,
    /// Analytic, soft shadows: largest error of the interpolated value in penumbrae.
    #[arg(long, value_name = "T", default_value_t = 0.01)]
    tolerance: f64,
    /// Bake method.
    #[arg(long, value_enum, default_value = "analytic")]
    method: MethodArg,
    /// Sampled: subdivide each receiving triangle K times (×4 triangles per level).
    #[arg(long, value_name = "K", default_value_t = 0)]
    subdivide: u32,
    /// ε in scene units.
    #[arg(long, value_name = "E", conflicts_with = "epsilon_rel")]
    epsilon: Option<f64>,
    /// ε as a fraction of the scene's bounding-box diagonal [default: 1e-4].
    #[arg(long, value_name = "R")]
    epsilon_rel: Option<f64>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Print nothing but errors.
    #[arg(short, long)]
    quiet: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
}

/// Runs `work` on a pool of `threads` workers, or on rayon's global pool (all cores).
fn with_threads<T: Send>(
    threads: Option<usize>,
    work: impl FnOnce() -> T + Send,
) -> Result<T, String> {
    match threads {
        Some(n) => Ok(rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| format!("--threads {n}: {e}"))?
            .install(work)),
        None => Ok(work()),
    }
}

fn parse_vec3(s: &str) -> Result<DVec3, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let values: Result<Vec<f64>, _> = parts.iter().map(|p| p.parse::<f64>()).collect();
    match values {
        Ok(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
            Ok(DVec3::new(v[0], v[1], v[2]))
        }
        _ => Err(format!("--sun {s:?}: expected three finite numbers X,Y,Z")),
    }
}

/// An indicatif bar on a terminal; nothing in pipes, CI or with --quiet/--json.
struct Bar(ProgressBar);

impl Bar {
    fn new(visible: bool) -> Bar {
        let bar = ProgressBar::hidden();
        if visible {
            bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        bar.set_style(
            ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        Bar(bar)
    }
}

impl Progress for Bar {
    fn start(&self, stage: &str, total: u64) {
        self.0.set_message(stage.to_string());
        self.0.set_length(total);
        self.0.set_position(0);
    }
    fn inc(&self, n: u64) {
        self.0.inc(n);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

fn bake(args: BakeArgs) -> Result<(), String> {
    // Before analytic became the default, `--subdivide K` alone meant a sampled bake: say so
    // rather than ignore it.
    if args.subdivide > 0 && matches!(args.method, MethodArg::Analytic) {
        return Err(format!(
            "--subdivide {}: only with --method sampled (the default method, analytic, splits faces along shadow boundaries itself)",
            args.subdivide
        ));
    }
    let epsilon = match (args.epsilon, args.epsilon_rel) {
        (Some(e), _) => EpsilonSpec::Absolute(e),
        (None, Some(r)) => EpsilonSpec::Relative(r),
        (None, None) => EpsilonSpec::default(),
    };
    let mut opts = BakeOptions {
        method: match args.method {
            MethodArg::Analytic => Method::Analytic,
            MethodArg::Sampled => Method::Sampled,
        },
        epsilon,
        tolerance: args.tolerance,
        ..args.scene.bake_options()?
    };
    opts.sampled.subdivide = args.subdivide;

    let visible = !args.quiet && !args.json && std::io::stderr().is_terminal();
    let bar = Bar::new(visible);
    let run = || epsbake::bake_file(&args.input, &args.output, &opts, &bar);
    let report = with_threads(args.threads, run)?.map_err(|e| e.to_string())?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    } else if !args.quiet {
        eprint!("{report}");
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Bake(args) => bake(*args),
        Command::Preview(args) => preview(args),
        Command::Sweep(args) => sweep(*args),
        Command::Info { input, json } => epsbake::info::info(&input, EpsilonSpec::default())
            .map_err(|e| e.to_string())
            .and_then(|report| {
                if json {
                    serde_json::to_string_pretty(&report)
                        .map(|s| println!("{s}"))
                        .map_err(|e| e.to_string())
                } else {
                    print!("{report}");
                    Ok(())
                }
            }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("epsbake: error: {message}");
            ExitCode::from(2)
        }
    }
}
