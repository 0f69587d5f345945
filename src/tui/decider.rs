//! The person's side of the decision seam: the agent task asks through this
//! decider, which forwards the question to the UI loop and waits for the
//! answer. While waiting it deepens the plan when asked (expand depth,
//! resimulate); a decision that arrives meanwhile cancels that work.

use async_trait::async_trait;
use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender};

use crate::app::Msg;
use crate::planner::PlanEvent;
use crate::planner::decide::{Decider, Decision, DecisionPoint, HaltStatus, propose, unvalued};
use crate::planner::expand_depth;
use crate::planner::resample::resimulate;

/// What the UI asks of the decider.
#[derive(Debug, Clone)]
pub enum Order {
    Decide {
        step: u32,
        decision: Decision,
    },
    Expand {
        step: u32,
        only: Option<usize>,
    },
    Resimulate {
        step: u32,
        only: Option<usize>,
        samples: u32,
    },
}

pub struct PersonDecider {
    pub ui: UnboundedSender<Msg>,
    pub orders: UnboundedReceiver<Order>,
    pub events: UnboundedSender<PlanEvent>,
}

fn quit() -> Decision {
    Decision::Halt {
        status: HaltStatus::Quit,
        reason: "the inspector closed".into(),
    }
}

#[async_trait]
impl Decider for PersonDecider {
    async fn decide(&mut self, point: DecisionPoint<'_>) -> Decision {
        let step = point.step;
        if self
            .ui
            .send(Msg::Asked {
                step,
                proposed: point.proposed.clone(),
            })
            .is_err()
        {
            return quit();
        }
        loop {
            let Some(order) = self.orders.recv().await else {
                return quit();
            };
            let events = Some(self.events.clone());
            match order {
                Order::Decide { step: s, decision } if s == step => return decision,
                Order::Expand { step: s, only } if s == step => {
                    let work = expand_depth(
                        point.roles,
                        point.settings,
                        point.ctx,
                        point.plan,
                        only,
                        events,
                    );
                    tokio::select! {
                        () = work => {}
                        order = self.orders.recv() => match order {
                            Some(Order::Decide { step: s, decision }) if s == step => return decision,
                            None => return quit(),
                            // Anything else while working: the work is dropped (cancelled).
                            Some(_) => {}
                        },
                    }
                }
                Order::Resimulate {
                    step: s,
                    only,
                    samples,
                } if s == step => {
                    let work =
                        resimulate(point.roles, point.ctx, point.plan, only, samples, events);
                    tokio::select! {
                        () = work => {}
                        order = self.orders.recv() => match order {
                            Some(Order::Decide { step: s, decision }) if s == step => return decision,
                            None => return quit(),
                            Some(_) => {}
                        },
                    }
                }
                // An answer to an earlier question: the person moved on.
                _ => continue,
            }
            // Deeper work may have given the candidates values they lacked.
            let proposed = propose(
                &point.plan.candidates,
                point.plan.chosen,
                &point.ctx.observation,
                point.effects,
                unvalued(&point.plan.candidates, point.settings),
                point.policy,
            );
            if self.ui.send(Msg::WorkDone { step, proposed }).is_err() {
                return quit();
            }
        }
    }
}
