//! The person's side of the decision seam: the agent task asks through this
//! decider, which forwards the question to the UI loop and waits for the
//! answer. While waiting it deepens the plan when asked (expand depth,
//! resimulate), and reads what a person's pick triggers on the page, so the
//! inspector judges it as the gate will; a decision that arrives meanwhile
//! cancels deeper work.

use std::sync::Arc;

use async_trait::async_trait;
use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender};

use crate::app::Msg;
use crate::browser::Browser;
use crate::domain::{Action, ActionEffects};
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
    /// What `action` triggers on the page, answered as `Msg::Assessed`.
    Assess {
        step: u32,
        ticket: u32,
        action: Action,
    },
}

pub struct PersonDecider {
    pub ui: UnboundedSender<Msg>,
    pub orders: UnboundedReceiver<Order>,
    /// The run's browser, asked only while the run loop waits for a
    /// decision (it does nothing with the page meanwhile).
    pub browser: Arc<dyn Browser>,
}

impl PersonDecider {
    /// Tells the inspector what `action` triggers; a browser that cannot
    /// say leaves its reason, which the gate counts against the action.
    async fn assess(&self, step: u32, ticket: u32, action: &Action) -> bool {
        let effects = match self.browser.effects(action).await {
            Ok(e) => e,
            Err(e) => {
                tracing::warn!("reading what a person's `{action}` triggers: {e}");
                ActionEffects::unreadable(e.to_string())
            }
        };
        self.ui
            .send(Msg::Assessed {
                step,
                ticket,
                effects,
            })
            .is_ok()
    }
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
                effects: point.effects.to_vec(),
            })
            .is_err()
        {
            return quit();
        }
        // An order that arrived while deeper work ran, to carry out next.
        let mut next: Option<Order> = None;
        loop {
            let order = match next.take() {
                Some(o) => o,
                None => match self.orders.recv().await {
                    Some(o) => o,
                    None => return quit(),
                },
            };
            let events = point.events.clone();
            match order {
                Order::Decide { step: s, decision } if s == step => return decision,
                Order::Assess {
                    step: s,
                    ticket,
                    action,
                } if s == step => {
                    if !self.assess(step, ticket, &action).await {
                        return quit();
                    }
                    continue;
                }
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
                            // A pick while working: the work is dropped (cancelled)
                            // and the pick's effects read.
                            Some(o @ Order::Assess { .. }) => next = Some(o),
                            // Anything else while working: the work is dropped.
                            Some(_) => {}
                        },
                    }
                }
                Order::Resimulate {
                    step: s,
                    only,
                    samples,
                } if s == step => {
                    let unreadable = point.settings.unreadable_rewards;
                    let work = resimulate(
                        point.roles,
                        point.ctx,
                        point.plan,
                        only,
                        samples,
                        unreadable,
                        events,
                    );
                    tokio::select! {
                        () = work => {}
                        order = self.orders.recv() => match order {
                            Some(Order::Decide { step: s, decision }) if s == step => return decision,
                            None => return quit(),
                            Some(o @ Order::Assess { .. }) => next = Some(o),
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
