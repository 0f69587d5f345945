//! Resimulating before execution: ask the reward model for more
//! samples of the trajectories already imagined, so a close call between
//! candidates rests on a better estimate. Nothing imagined is recomputed.

use futures::future::join_all;

use super::event::{Emitter, ErrorStage, PlanEvent};
use super::roles::{Roles, StepContext};
use super::step::StepPlan;
use crate::domain::{ScoreSample, TrajectoryState, UnreadableRewards, choose};

/// Adds `samples` reward samples to each scored trajectory of `only` (or of
/// every live candidate), then chooses again. Each `Scored` event carries the
/// trajectory's whole sample list, old and new, so applying it replaces.
/// The new samples are counted by the run's `unreadable` rule, as the first
/// ones were: otherwise an unreadable re-sample would count differently.
pub async fn resimulate(
    roles: &Roles,
    ctx: &StepContext,
    plan: &mut StepPlan,
    only: Option<usize>,
    samples: u32,
    unreadable: UnreadableRewards,
    events: Emitter,
) {
    let samples = samples.max(1);
    let mut jobs = Vec::new();
    for (i, c) in plan.candidates.iter_mut().enumerate() {
        if c.refined_out || only.is_some_and(|o| o != i) {
            continue;
        }
        for (t, trajectory) in c.trajectories.iter_mut().enumerate() {
            if trajectory.state != TrajectoryState::Scored || trajectory.steps.is_empty() {
                continue;
            }
            let events = &events;
            jobs.push(async move {
                match roles.reward.score(ctx, &trajectory.steps, samples).await {
                    Ok((mut more, records)) => {
                        ScoreSample::apply(&mut more, unreadable);
                        trajectory.samples.extend(more);
                        events.emit(PlanEvent::Scored {
                            candidate: i,
                            trajectory: Some(t),
                            samples: trajectory.samples.clone(),
                        });
                        records
                    }
                    Err(e) => {
                        // The earlier samples still stand; only this call failed.
                        events.emit(PlanEvent::Error {
                            stage: ErrorStage::Resimulate,
                            message: format!("candidate {i}, trajectory {t}: {e}"),
                        });
                        // The failed call is recorded with its error.
                        e.call().cloned().into_iter().collect()
                    }
                }
            });
        }
    }
    let records: Vec<_> = join_all(jobs).await.into_iter().flatten().collect();
    for call in records {
        events.emit(PlanEvent::Call { call: call.clone() });
        plan.calls.push(call);
    }
    plan.chosen = choose(&plan.candidates);
    if let Some((i, decided_by)) = plan.chosen {
        events.emit(PlanEvent::Chosen {
            chosen: i,
            action: plan.candidates[i].action.clone(),
            decided_by,
            value: plan.candidates[i].value(),
        });
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use async_trait::async_trait;

    use super::*;
    use crate::domain::{Action, Candidate, ElementId, ImaginedStep, Trajectory, Verdict};
    use crate::planner::roles::{Answer, Reward};

    /// A reward model whose every answer cannot be read.
    struct Unreadable;

    #[async_trait]
    impl Reward for Unreadable {
        async fn score(
            &self,
            _: &StepContext,
            _: &[ImaginedStep],
            samples: u32,
        ) -> Answer<Vec<ScoreSample>> {
            let sample = ScoreSample {
                verdict: None,
                on_track: None,
                reasoning: "no verdict in the answer".into(),
                counts_zero: false,
            };
            Ok((vec![sample; samples as usize], Vec::new()))
        }

        async fn value(
            &self,
            ctx: &StepContext,
            _: &crate::planner::roles::ValueQuery,
            samples: u32,
        ) -> Answer<Vec<ScoreSample>> {
            self.score(ctx, &[], samples).await
        }
    }

    fn scored_plan() -> StepPlan {
        let first = ScoreSample {
            verdict: Some(Verdict::Success),
            on_track: Some(true),
            reasoning: String::new(),
            counts_zero: false,
        };
        let trajectory = Trajectory {
            steps: vec![ImaginedStep {
                action: Some(Action::Click { id: ElementId(1) }),
                said: None,
                change: "the cart opens".into(),
            }],
            samples: vec![first],
            state: TrajectoryState::Scored,
            error: None,
        };
        StepPlan {
            candidates: vec![Candidate {
                action: Action::Click { id: ElementId(1) },
                count: 1,
                prior: 1.0,
                first_seen: 0,
                refined_out: false,
                trajectories: vec![trajectory],
                direct_samples: Vec::new(),
            }],
            chosen: None,
            samples: 1,
            unreadable: 0,
            calls: Vec::new(),
        }
    }

    #[tokio::test]
    async fn an_unreadable_resample_counts_by_the_runs_rule() {
        let mut roles = crate::planner::offline::roles().expect("offline roles");
        roles.reward = Arc::new(Unreadable);
        let ctx = StepContext {
            task: "buy a charger".into(),
            observation: Arc::default(),
            screenshot: None,
            history: Vec::new(),
            task_images: Arc::default(),
        };
        for (rule, counts_zero) in [
            (UnreadableRewards::Zero, true),
            (UnreadableRewards::Skip, false),
        ] {
            let mut plan = scored_plan();
            resimulate(&roles, &ctx, &mut plan, None, 2, rule, Emitter::none()).await;
            let samples = &plan.candidates[0].trajectories[0].samples;
            assert_eq!(samples.len(), 3, "the first sample and two new ones");
            assert!(
                samples[1..].iter().all(|s| s.counts_zero == counts_zero),
                "{rule:?}: {samples:?}"
            );
        }
    }
}
