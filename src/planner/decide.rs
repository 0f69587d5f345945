//! Who decides what a planned step executes (see ARCHITECTURE.md). The run loop plans,
//! asks its [`Decider`], then carries the decision out: without a person the
//! gate decides ([`GateDecider`]); the inspector decides through a person,
//! who may also deepen the simulation before answering.

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use super::gate::{self, GateRules, GateVerdict};
use super::roles::{Roles, StepContext};
use super::step::{PlannerKind, Settings, StepPlan};
use crate::domain::{
    Action, ActionEffects, Candidate, DecidedBy, Observation, ScoreSample, TrajectoryState,
};

/// The planner's pick after the gate: which candidate, how the planner chose
/// it, and what the gate says about executing it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recommendation {
    pub index: usize,
    pub decided_by: DecidedBy,
    pub verdict: GateVerdict,
}

/// Everything a decider may look at, and the plan it may deepen.
pub struct DecisionPoint<'a> {
    pub step: u32,
    pub ctx: &'a StepContext,
    pub plan: &'a mut StepPlan,
    pub proposed: Option<Recommendation>,
    pub roles: &'a Roles,
    pub settings: &'a Settings,
    pub rules: &'a GateRules,
    /// What each candidate's action can trigger, as the browser said before
    /// the step was decided (index-aligned with `plan.candidates`).
    pub effects: &'a [ActionEffects],
    /// Where deeper work the decider asks for reports, stamped with `step`.
    pub events: &'a super::event::Emitter,
}

/// What happens with a planned step; recorded with who decided and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "decision", rename_all = "snake_case")]
pub enum Decision {
    /// Execute `action` (a person may have picked or edited it); `stop`
    /// ends the run with its answer.
    Execute {
        action: Action,
        decided_by: DecidedBy,
        reason: String,
    },
    /// Execute nothing and plan this step again on a fresh observation,
    /// with a new task when a person edited it.
    Skip {
        reason: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        task: Option<String>,
    },
    /// End the run here.
    Halt { status: HaltStatus, reason: String },
}

/// Why a decider ended the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HaltStatus {
    /// The gate wants a person and none is there.
    NeedsApproval,
    /// Policy forbids the only actions left.
    Refused,
    /// A person ended the run.
    Quit,
}

#[async_trait]
pub trait Decider: Send {
    async fn decide(&mut self, point: DecisionPoint<'_>) -> Decision;
}

/// The decider without a person (`run --no-tui`): executes what the gate
/// lets through, stops where it would ask.
#[derive(Debug, Default, Clone, Copy)]
pub struct GateDecider;

#[async_trait]
impl Decider for GateDecider {
    async fn decide(&mut self, point: DecisionPoint<'_>) -> Decision {
        let Some(proposed) = point.proposed else {
            return Decision::Skip {
                reason: "no candidate to choose".into(),
                task: None,
            };
        };
        let action = point.plan.candidates[proposed.index].action.clone();
        match proposed.verdict {
            GateVerdict::Execute => Decision::Execute {
                reason: planner_reason(&point.plan.candidates[proposed.index], proposed.decided_by),
                action,
                decided_by: proposed.decided_by,
            },
            GateVerdict::Ask { reasons } => Decision::Halt {
                status: HaltStatus::NeedsApproval,
                reason: format!("{action} needs approval: {}", reasons.join("; ")),
            },
            GateVerdict::Refuse { reason } => Decision::Halt {
                status: HaltStatus::Refused,
                reason: format!("refused: {reason}"),
            },
        }
    }
}

/// Why the planner picked a candidate, in words for the journal.
pub fn planner_reason(candidate: &Candidate, decided_by: DecidedBy) -> String {
    match (decided_by, candidate.value()) {
        (DecidedBy::Value, Some(v)) => format!("planner: highest value {v:.2}"),
        (DecidedBy::Only, _) => "planner: the only candidate left".into(),
        (DecidedBy::Human, _) => "a person chose it".into(),
        _ => format!(
            "planner: most frequent proposal ({} samples)",
            candidate.count
        ),
    }
}

/// Why no candidate has a value when the planner needed one: the model that
/// failed ("world model unavailable", "reward model unavailable"). `None`
/// when some live candidate has a value, or the planner values nothing
/// (reactive goes by the prior by design).
pub fn unvalued(candidates: &[Candidate], settings: &Settings) -> Option<&'static str> {
    let live: Vec<&Candidate> = candidates.iter().filter(|c| !c.refined_out).collect();
    if settings.planner.reactive() || live.is_empty() || live.iter().any(|c| read_a_reward(c)) {
        return None;
    }
    if settings.planner == PlannerKind::Rerank {
        return Some("reward model unavailable");
    }
    // A trajectory that failed before it had all its imagined steps lost its
    // world model (or imagined policy); one that failed after, its reward.
    let imagining_failed = live.iter().flat_map(|c| &c.trajectories).any(|t| {
        t.state == TrajectoryState::Failed
            && (t.steps.len() as u32) < settings.horizon.max(1)
            && !t.stopped()
    });
    Some(if imagining_failed {
        "world model unavailable"
    } else {
        "reward model unavailable"
    })
}

/// Whether any reward sample of `candidate` could be read. An unreadable
/// sample may count 0 in the mean, so a reward model that answers garbage
/// gives every candidate 0.0: a value that says nothing about the action.
fn read_a_reward(candidate: &Candidate) -> bool {
    if !candidate.direct_samples.is_empty() {
        return candidate.direct_samples.iter().any(ScoreSample::readable);
    }
    candidate
        .trajectories
        .iter()
        .any(|t| t.samples.iter().any(ScoreSample::readable))
}

/// The gate's verdict on candidate `i`, with what its action triggers and,
/// when no candidate could be valued, why.
fn judge(
    candidates: &[Candidate],
    i: usize,
    obs: &Observation,
    effects: &[ActionEffects],
    unvalued: Option<&str>,
    rules: &GateRules,
) -> GateVerdict {
    let action = &candidates[i].action;
    let verdict = gate::assess(action, obs, effects.get(i), candidates, Some(i), rules);
    match unvalued {
        Some(why) => gate::unvalued(action, verdict, why, rules),
        None => verdict,
    }
}

/// The candidate to execute: the planner's choice, or, when the gate
/// refuses it, the best other candidate the gate lets through. `effects` is
/// what each candidate's action triggers (index-aligned; missing ones are
/// judged by labels), `unvalued` why no candidate has a value, if so.
pub fn recommend(
    candidates: &[Candidate],
    chosen: Option<(usize, DecidedBy)>,
    obs: &Observation,
    effects: &[ActionEffects],
    unvalued: Option<&str>,
    rules: &GateRules,
) -> Option<Recommendation> {
    let (first, decided_by) = chosen?;
    // Without a value the pick is the prior's, whatever the planner called it.
    let decided_by = if unvalued.is_some() && decided_by != DecidedBy::Human {
        DecidedBy::Prior
    } else {
        decided_by
    };
    let verdict = judge(candidates, first, obs, effects, unvalued, rules);
    if !matches!(verdict, GateVerdict::Refuse { .. }) {
        return Some(Recommendation {
            index: first,
            decided_by,
            verdict,
        });
    }
    // The next best in the one order the inspector shows too.
    let order = crate::domain::plan::rank(candidates)
        .into_iter()
        .filter(|&i| i != first && !candidates[i].refined_out);
    for i in order {
        let v = judge(candidates, i, obs, effects, unvalued, rules);
        if !matches!(v, GateVerdict::Refuse { .. }) {
            return Some(Recommendation {
                index: i,
                decided_by,
                verdict: v,
            });
        }
    }
    Some(Recommendation {
        index: first,
        decided_by,
        verdict,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::{ElementId, ImaginedStep, ScoreSample, Trajectory, Verdict};

    fn candidate(id: u32, trajectories: Vec<Trajectory>) -> Candidate {
        Candidate {
            action: Action::Click { id: ElementId(id) },
            count: 1,
            prior: 0.5,
            first_seen: id as usize,
            refined_out: false,
            trajectories,
            direct_samples: Vec::new(),
        }
    }

    fn failed(steps: usize) -> Trajectory {
        Trajectory {
            steps: (0..steps)
                .map(|_| ImaginedStep {
                    action: Some(Action::GoBack),
                    said: None,
                    change: "the page goes back".into(),
                })
                .collect(),
            state: TrajectoryState::Failed,
            error: Some("503".into()),
            ..Trajectory::new()
        }
    }

    fn scored() -> Trajectory {
        Trajectory {
            samples: vec![ScoreSample {
                verdict: Some(Verdict::Success),
                on_track: Some(true),
                reasoning: String::new(),
                counts_zero: false,
            }],
            state: TrajectoryState::Scored,
            ..failed(1)
        }
    }

    #[test]
    fn a_failed_world_model_or_reward_leaves_the_step_unvalued_and_says_which() {
        let settings = Settings::default();
        let world = [candidate(0, vec![failed(0)]), candidate(1, vec![failed(0)])];
        assert_eq!(unvalued(&world, &settings), Some("world model unavailable"));
        let reward = [candidate(0, vec![failed(1)]), candidate(1, vec![failed(1)])];
        assert_eq!(
            unvalued(&reward, &settings),
            Some("reward model unavailable")
        );
        let one_valued = [candidate(0, vec![failed(0)]), candidate(1, vec![scored()])];
        assert_eq!(unvalued(&one_valued, &settings), None);
        let reactive = Settings {
            planner: PlannerKind::Reactive,
            ..settings
        };
        assert_eq!(unvalued(&world, &reactive), None, "reactive never values");
    }

    #[test]
    fn zeros_from_unreadable_reward_samples_are_no_value() {
        let mut garbage = scored();
        garbage.samples = vec![ScoreSample {
            verdict: None,
            on_track: None,
            reasoning: "not JSON".into(),
            counts_zero: true,
        }];
        let candidates = [
            candidate(0, vec![garbage.clone()]),
            candidate(1, vec![garbage]),
        ];
        assert_eq!(candidates[0].value(), Some(0.0), "counted as 0");
        assert_eq!(
            unvalued(&candidates, &Settings::default()),
            Some("reward model unavailable")
        );
        let read = [candidates[0].clone(), candidate(1, vec![scored()])];
        assert_eq!(unvalued(&read, &Settings::default()), None);
    }

    #[test]
    fn an_unvalued_pick_is_the_prior_s_and_guarded_asks_why() {
        let candidates = [candidate(0, vec![failed(0)])];
        let obs = Observation::default();
        let rules = GateRules::for_start(
            crate::planner::gate::Autonomy::Guarded,
            "http://127.0.0.1:1/",
            &[],
        );
        let p = recommend(
            &candidates,
            Some((0, DecidedBy::Only)),
            &obs,
            &[],
            Some("world model unavailable"),
            &rules,
        )
        .unwrap();
        assert_eq!(p.decided_by, DecidedBy::Prior);
        assert_eq!(
            p.verdict,
            GateVerdict::Ask {
                reasons: vec!["world model unavailable".into()]
            }
        );
    }
}
