//! `tagalong sim --serve [ADDR]`: the closed loop paced at real time (`--rate`) with the
//! operator's dashboard (tagalong-dashboard) live beside it. Each tick is published as a
//! snapshot; the operator's commands (tag, stop/resume, pause/step/rate) are applied to the
//! stack between ticks. When the run ends its files are written as by `tagalong sim`, and
//! the page keeps showing the last tick until the program is stopped (Ctrl-C).

use crate::commands::{load_scenario, run_options, write_run, SimArgs};
use crate::page_commands;
use crate::serve_args::ServeArgs;
use anyhow::{bail, Context, Result};
use std::time::{Duration, Instant};
use tagalong_dashboard::snapshot::SimView;
use tagalong_dashboard::{
    CameraView, Command, Dashboard, DashboardConfig, Pending, Reply, Scene, Snapshot,
    SnapshotOptions, TagRequest, Timeline, DEFAULT_ADDR,
};
use tagalong_harness::{run_scenario_observed, LoopControl, LoopView};
use tagalong_runtime::{Input, Stack};

/// The token: `--token`, else TAGALONG_TOKEN (an empty variable counts as none).
fn token(a: &ServeArgs) -> Option<String> {
    token_or_env(a.token.as_ref())
}

/// `--token`, else TAGALONG_TOKEN (an empty variable counts as none); `tagalong ros --serve`
/// follows the same rule.
pub(crate) fn token_or_env(flag: Option<&String>) -> Option<String> {
    flag.cloned().or_else(|| {
        std::env::var("TAGALONG_TOKEN")
            .ok()
            .filter(|t| !t.is_empty())
    })
}

/// The simulator's clock as the operator drives it.
struct Pacer {
    paused: bool,
    step: bool,
    rate: f64,
    /// Wall time and simulated time that correspond.
    anchor: (Instant, f64),
}

impl Pacer {
    fn reanchor(&mut self, sim_t: f64) {
        self.anchor = (Instant::now(), sim_t);
    }

    /// When simulated time `sim_t` is due on the wall clock.
    fn due(&self, sim_t: f64) -> Instant {
        self.anchor.0 + Duration::from_secs_f64(((sim_t - self.anchor.1) / self.rate).max(0.0))
    }
}

/// What the observer keeps between ticks.
struct Live {
    dash: Dashboard,
    timeline: Timeline,
    pacer: Pacer,
    last: Option<Snapshot>,
    duration_s: f64,
    period_s: f64,
}

impl Live {
    fn sim_view(&self, finished: bool) -> SimView {
        SimView {
            paused: self.pacer.paused,
            rate: self.pacer.rate,
            duration_s: self.duration_s,
            finished,
        }
    }

    /// Publish the last snapshot again with the current clock and events (after a command
    /// while paused, so the page shows its effect).
    fn republish(&mut self, finished: bool) {
        let sim = self.sim_view(finished);
        let events = self.timeline.recent(60);
        if let Some(s) = &mut self.last {
            s.sim = Some(sim);
            s.events = events;
            self.dash.publish(s);
        }
    }

    /// Apply one operator command to the stack and the clock, and answer it.
    fn apply(&mut self, p: Pending, stack: &mut Stack, t: f64) {
        let reply = match p.command {
            Command::Tag(req) => self.tag(req, stack, t),
            Command::Stop => {
                let _ = stack.on_input(Input::OperatorStop);
                page_commands::stopped(&mut self.timeline, t)
            }
            Command::Resume => {
                let _ = stack.on_input(Input::OperatorResume);
                page_commands::resumed(&mut self.timeline, t)
            }
            Command::Pause => {
                self.pacer.paused = true;
                Reply::ok(format!("paused at {t:.1} s"))
            }
            Command::Play => {
                self.pacer.paused = false;
                self.pacer.reanchor(t);
                Reply::ok(format!("running at {}×", self.pacer.rate))
            }
            Command::Step => {
                self.pacer.paused = true;
                self.pacer.step = true;
                Reply::ok("one tick")
            }
            Command::Rate(r) => {
                self.pacer.rate = r;
                self.pacer.reanchor(t);
                Reply::ok(format!("speed {r}×"))
            }
        };
        p.answer(reply);
        self.republish(false);
    }

    fn tag(&mut self, req: TagRequest, stack: &mut Stack, t: f64) -> Reply {
        let before = stack.perception().target_person_id();
        let was_tagged =
            stack.perception().target().state != tagalong_tracking::target::TargetState::Untagged;
        let (input, what) = match page_commands::tag_input(req, self.last.as_ref()) {
            Ok(x) => x,
            Err(why) => return page_commands::tag_refused(&mut self.timeline, t, why),
        };
        match stack.on_input(input) {
            Ok(()) => {
                let now = stack.perception().target_person_id();
                // Re-tagged: there was a tag (on a lost target too) and its carrier changed.
                page_commands::tagged(
                    &mut self.timeline,
                    t,
                    was_tagged && now != before,
                    now,
                    &what,
                )
            }
            Err(e) => page_commands::tag_refused(
                &mut self.timeline,
                t,
                page_commands::tag_failure(&e, &what),
            ),
        }
    }

    /// After a tick: publish it, then hold until the next tick is due (or the operator
    /// steps), applying commands as they come.
    fn after_tick(&mut self, view: LoopView<'_>) -> LoopControl {
        let t = view.tick.stamp.secs();
        if self.last.is_none() {
            // Real time starts at the first tick, not while the world was being built (up to
            // a second on a loaded machine, which the loop would then race to catch up).
            self.pacer.reanchor(t);
        }
        self.timeline.observe(view.tick);
        let mut snap = Snapshot::from_tick(view.tick, &SnapshotOptions::default());
        snap.camera = view
            .frame
            .map(|(f, _)| CameraView::new(f, view.stack.perception().image_tracks()));
        snap.sim = Some(self.sim_view(false));
        snap.events = self.timeline.recent(60);
        self.dash.publish(&snap);
        self.last = Some(snap);
        let stack = view.stack;
        let next = t + self.period_s;
        loop {
            while let Some(p) = self.dash.try_command() {
                self.apply(p, stack, t);
            }
            if self.pacer.paused {
                if self.pacer.step {
                    self.pacer.step = false;
                    self.pacer.reanchor(next);
                    return LoopControl::Continue;
                }
                if let Some(p) = self.dash.wait_command(Duration::from_millis(100)) {
                    self.apply(p, stack, t);
                }
                continue;
            }
            let due = self.pacer.due(next);
            let now = Instant::now();
            if now >= due {
                // Far behind (a slow machine, or the rate too high): catch up from here
                // instead of racing through the backlog.
                if now - due > Duration::from_secs(1) {
                    self.pacer.reanchor(next);
                }
                return LoopControl::Continue;
            }
            if let Some(p) = self
                .dash
                .wait_command((due - now).min(Duration::from_millis(20)))
            {
                self.apply(p, stack, t);
            }
        }
    }
}

/// `tagalong sim` with `--serve`.
pub fn sim_serve(a: &SimArgs) -> Result<()> {
    let s = &a.serve;
    let addr = s.serve.clone().unwrap_or_else(|| DEFAULT_ADDR.into());
    let rate = s.rate_or_real_time();
    if !(rate.is_finite() && rate > 0.0 && rate <= 100.0) {
        bail!("--rate {rate}: must be a number in (0, 100]");
    }
    let opts = run_options(a)?;
    crate::checks::prepare_out_dir("--out", &a.out)?;
    let scenario = load_scenario(&a.scenario)?;
    let world = scenario
        .resolve_world()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let dash = Dashboard::start(&DashboardConfig {
        addr: addr.clone(),
        token: token(s),
    })
    .with_context(|| format!("--serve {addr}"))?;
    dash.set_scene(&Scene::new(&scenario.name, &world.grid, &world.topo));
    eprintln!("dashboard: {}", dash.url());
    let duration_s = opts.duration_s.unwrap_or(scenario.duration_s);
    let mut live = Live {
        dash,
        timeline: Timeline::default(),
        pacer: Pacer {
            paused: false,
            step: false,
            rate,
            anchor: (Instant::now(), 0.0),
        },
        last: None,
        duration_s,
        period_s: opts.stack.robot.control_period_s,
    };
    let run = run_scenario_observed(&scenario, &opts, &mut |_| {}, &mut |view| {
        live.after_tick(view)
    })
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    write_run(&a.out, &scenario, &run)?;
    eprintln!(
        "run finished ({:.0} s simulated); wrote {}; the dashboard keeps the last tick (Ctrl-C to quit)",
        run.metrics.sim_seconds,
        a.out.display()
    );
    live.republish(true);
    loop {
        if let Some(p) = live.dash.wait_command(Duration::from_secs(1)) {
            p.answer(Reply::refused("the run has ended"));
        }
    }
}
