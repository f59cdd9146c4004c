//! The simple subcommands: demo, sim, scenario, world, track.

use crate::picture;
use anyhow::{bail, Context, Result};
use clap::Args;
use std::path::{Path, PathBuf};
use tagalong_harness::{run_scenario, Driver, RunOptions, RunOutput};
use tagalong_prediction::PredictorKind;
use tagalong_runtime::StackConfig;
use tagalong_sim::Scenario;

#[derive(Args, Clone)]
pub struct SimArgs {
    /// A built-in scenario name (see `tagalong scenario list`) or a scenario TOML file.
    #[arg(long, default_value = "paper-6")]
    pub scenario: String,
    /// Seed of the simulated world (crowd, sensors' noise). Same seed, same run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Lost-target predictor: none, cv, map or belief (default belief). Refused with --ros:
    /// the predictor runs in the node (its --config).
    #[arg(long)]
    pub predictor: Option<PredictorKind>,
    /// Who drives: the stack, or a placeholder following the true target (`truth`).
    #[arg(long, value_enum, default_value = "stack")]
    pub driver: DriverArg,
    /// Override the scenario's duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// A stack configuration TOML that overrides the defaults (see `tagalong config`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/sim")]
    pub out: PathBuf,
    /// Keep every sampled planner candidate (rollout and critic scores) in trace.json, not
    /// only the chosen one (about 400 rollouts per sample: tens of MB per minute). Refused
    /// with --ros (the node's records carry no samples).
    #[arg(long)]
    pub trace_candidates: bool,
    #[command(flatten)]
    pub ros: crate::ros_args::SimRosArgs,
    #[command(flatten)]
    pub serve: crate::serve_args::ServeArgs,
}

#[derive(clap::ValueEnum, Clone, Copy, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DriverArg {
    Stack,
    Truth,
}

impl From<DriverArg> for Driver {
    fn from(d: DriverArg) -> Self {
        match d {
            DriverArg::Stack => Driver::Stack,
            DriverArg::Truth => Driver::Truth,
        }
    }
}

/// Every flag of `tagalong sim` is either used or refused: the flags that only mean something
/// with `--serve` or `--ros` are refused without them, with the reason, rather than quietly
/// ignored (a `--rate 4` that did nothing would mislead a timing; a `--token` that protected
/// nothing would mislead about security).
pub fn refuse_unused_sim_flags(a: &SimArgs) -> Result<()> {
    let serving = a.serve.serve.is_some();
    let ros = a.ros.ros;
    if let Some(r) = a.serve.rate {
        if !serving && !ros {
            bail!(
                "--rate {r}: only --serve (the dashboard's pace) and --ros (the wire's pace) use it; \
                 a plain `tagalong sim` runs as fast as it can"
            );
        }
    }
    if a.serve.token.is_some() && !serving {
        bail!(
            "--token: only --serve uses it (it guards the dashboard){}",
            if ros {
                "; `sim --ros` serves nothing (DDS has no token: keep it inside a network namespace or a private domain)"
            } else {
                ""
            }
        );
    }
    if ros && a.trace_candidates {
        bail!(
            "--trace-candidates with --ros: the node on the wire sends its tick records without \
             the sampled candidates (/tagalong/record), so there are none to keep"
        );
    }
    if ros {
        if let Some(p) = a.predictor {
            bail!(
                "--predictor {p} with --ros: the stack, and its predictor, run in the node on the \
                 wire; set `predictor` in the node's `tagalong ros --config`"
            );
        }
    }
    Ok(())
}

/// A built-in name, a drawn suite case's name (`generated-tree-s28`, `warehouse-s3`: the
/// building that bench case ran in) or a TOML file.
pub fn load_scenario(spec: &str) -> Result<Scenario> {
    let path = Path::new(spec);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        return Scenario::load(path).map_err(|e| anyhow::anyhow!("{e}"));
    }
    if let Some(s) = Scenario::builtin(spec) {
        return Ok(s);
    }
    match tagalong_harness::suites::case_by_name(spec) {
        Some(case) => Ok(case.scenario),
        None => bail!(
            "unknown scenario {spec:?}: not a file, not a bench case of the drawn suites \
             (generated-grid-sN / generated-tree-sN with the style seed N draws, warehouse-sN), \
             and not one of the built-ins ({})",
            Scenario::builtin_names().join(", ")
        ),
    }
}

pub fn load_stack_config(path: Option<&Path>) -> Result<StackConfig> {
    match path {
        None => Ok(StackConfig::default()),
        Some(p) => {
            let text = crate::checks::read_text("--config", p)?;
            let cfg = StackConfig::from_toml_str(&text, &p.display().to_string())
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            // Checked here, before any run starts (a bench's workers never see a bad one).
            cfg.validate()
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            Ok(cfg)
        }
    }
}

pub fn run_options(a: &SimArgs) -> Result<RunOptions> {
    let predictor = a.predictor.unwrap_or(PredictorKind::Belief);
    let mut opts = RunOptions::new(a.seed, predictor);
    opts.stack = load_stack_config(a.config.as_deref())?;
    opts.stack.predictor = predictor;
    opts.driver = a.driver.into();
    opts.duration_s = a
        .duration
        .map(|d| crate::checks::duration("--duration", d))
        .transpose()?;
    opts.trace_candidates = a.trace_candidates;
    opts.simulated_operator = a.serve.operator == crate::serve_args::OperatorArg::Sim;
    if let Some(t) = a.serve.tag_at {
        if !opts.simulated_operator {
            bail!("--tag-at: with --operator none nobody tags in the simulator");
        }
        opts.first_tag_s =
            crate::checks::finite_in("--tag-at", t, 0.0, crate::checks::MAX_DURATION_S, false)?;
    }
    Ok(opts)
}

/// Write a run's files: metrics.json, trace.json, events.json and run.svg.
pub fn write_run(out: &Path, scenario: &Scenario, run: &RunOutput) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let w = |name: &str, text: String| -> Result<()> {
        let p = out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    w(
        "metrics.json",
        serde_json::to_string_pretty(&run.metrics)? + "\n",
    )?;
    w("trace.json", serde_json::to_string(&run.trace)? + "\n")?;
    w(
        "events.json",
        serde_json::to_string_pretty(&run.timeline_score)? + "\n",
    )?;
    let world = scenario
        .resolve_world()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    w(
        "run.svg",
        picture::run_picture(&world, run, &run_title(run)),
    )?;
    Ok(())
}

fn run_title(run: &RunOutput) -> String {
    let m = &run.metrics;
    format!(
        "{} seed {} predictor {} ({} driver): {} events, {} re-acquired",
        m.scenario,
        m.seed,
        m.predictor,
        match m.driver {
            Driver::Stack => "stack",
            Driver::Truth => "placeholder truth",
        },
        m.occlusions.events,
        m.reacquisition.successes
    )
}

pub fn sim(a: &SimArgs) -> Result<()> {
    let opts = run_options(a)?;
    crate::checks::prepare_out_dir("--out", &a.out)?;
    let scenario = load_scenario(&a.scenario)?;
    if opts.driver == Driver::Truth {
        eprintln!(
            "note: the robot is driven by a placeholder that follows the TRUE target; the stack \
             runs and is evaluated, but its commands are not used"
        );
    }
    let duration = opts.duration_s.unwrap_or(scenario.duration_s);
    let pb =
        crate::progress::progress_bar(duration.ceil() as u64, &format!("sim {}", scenario.name));
    pb.set_message("sim s");
    let run = run_scenario(&scenario, &opts, &mut |f| {
        pb.set_position((f * duration) as u64)
    })
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    pb.finish_and_clear();
    write_run(&a.out, &scenario, &run)?;
    print_summary(&run);
    println!(
        "wrote {}/{{metrics.json,trace.json,events.json,run.svg}}",
        a.out.display()
    );
    Ok(())
}

pub(crate) fn print_summary(run: &RunOutput) {
    let m = &run.metrics;
    let rate = m
        .reacquisition
        .rate
        .map_or("n/a".to_string(), |r| format!("{:.1} %", 100.0 * r));
    println!(
        "{} seed {} predictor {}: {:.0} s simulated",
        m.scenario, m.seed, m.predictor, m.sim_seconds
    );
    println!(
        "  occlusions {} (censored {}), re-acquired {} ({rate}), ID switches {}, re-tag failures {}",
        m.occlusions.events,
        m.occlusions.censored,
        m.reacquisition.successes,
        m.id_switches,
        m.retag_failures
    );
    println!(
        "  collisions: people {} walls {}; min clearance {:.2} m; following mean {} m, in range {}",
        m.collisions.people,
        m.collisions.walls,
        m.min_clearance_m,
        m.following
            .mean_distance_m
            .map_or("n/a".into(), |d| format!("{d:.2}")),
        m.following
            .time_in_range
            .map_or("n/a".into(), |d| format!("{:.0} %", 100.0 * d)),
    );
    println!(
        "  localisation ATE {:.3} m / {:.2}°; tick latency p50 {:.0} µs, p99 {:.0} µs",
        m.localization.ate_rmse_m,
        m.localization.ate_rmse_deg,
        m.tick_latency_us.p50,
        m.tick_latency_us.p99
    );
}

/// `tagalong` with no arguments.
pub fn demo() -> Result<()> {
    println!(
        "tagalong demo: the robot follows a tagged person through the built-in `paper` world \
         among 5 other people (scenario paper-6, predictor belief). See `tagalong --help`."
    );
    let a = SimArgs {
        scenario: "paper-6".into(),
        seed: 1,
        predictor: Some(PredictorKind::Belief),
        driver: DriverArg::Stack,
        duration: None,
        config: None,
        out: PathBuf::from("out/demo"),
        trace_candidates: false,
        ros: crate::ros_args::SimRosArgs::default(),
        serve: crate::serve_args::ServeArgs::default(),
    };
    sim(&a)
}

#[derive(Args)]
pub struct ScenarioArgs {
    #[command(subcommand)]
    pub action: ScenarioAction,
}

#[derive(clap::Subcommand)]
pub enum ScenarioAction {
    /// List the built-in scenarios.
    List,
    /// Print a built-in scenario (or a file, normalised) as TOML; `--out FILE` writes it.
    Show {
        name: String,
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

pub fn scenario(a: &ScenarioArgs) -> Result<()> {
    match &a.action {
        ScenarioAction::List => {
            for n in Scenario::builtin_names() {
                let s = Scenario::builtin(n).expect("listed built-in exists");
                println!("{n:<16} {}", s.description);
            }
        }
        ScenarioAction::Show { name, out } => {
            let s = load_scenario(name)?;
            let text = s
                .try_to_toml_string()
                .map_err(|e| anyhow::anyhow!("scenario {name:?} cannot be written as TOML: {e}"))?;
            match out {
                Some(p) => {
                    crate::checks::prepare_out_file("--out", p)?;
                    std::fs::write(p, text).with_context(|| format!("writing {}", p.display()))?
                }
                None => print!("{text}"),
            }
        }
    }
    Ok(())
}

#[derive(Args)]
pub struct WorldArgs {
    #[command(subcommand)]
    pub action: WorldAction,
}

#[derive(clap::Subcommand)]
pub enum WorldAction {
    /// List the built-in worlds.
    List,
    /// Write a built-in world (map YAML + PGM + topo YAML) into a folder.
    Write { name: String, out: PathBuf },
    /// Generate a procedural corridor building from a seed.
    Generate {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// `grid` (junction lattice with loops) or `tree` (no loops).
        #[arg(long, default_value = "grid")]
        style: String,
        #[arg(long, default_value_t = 5)]
        cols: usize,
        #[arg(long, default_value_t = 4)]
        rows: usize,
        #[arg(long)]
        out: PathBuf,
    },
    /// Load and validate a map YAML and a topological map; print a summary.
    Check { map: PathBuf, topo: PathBuf },
    /// Draw a world (map + lanes) as SVG.
    Draw { name: String, out: PathBuf },
}

pub fn world(a: &WorldArgs) -> Result<()> {
    use tagalong_maps as maps;
    match &a.action {
        WorldAction::List => {
            for n in maps::builtin_world_names() {
                println!("{n}");
            }
        }
        WorldAction::Write { name, out } => {
            crate::checks::prepare_out_dir("OUT", out)?;
            let w = maps::builtin_world(name).map_err(|e| anyhow::anyhow!("{e}"))?;
            maps::save_world(&w, out).map_err(|e| anyhow::anyhow!("{e}"))?;
            println!("wrote world {name} to {}", out.display());
        }
        WorldAction::Generate {
            seed,
            style,
            cols,
            rows,
            out,
        } => {
            // The generator clamps its parameters; the CLI refuses instead of silently
            // building another size than asked.
            if !(2..=1000).contains(cols) {
                bail!("--cols {cols}: must be in [2, 1000]");
            }
            if !(1..=1000).contains(rows) {
                bail!("--rows {rows}: must be in [1, 1000]");
            }
            crate::checks::prepare_out_dir("--out", out)?;
            let style = match style.as_str() {
                "grid" => maps::generator::BuildingStyle::Grid,
                "tree" => maps::generator::BuildingStyle::Tree,
                s => bail!("--style: unknown style {s:?} (expected grid or tree)"),
            };
            let params = maps::generator::BuildingParams {
                seed: *seed,
                style,
                cols: *cols,
                rows: *rows,
                ..Default::default()
            };
            let w =
                maps::generator::generate_building(&params).map_err(|e| anyhow::anyhow!("{e}"))?;
            maps::save_world(&w, out).map_err(|e| anyhow::anyhow!("{e}"))?;
            println!(
                "generated {} ({} nodes, {} lanes) into {}",
                w.name,
                w.topo.nodes.len(),
                w.topo.lanes.len(),
                out.display()
            );
        }
        WorldAction::Check { map, topo } => {
            let w = maps::load_world(map, topo).map_err(|e| anyhow::anyhow!("{e}"))?;
            let (wm, hm) = w.grid.extent();
            println!(
                "ok: grid {}×{} cells at {} m ({wm:.1} × {hm:.1} m); {} nodes, {} lanes, walking side {:?}",
                w.grid.width,
                w.grid.height,
                w.grid.resolution,
                w.topo.nodes.len(),
                w.topo.lanes.len(),
                w.topo.walking_side
            );
            for warning in lanes_through_unknown(&w) {
                eprintln!("warning: {}: {warning}", topo.display());
            }
        }
        WorldAction::Draw { name, out } => {
            crate::checks::prepare_out_file("OUT", out)?;
            let w = maps::builtin_world(name).map_err(|e| anyhow::anyhow!("{e}"))?;
            std::fs::write(out, picture::world_picture(&w))
                .with_context(|| format!("writing {}", out.display()))?;
        }
    }
    Ok(())
}

/// The lanes whose walking line runs over an unknown cell of the map, each with where it
/// first does: lanes are refused only where they cross an occupied cell, but simulated people
/// walk only on free cells and the planner keeps out of unknown ones too (a SLAM map's
/// unknown cells may hold what the LiDAR does not see).
fn lanes_through_unknown(w: &tagalong_maps::World) -> Vec<String> {
    use tagalong_core::OccupancyState;
    let step = 0.25 * w.grid.resolution;
    let mut out = Vec::new();
    for (id, lane) in w.topo.lanes.iter().enumerate() {
        let (a, b) = w.topo.lane_line(id);
        let n = ((b - a).norm() / step).ceil().clamp(1.0, 1e6) as usize;
        let hit = (0..=n)
            .map(|k| a.lerp(b, k as f64 / n as f64))
            .find(|&p| w.grid.state_at(p) == OccupancyState::Unknown);
        if let Some(p) = hit {
            let name = |n: tagalong_core::NodeId| w.topo.nodes[n].name.as_str();
            out.push(format!(
                "lane from {:?} to {:?} runs over unknown cells near ({:.2}, {:.2}): simulated \
                 people cannot walk there and the planner keeps out of them",
                name(lane.from),
                name(lane.to),
                p.x,
                p.y
            ));
        }
    }
    out
}

#[derive(Args)]
pub struct TrackArgs {
    /// Detections in MOTChallenge text format (`frame,id,x,y,w,h,conf,...`). The model flags
    /// (`--model`, `--backend`, `--threads`, `--spin-wait`, `--score`, `--config`,
    /// `--embedder-model`), `--no-frames` and `--max-frames` belong to `--images` and are
    /// refused with it.
    #[arg(
        long,
        conflicts_with_all = [
            "images", "model", "backend", "threads", "spin_wait", "score", "config",
            "embedder_model", "no_frames", "max_frames",
        ],
        required_unless_present = "images"
    )]
    pub detections: Option<PathBuf>,
    /// Optional side file of embeddings: one comma-separated row per detection line.
    #[arg(long, requires = "detections")]
    pub embeddings: Option<PathBuf>,
    /// A folder of frames (in name order) or a video file (decoded by ffmpeg): runs the
    /// detector, the embedder and DeepSORT.
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Output: a tracks file for `--detections`, a folder for `--images`.
    #[arg(long)]
    pub out: PathBuf,
    /// Frame rate, Hz (default 30 for detections, 10 for an image folder; videos use theirs).
    #[arg(long)]
    pub fps: Option<f64>,
    #[command(flatten)]
    pub models: crate::vision_cmd::ModelOptions,
    #[command(flatten)]
    pub tracking: crate::vision_cmd::ImageTrackOptions,
}

pub fn track(a: &TrackArgs) -> Result<()> {
    if let Some(fps) = a.fps {
        crate::checks::finite_in("--fps", fps, 0.0, 1000.0, true)?;
    }
    if let Some(images) = &a.images {
        return crate::vision_cmd::run_track_images(&crate::vision_cmd::TrackImagesArgs {
            models: a.models.clone(),
            images: images.clone(),
            out: a.out.clone(),
            fps: a.fps.unwrap_or(10.0),
            tracking: a.tracking.clone(),
        });
    }
    let Some(detections) = &a.detections else {
        bail!("give --detections FILE or --images DIR")
    };
    crate::checks::prepare_out_file("--out", &a.out)?;
    let det_text = crate::checks::read_text("--detections", detections)?;
    let emb_text = match &a.embeddings {
        Some(p) => Some(crate::checks::read_text("--embeddings", p)?),
        None => None,
    };
    use tagalong_tracking::motchallenge as mot;
    let origin = detections.display().to_string();
    let detections = mot::parse_mot(&det_text).map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
    let embeddings = match (&emb_text, &a.embeddings) {
        (Some(t), Some(p)) => {
            Some(mot::parse_embeddings(t).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?)
        }
        _ => None,
    };
    let tracks = mot::run_tracker_on_sequence(
        &detections,
        embeddings.as_deref(),
        tagalong_tracking::deepsort::DeepSortConfig::default(),
        a.fps.unwrap_or(30.0),
    )
    .map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
    let rows = mot::format_mot(&tracks);
    std::fs::write(&a.out, rows).with_context(|| format!("writing {}", a.out.display()))?;
    println!("wrote tracks to {}", a.out.display());
    Ok(())
}
