//! Resimulating before execution (DESIGN §6): ask the reward model for more
//! samples of the trajectories already imagined, so a close call between
//! candidates rests on a better estimate. Nothing imagined is recomputed.

use futures::future::join_all;
use tokio::sync::mpsc::UnboundedSender;

use super::event::PlanEvent;
use super::roles::{Roles, StepContext};
use super::step::StepPlan;
use crate::domain::{TrajectoryState, choose};

fn send(events: &Option<UnboundedSender<PlanEvent>>, event: PlanEvent) {
    if let Some(tx) = events {
        // A listener that went away does not stop the work.
        let _ = tx.send(event);
    }
}

/// Adds `samples` reward samples to each scored trajectory of `only` (or of
/// every live candidate), then chooses again. Each `Scored` event carries the
/// trajectory's whole sample list, old and new, so applying it replaces.
pub async fn resimulate(
    roles: &Roles,
    ctx: &StepContext,
    plan: &mut StepPlan,
    only: Option<usize>,
    samples: u32,
    events: Option<UnboundedSender<PlanEvent>>,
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
                    Ok((more, records)) => {
                        trajectory.samples.extend(more);
                        send(
                            events,
                            PlanEvent::Scored {
                                candidate: i,
                                trajectory: Some(t),
                                samples: trajectory.samples.clone(),
                            },
                        );
                        records
                    }
                    Err(e) => {
                        // The earlier samples still stand; only this call failed.
                        send(
                            events,
                            PlanEvent::Error {
                                stage: "resimulate".into(),
                                message: format!("candidate {i}, trajectory {t}: {e}"),
                            },
                        );
                        // The failed call is recorded with its error.
                        e.call().cloned().into_iter().collect()
                    }
                }
            });
        }
    }
    let records: Vec<_> = join_all(jobs).await.into_iter().flatten().collect();
    for call in records {
        send(&events, PlanEvent::Call { call: call.clone() });
        plan.calls.push(call);
    }
    plan.chosen = choose(&plan.candidates);
    if let Some((i, decided_by)) = plan.chosen {
        send(
            &events,
            PlanEvent::Decided {
                chosen: i,
                action: plan.candidates[i].action.clone(),
                decided_by,
                value: plan.candidates[i].value(),
            },
        );
    }
}
