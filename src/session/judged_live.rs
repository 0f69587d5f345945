//! `run --judge`: the judge reads each step as it completes. A tap between
//! the run and its recorder passes every event on at once, keeps the pages
//! it saw, and when an executed step ends judges it on a task of its own
//! (the run does not wait); each judgement is recorded as it lands.

use std::collections::BTreeMap;
use std::sync::Arc;

use tokio::sync::mpsc::{UnboundedSender, unbounded_channel};
use tokio::task::JoinHandle;

use super::judged::{Evidence, best_valued};
use crate::domain::{Executed, Observation};
use crate::judge::{Judge, JudgeNames, judge_step};
use crate::llm::Png;
use crate::planner::{PlanEvent, StepEvent};

/// A sender for the run, forwarding to `record`; the handle ends once the
/// run's senders are gone and every judgement is recorded.
pub fn judging_tap(
    record: UnboundedSender<StepEvent>,
    judge: Arc<dyn Judge>,
    names: JudgeNames,
) -> (UnboundedSender<StepEvent>, JoinHandle<()>) {
    let (tx, mut rx) = unbounded_channel::<StepEvent>();
    let handle = tokio::spawn(async move {
        // The last two pages: the one a step planned on and the one after.
        let mut pages: BTreeMap<u32, Observation> = BTreeMap::new();
        let mut pending: Vec<JoinHandle<()>> = Vec::new();
        while let Some(stamped) = rx.recv().await {
            match &stamped.event {
                PlanEvent::Observed { step, observation } => {
                    pages.insert(*step, (**observation).clone());
                    while pages.len() > 2 {
                        pages.pop_first();
                    }
                }
                PlanEvent::StepEnded { report } => {
                    let step = report.step;
                    let evidence = (|| {
                        if !report.executed {
                            return None;
                        }
                        let comparison = report.comparison.clone()?;
                        if comparison.predicted.iter().all(|p| p.trim().is_empty()) {
                            return None;
                        }
                        let action = report.chosen.clone()?;
                        let before = pages.get(&step)?.clone();
                        let after = pages.get(&(step + 1))?.clone();
                        let shot = |o: &Observation| {
                            o.screenshot
                                .as_ref()
                                .filter(|s| !s.png.is_empty())
                                .map(|s| Png(Arc::new(s.png.clone())))
                        };
                        Some(Evidence {
                            step,
                            described: Executed {
                                action: action.clone(),
                                target: report.target.clone(),
                            }
                            .to_string(),
                            action,
                            before_shot: shot(&before),
                            after_shot: shot(&after),
                            before,
                            after,
                            comparison,
                            best_valued: best_valued(report),
                        })
                    })();
                    if let Some(ev) = evidence {
                        let (judge, names, out) = (judge.clone(), names.clone(), record.clone());
                        pending.push(tokio::spawn(async move {
                            let j = judge_step(
                                judge.as_ref(),
                                &names,
                                &ev.view(&ev.comparison.predicted),
                            )
                            .await;
                            let _ = out.send(StepEvent {
                                step: j.step,
                                event: PlanEvent::Judged {
                                    judgement: Box::new(j),
                                },
                            });
                        }));
                    }
                }
                _ => {}
            }
            // A recorder that stopped is the run's concern, not the tap's.
            let _ = record.send(stamped);
        }
        for p in pending {
            let _ = p.await;
        }
    });
    (tx, handle)
}
