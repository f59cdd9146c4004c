//! The explicit search once a prediction is spent: go to where the person was last seen,
//! rotate in place, then visit the junctions the hypotheses pass, until `search_timeout_s`
//! says the predictor gives up (`PursuitMode::Spent`). Recovery is a named behaviour, not a
//! hidden fix inside the pursuit.

use crate::config::SearchConfig;
use crate::predictor::{PursuitMode, SearchPhase};
use tagalong_core::{NodeId, NodeKind, Point2, PursuitGoal, Stamp, TopoMap};

/// State of one search.
#[derive(Debug, Clone, PartialEq)]
pub struct Search {
    phase: SearchPhase,
    started: Stamp,
    phase_started: Stamp,
    last_seen: Option<Point2>,
    junctions: Vec<Point2>,
    next_junction: usize,
}

impl Search {
    /// Start searching at `now`. `junctions` are visited in the order given.
    pub fn new(now: Stamp, last_seen: Option<Point2>, junctions: Vec<Point2>) -> Self {
        let last_seen = last_seen.filter(|p| p.is_finite());
        let phase = if last_seen.is_some() {
            SearchPhase::GoToLastSeen
        } else {
            SearchPhase::Scan
        };
        Self {
            phase,
            started: now,
            phase_started: now,
            last_seen,
            junctions: junctions.into_iter().filter(|p| p.is_finite()).collect(),
            next_junction: 0,
        }
    }

    pub fn phase(&self) -> SearchPhase {
        self.phase
    }

    /// Advance the search to `now` with the robot at `robot` (`None` when its pose is not
    /// finite: only the timeouts advance the phases) and say what to pursue.
    pub fn step(
        &mut self,
        robot: Option<Point2>,
        now: Stamp,
        cfg: &SearchConfig,
    ) -> (PursuitGoal, PursuitMode) {
        if now.since(self.started) >= cfg.search_timeout_s {
            return (PursuitGoal::Hold, PursuitMode::Spent);
        }
        let arrived = |p: Point2| robot.is_some_and(|r| r.distance(p) <= cfg.arrive_radius_m);
        // Each pass either returns or moves to a later phase; four passes cover every chain.
        for _ in 0..4 {
            let in_phase = now.since(self.phase_started);
            match self.phase {
                SearchPhase::GoToLastSeen => match self.last_seen {
                    Some(p) if !arrived(p) && in_phase < cfg.leg_timeout_s => {
                        return (
                            PursuitGoal::Point { position: p },
                            PursuitMode::Searching(SearchPhase::GoToLastSeen),
                        );
                    }
                    _ => self.enter(SearchPhase::Scan, now),
                },
                SearchPhase::Scan => {
                    if in_phase >= cfg.scan_duration_s
                        && self.next_junction < self.junctions.len().min(cfg.max_junctions)
                    {
                        self.enter(SearchPhase::VisitJunctions, now);
                    } else {
                        return (PursuitGoal::Hold, PursuitMode::Searching(SearchPhase::Scan));
                    }
                }
                SearchPhase::VisitJunctions => {
                    while self.next_junction < self.junctions.len().min(cfg.max_junctions) {
                        let j = self.junctions[self.next_junction];
                        if !arrived(j) && now.since(self.phase_started) < cfg.leg_timeout_s {
                            return (
                                PursuitGoal::Point { position: j },
                                PursuitMode::Searching(SearchPhase::VisitJunctions),
                            );
                        }
                        self.next_junction += 1;
                        self.phase_started = now;
                    }
                    // Every junction visited: a last look around until the timeout.
                    self.next_junction = usize::MAX;
                    self.enter(SearchPhase::Scan, now);
                }
            }
        }
        (PursuitGoal::Hold, PursuitMode::Searching(self.phase))
    }

    fn enter(&mut self, phase: SearchPhase, now: Stamp) {
        self.phase = phase;
        self.phase_started = now;
    }
}

/// The junctions (every node but a plain waypoint) along the given node paths, in order,
/// each once, at most `max`.
pub fn junction_points<'a>(
    map: &TopoMap,
    paths: impl IntoIterator<Item = &'a [NodeId]>,
    max: usize,
) -> Vec<Point2> {
    let mut seen: Vec<NodeId> = Vec::new();
    for path in paths {
        for &n in path {
            if seen.len() >= max {
                break;
            }
            if map.nodes[n].kind != NodeKind::Waypoint && !seen.contains(&n) {
                seen.push(n);
            }
        }
    }
    seen.into_iter().map(|n| map.nodes[n].position).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn search_goes_to_last_seen_then_scans_then_visits_junctions_then_is_spent() {
        let cfg = SearchConfig::default();
        let last = Point2::new(5.0, 0.0);
        let j = Point2::new(10.0, 0.0);
        let mut s = Search::new(Stamp(0.0), Some(last), vec![j]);
        let robot = Point2::new(0.0, 0.0);
        let (g, m) = s.step(Some(robot), Stamp(0.1), &cfg);
        assert_eq!(m, PursuitMode::Searching(SearchPhase::GoToLastSeen));
        assert_eq!(g, PursuitGoal::Point { position: last });
        let (g, m) = s.step(Some(last), Stamp(3.0), &cfg);
        assert_eq!(
            (g, m),
            (PursuitGoal::Hold, PursuitMode::Searching(SearchPhase::Scan))
        );
        let (g, m) = s.step(Some(last), Stamp(3.0 + cfg.scan_duration_s), &cfg);
        assert_eq!(m, PursuitMode::Searching(SearchPhase::VisitJunctions));
        assert_eq!(g, PursuitGoal::Point { position: j });
        let (_, m) = s.step(Some(j), Stamp(12.0), &cfg);
        assert_eq!(m, PursuitMode::Searching(SearchPhase::Scan));
        let (g, m) = s.step(Some(j), Stamp(cfg.search_timeout_s), &cfg);
        assert_eq!((g, m), (PursuitGoal::Hold, PursuitMode::Spent));
    }

    #[test]
    fn search_without_a_pose_advances_on_timeouts() {
        let cfg = SearchConfig::default();
        let mut s = Search::new(Stamp(0.0), Some(Point2::new(5.0, 0.0)), vec![]);
        let (_, m) = s.step(None, Stamp(cfg.leg_timeout_s + 0.1), &cfg);
        assert_eq!(m, PursuitMode::Searching(SearchPhase::Scan));
    }
}
