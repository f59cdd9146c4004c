//! The dashboard flags of `tagalong sim` (`--serve`, `--rate`, `--token`, `--operator`), apart
//! from `serve_cmd` so that `commands` (which holds `SimArgs`) and `serve_cmd` (which runs
//! them) do not import each other.

use clap::Args;
use tagalong_dashboard::DEFAULT_ADDR;

/// The dashboard options of `tagalong sim`.
#[derive(Args, Clone, Debug)]
pub struct ServeArgs {
    /// Serve the operator's live dashboard while the run goes on, paced at real time
    /// (default address 127.0.0.1:8787; open it in a browser).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = DEFAULT_ADDR)]
    pub serve: Option<String>,
    /// With --serve: simulated seconds per wall second (0 < rate ≤ 100; default 1). With
    /// --ros: the same, 0 running as fast as the node on the wire answers. Refused without
    /// either (a plain `sim` runs as fast as it can).
    #[arg(long)]
    pub rate: Option<f64>,
    /// With --serve: every request to the dashboard must carry this token (`Authorization:
    /// Bearer T`, or `?token=T` on the page). Default: the TAGALONG_TOKEN environment
    /// variable; required for an address that is not loopback. Refused without --serve.
    #[arg(long)]
    pub token: Option<String>,
    /// Who tags the target: the simulated operator, from truth (`sim`), or nobody
    /// (`none`: tag it from the dashboard, or over the wire with --ros).
    #[arg(long, value_enum, default_value = "sim")]
    pub operator: OperatorArg,
    /// The simulated operator's first tag no earlier than this, sim s (default 0: at the
    /// first camera frame that shows the target).
    #[arg(long, value_name = "S")]
    pub tag_at: Option<f64>,
}

impl Default for ServeArgs {
    fn default() -> Self {
        Self {
            serve: None,
            rate: None,
            token: None,
            operator: OperatorArg::Sim,
            tag_at: None,
        }
    }
}

impl ServeArgs {
    /// `--rate`, or real time.
    pub fn rate_or_real_time(&self) -> f64 {
        self.rate.unwrap_or(1.0)
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OperatorArg {
    Sim,
    None,
}
