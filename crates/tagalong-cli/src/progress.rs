//! Progress bars, and the harness's worker pool behind one: the one place `bench` and
//! `predict-eval` run jobs in parallel.

use indicatif::{ProgressBar, ProgressStyle};
use tagalong_harness::pool::{run_parallel, PoolError};

/// A bar titled `what` of `len` steps.
pub fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} {msg} ({elapsed}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// Run `work` over `jobs` on `workers` threads with a bar titled `what` (unit `runs`);
/// `label` names a finished job in the bar. Results come back in the jobs' order.
pub fn run_with_bar<J, R>(
    what: &str,
    jobs: &[J],
    workers: usize,
    work: impl Fn(&J) -> R + Sync,
    label: impl Fn(&J) -> String + Sync,
) -> Vec<Result<R, PoolError>>
where
    J: Sync,
    R: Send,
{
    let pb = progress_bar(jobs.len() as u64, what);
    let out = run_parallel(jobs, workers, work, |_, job| {
        pb.set_message(format!("runs {}", label(job)));
        pb.inc(1);
    });
    pb.finish_and_clear();
    out
}
