//! The simulated operator (the evaluator's side of the closed loop): tags the target at the
//! start and re-tags it after a failed occlusion event, from truth the stack never sees.

use tagalong_eval::EvalConfig;

/// The simulated operator (the evaluator's side; the stack never sees the truth it uses).
/// The operator tags the target at the start, and re-tags it when the stack has failed an
/// occlusion event: the target became observable again after ≥ `min_event_s` unobservable,
/// and `reacquire_window_s` later the stack still does not hold it — or the stack has not held
/// it for `retag_timeout_s`. The re-tag is a click on the target's box in the next camera frame
/// that shows it. Without it one loss would go on failing every later occlusion of the run.
#[derive(Debug, Clone, Default)]
pub struct Operator {
    unobservable_since: Option<f64>,
    reappeared_at: Option<f64>,
    last_held: Option<f64>,
    /// Whether a re-tag is due (the operator clicks at the next frame that shows the target).
    pub due: bool,
    /// Re-tags done so far.
    pub retags: usize,
}

impl Operator {
    /// Update with one tick's truth; returns whether a re-tag is due.
    pub fn observe(&mut self, t: f64, observable: bool, held: bool, cfg: &EvalConfig) -> bool {
        if held {
            self.last_held = Some(t);
            self.reappeared_at = None;
        }
        if !observable {
            self.unobservable_since.get_or_insert(t);
        } else if let Some(since) = self.unobservable_since.take() {
            if t - since >= cfg.min_event_s - 1e-9 && !held {
                self.reappeared_at = Some(t);
            }
        }
        let failed_event = self
            .reappeared_at
            .is_some_and(|r| t - r > cfg.reacquire_window_s);
        let long_unheld = self.last_held.is_some_and(|h| t - h > cfg.retag_timeout_s);
        if failed_event || long_unheld {
            self.due = true;
        }
        self.due
    }

    pub fn retagged(&mut self, t: f64) {
        self.due = false;
        self.reappeared_at = None;
        self.last_held = Some(t);
        self.retags += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feed the operator a 10 Hz timeline from a closure (observable, held).
    fn operator_due_at(f: impl Fn(f64) -> (bool, bool)) -> Option<f64> {
        let cfg = EvalConfig::default();
        let mut op = Operator::default();
        (0..1000).map(|k| k as f64 * 0.1).find(|&t| {
            let (observable, held) = f(t);
            op.observe(t, observable, held, &cfg)
        })
    }

    #[test]
    fn the_operator_retags_only_after_a_failed_event() {
        // Hidden 10–13 s, re-acquired at 15 s: no re-tag.
        assert_eq!(
            operator_due_at(|t| (!(10.0..13.0).contains(&t), !(10.0..15.0).contains(&t))),
            None
        );
        // Hidden 10–13 s, never re-acquired: due once the 10 s window after 13 s has passed.
        let due = operator_due_at(|t| (!(10.0..13.0).contains(&t), t < 10.0)).unwrap();
        assert!((due - 23.1).abs() < 0.11, "due at {due}");
        // Never unobservable but never held again (following someone else): due after 30 s.
        let due = operator_due_at(|t| (true, t < 10.0)).unwrap();
        assert!((due - 40.0).abs() < 0.11, "due at {due}");
    }
}
