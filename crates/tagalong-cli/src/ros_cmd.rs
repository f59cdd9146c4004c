//! `tagalong ros` (the stack as a ROS 2 node), `tagalong replay` (a recording's inputs fed
//! back, its /cmd_vel compared) and `tagalong sim --ros` (the simulator on the wire).

use crate::commands::{load_scenario, load_stack_config, run_options, write_run, SimArgs};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use tagalong_core::Pose2;
use tagalong_harness::{run_scenario_with, LoopControl};
use tagalong_ros::node::NodeOptions;
use tagalong_ros_sim::{BridgeOptions, WireBrain};
use tagalong_viz::{Scene, Style};

/// `tagalong ros`.
#[derive(clap::Args)]
pub struct RosArgs {
    /// The map: a map_server YAML (with its image). Without it, the map comes from `/map`.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// The topological lane map (needed by the lost-target predictors).
    #[arg(long)]
    pub topo: Option<PathBuf>,
    /// A built-in world instead of --map/--topo (`tagalong world list`).
    #[arg(long, conflicts_with_all = ["map", "topo"])]
    pub world: Option<String>,
    /// A stack configuration TOML that overrides the defaults (see `tagalong config`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Tick on `/clock` (a simulator's time) instead of the wall clock.
    #[arg(long)]
    pub use_sim_time: bool,
    /// Record every message in and out to this MCAP file.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// AMCL's start pose `x,y,theta` (m, m, rad) until `/initialpose` arrives. Default 0,0,0.
    #[arg(long, value_parser = parse_pose)]
    pub initial_pose: Option<Pose2>,
    /// DDS domain; default `ROS_DOMAIN_ID` or 0.
    #[arg(long)]
    pub domain: Option<u16>,
    #[command(flatten)]
    pub camera: crate::ros_camera::RosCameraArgs,
    /// Serve the operator's live dashboard on the node (default address 127.0.0.1:8787):
    /// what the node sees and believes, the camera image with --camera, click-to-tag, stop
    /// and resume. Its inputs are recorded (`/tagalong/operator`) and replayed.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = tagalong_dashboard::DEFAULT_ADDR)]
    pub serve: Option<String>,
    /// With --serve: every request to the dashboard must carry this token (`Authorization:
    /// Bearer T`, or `?token=T` on the page). Default: the TAGALONG_TOKEN environment
    /// variable; required for an address that is not loopback.
    #[arg(long, requires = "serve")]
    pub token: Option<String>,
}

fn parse_pose(s: &str) -> std::result::Result<Pose2, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<std::result::Result<_, _>>()?;
    match v.as_slice() {
        [x, y, t] if v.iter().all(|c| c.is_finite()) => Ok(Pose2::new(*x, *y, *t)),
        _ => Err("expected three finite numbers x,y,theta".into()),
    }
}

fn domain_id(flag: Option<u16>) -> Result<u16> {
    if let Some(d) = flag {
        return Ok(d);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.is_empty() => s
            .parse()
            .with_context(|| format!("ROS_DOMAIN_ID={s:?} is not a domain number")),
        _ => Ok(0),
    }
}

/// SIGINT and SIGTERM set the flag.
fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing signal handler")?;
    }
    Ok(stop)
}

pub fn ros(a: &RosArgs) -> Result<()> {
    let config = load_stack_config(a.config.as_deref())?;
    let (grid, topo) = match (&a.world, &a.map, &a.topo) {
        (Some(name), _, _) => {
            let w = tagalong_maps::builtin_world(name).map_err(|e| anyhow::anyhow!("{e}"))?;
            (Some(w.grid), w.topo)
        }
        (None, Some(map), Some(topo)) => {
            let w = tagalong_maps::load_world(map, topo).map_err(|e| anyhow::anyhow!("{e}"))?;
            (Some(w.grid), w.topo)
        }
        (None, None, Some(topo)) => {
            let t = tagalong_maps::topo_io::load_topo_map(topo, None)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            (None, t)
        }
        (None, _, None) => bail!("--topo TOPO.yaml (or --world NAME) is needed: the lost-target predictors walk its lanes"),
    };
    if let Some(r) = &a.record {
        crate::checks::prepare_out_file("--record", r)?;
    }
    // The networks load before the node goes on the wire (a missing model is refused here).
    let camera: Option<Box<dyn tagalong_ros::camera::CameraFrontEnd>> = match a.camera.camera {
        true => Some(Box::new(crate::ros_camera::WorkerFrontEnd::open(
            &a.camera,
        )?)),
        false => None,
    };
    // The dashboard binds before the node goes on the wire (a refused address stops here).
    let mut dashboard = match &a.serve {
        Some(addr) => {
            let dash = tagalong_dashboard::Dashboard::start(&tagalong_dashboard::DashboardConfig {
                addr: addr.clone(),
                token: crate::serve_cmd::token_or_env(a.token.as_ref()),
            })
            .map_err(|e| anyhow::anyhow!("--serve: {e}"))?;
            eprintln!("dashboard: {}", dash.url());
            Some(crate::ros_serve::NodeDashboard::new(dash))
        }
        None => None,
    };
    let stop = stop_flag()?;
    let opts = NodeOptions {
        config,
        grid,
        topo,
        start: a.initial_pose.unwrap_or(Pose2::IDENTITY),
        use_sim_time: a.use_sim_time,
        record: a.record.clone(),
        domain_id: domain_id(a.domain)?,
        live_view: dashboard.is_some(),
    };
    eprintln!(
        "tagalong ros: domain {}, {} time{}{}",
        opts.domain_id,
        if opts.use_sim_time {
            "sim (/clock)"
        } else {
            "wall"
        },
        match &opts.grid {
            Some(_) => ", map from file".to_string(),
            None => ", waiting for /map".to_string(),
        },
        if camera.is_some() {
            ", camera: /camera/image_raw through the in-process detector and embedder"
        } else {
            ""
        }
    );
    let mut no_observer = tagalong_ros::node::NoObserver;
    let observer: &mut dyn tagalong_ros::node::NodeObserver = match dashboard {
        Some(ref mut d) => d,
        None => &mut no_observer,
    };
    let summary = tagalong_ros::node::run(opts, camera, observer, &stop)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    eprintln!(
        "tagalong ros: stopped after {} inputs ({} rejected), {} ticks",
        summary.inputs, summary.rejected, summary.ticks
    );
    Ok(())
}

/// `tagalong replay`.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// A recording of `tagalong ros --record`.
    pub file: PathBuf,
    /// Where to write replay.json and replay.svg.
    #[arg(long, default_value = "out/replay")]
    pub out: PathBuf,
}

pub fn replay(a: &ReplayArgs) -> Result<()> {
    crate::checks::prepare_out_dir("--out", &a.out)?;
    let file =
        std::fs::File::open(&a.file).with_context(|| format!("opening {}", a.file.display()))?;
    let contents = tagalong_ros::mcap::read_mcap(std::io::BufReader::new(file))
        .with_context(|| format!("reading {}", a.file.display()))?;
    let report = tagalong_ros::replay::replay(&contents)
        .with_context(|| format!("replaying {}", a.file.display()))?;
    if !report.complete {
        eprintln!("note: the recording was not closed cleanly; replaying what it holds");
    }
    let summary = serde_json::json!({
        "file": a.file.display().to_string(),
        "inputs": report.inputs,
        "ticks": report.ticks,
        "identical": report.identical,
        "first_difference": report.first_difference.as_ref().map(|d| serde_json::json!({
            "tick": d.tick, "stamp_s": d.stamp_s,
            "recorded": {"v": d.recorded.v, "omega": d.recorded.omega},
            "replayed": {"v": d.replayed.v, "omega": d.replayed.omega},
        })),
    });
    std::fs::write(
        a.out.join("replay.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    if let Some(grid) = &report.grid {
        std::fs::write(a.out.join("replay.svg"), replay_picture(grid, &report))?;
    }
    match &report.first_difference {
        None if report.ticks > 0 => {
            println!(
                "replay: {} of {} /cmd_vel identical ({} inputs); wrote {}/{{replay.json,replay.svg}}",
                report.identical,
                report.ticks,
                report.inputs,
                a.out.display()
            );
            Ok(())
        }
        None => bail!("the recording has no /cmd_vel to compare"),
        Some(d) => bail!(
            "replay differs at tick {} (t = {:.3} s): recorded v={:e} ω={:e}, replayed v={:e} ω={:e} ({} identical before)",
            d.tick,
            d.stamp_s,
            d.recorded.v,
            d.recorded.omega,
            d.replayed.v,
            d.replayed.omega,
            report.identical
        ),
    }
}

/// The believed robot path and the target's estimates over the map.
fn replay_picture(
    grid: &tagalong_core::OccupancyGrid,
    r: &tagalong_ros::replay::ReplayReport,
) -> String {
    let mut scene = Scene::for_grid(grid, 20.0);
    if let Some(t) = &r.topo {
        scene.draw_lanes(t, "#56B4E9");
    }
    let robot: Vec<_> = r
        .records
        .iter()
        .map(|t| t.map_from_base.translation())
        .collect();
    scene.polyline(&robot, &Style::new("#D55E00", 0.06));
    for t in &r.records {
        if let Some(e) = &t.target.estimate {
            scene.circle(e.position, 0.05, "#009E73", 0.6);
        }
    }
    scene.legend("robot (believed)", "#D55E00");
    scene.legend("target estimate", "#009E73");
    scene.title(&format!(
        "replay: {} of {} /cmd_vel identical",
        r.identical, r.ticks
    ));
    scene.to_svg()
}

pub fn sim_ros(a: &SimArgs) -> Result<()> {
    let r = &a.ros;
    if a.serve.serve.is_some() {
        bail!("--ros and --serve: the dashboard is not wired to the simulator on the wire");
    }
    let opts = run_options(a)?;
    crate::checks::prepare_out_dir("--out", &a.out)?;
    // 0: as fast as the node answers (lockstep keeps the run the same).
    let rate = crate::checks::finite_in("--rate", a.serve.rate_or_real_time(), 0.0, 1000.0, false)?;
    let scenario = load_scenario(&a.scenario)?;
    let world = scenario
        .resolve_world()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    if let Some(p) = &r.ros_record {
        crate::checks::prepare_out_file("--ros-record", p)?;
    }
    let bridge_opts = BridgeOptions {
        rate,
        domain_id: domain_id(r.ros_domain)?,
        record: r.ros_record.clone(),
        ..BridgeOptions::default()
    };
    eprintln!(
        "sim --ros: waiting for `tagalong ros --use-sim-time` on domain {}",
        bridge_opts.domain_id
    );
    // The operator's "2D Pose Estimate" is the robot's true start pose (as in process).
    let start = tagalong_sim::Simulator::new(&scenario, world.clone(), a.seed)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .truth()
        .robot
        .map_from_base;
    let mut bridge = WireBrain::connect(
        &world.grid,
        start,
        opts.stack.robot.control_period_s,
        bridge_opts,
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    eprintln!(
        "sim --ros: node answered; running {} at rate {rate}",
        scenario.name
    );
    let brain = &mut bridge;
    let run = run_scenario_with(
        &scenario,
        &opts,
        move |_, _, _, _| brain,
        &mut |_| {},
        &mut |_| LoopControl::Continue,
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    bridge.finish().map_err(|e| anyhow::anyhow!("{e}"))?;
    write_run(&a.out, &scenario, &run)?;
    crate::commands::print_summary(&run);
    let stats = &bridge.stats;
    let lat = latency_summary(&stats.scan_to_cmd_us);
    println!(
        "  wire: {} ticks, {} missed; scan → /cmd_vel p50 {:.0} µs, p99 {:.0} µs ({} samples)",
        stats.ticks,
        stats.missed,
        lat.0,
        lat.1,
        stats.scan_to_cmd_us.len()
    );
    write_wire_stats(&a.out, stats)?;
    println!(
        "wrote {}/{{metrics.json,trace.json,events.json,run.svg,wire.json}}",
        a.out.display()
    );
    Ok(())
}

fn latency_summary(us: &[f64]) -> (f64, f64) {
    if us.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut v = us.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99))
}

fn write_wire_stats(out: &Path, s: &tagalong_ros_sim::BridgeStats) -> Result<()> {
    let (p50, p99) = latency_summary(&s.scan_to_cmd_us);
    let j = serde_json::json!({
        "ticks": s.ticks,
        "missed_ticks": s.missed,
        "scan_to_cmd_vel_us": {"p50": p50, "p99": p99, "samples": s.scan_to_cmd_us.len()},
    });
    std::fs::write(
        out.join("wire.json"),
        serde_json::to_string_pretty(&j)? + "\n",
    )
    .with_context(|| format!("writing {}/wire.json", out.display()))
}
