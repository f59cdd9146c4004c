//! A small worker pool: independent jobs on `workers` threads, results in the jobs' order.
//! Progress is reported through a callback (the CLI draws a bar from it), and a job that
//! panics becomes an error for that job instead of taking the whole pool down.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// A job that did not produce a result.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PoolError {
    /// The job panicked (a bug: the message is the panic's, if it was a string).
    #[error("job {index} panicked: {message}")]
    Panicked { index: usize, message: String },
}

/// Run `work` on every job with `workers` threads (at least one). `done(index, job)` is called
/// after each job finishes, from the worker that ran it. The result of job `k` is at `k`.
pub fn run_parallel<J, R, W, D>(
    jobs: &[J],
    workers: usize,
    work: W,
    done: D,
) -> Vec<Result<R, PoolError>>
where
    J: Sync,
    R: Send,
    W: Fn(&J) -> R + Sync,
    D: Fn(usize, &J) + Sync,
{
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<Result<R, PoolError>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers.max(1).min(jobs.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(job) = jobs.get(k) else { break };
                let r =
                    catch_unwind(AssertUnwindSafe(|| work(job))).map_err(|p| PoolError::Panicked {
                        index: k,
                        message: panic_message(p.as_ref()),
                    });
                // A poisoned lock only means another job panicked while holding it, which
                // cannot happen (nothing panics under it); take the data either way.
                let mut all = slots.lock().unwrap_or_else(|e| e.into_inner());
                all[k] = Some(r);
                drop(all);
                done(k, job);
            });
        }
    });
    slots
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .enumerate()
        .map(|(k, r)| {
            r.unwrap_or(Err(PoolError::Panicked {
                index: k,
                message: "did not finish".into(),
            }))
        })
        .collect()
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_jobs_order_and_every_job_reports_done() {
        let jobs: Vec<u64> = (0..50).collect();
        let seen = AtomicUsize::new(0);
        let out = run_parallel(
            &jobs,
            4,
            |j| j * j,
            |_, _| {
                seen.fetch_add(1, Ordering::SeqCst);
            },
        );
        let squares: Vec<u64> = out.into_iter().map(|r| r.expect("no panic")).collect();
        assert_eq!(squares, jobs.iter().map(|j| j * j).collect::<Vec<_>>());
        assert_eq!(seen.load(Ordering::SeqCst), 50);
    }

    #[test]
    fn a_panicking_job_is_an_error_for_that_job_only() {
        let jobs = [1, 2, 3];
        let out = run_parallel(
            &jobs,
            2,
            |&j| if j == 2 { panic!("boom {j}") } else { j },
            |_, _| {},
        );
        assert_eq!(out[0], Ok(1));
        assert_eq!(out[2], Ok(3));
        assert!(
            matches!(&out[1], Err(PoolError::Panicked { index: 1, message }) if message.contains("boom 2"))
        );
    }
}
