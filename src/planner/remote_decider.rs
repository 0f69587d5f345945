//! The decider that asks someone else: it reports each question on the
//! run's own stream ([`RunReport`](super::event::RunReport)), after the events
//! of the plan it asks about, and takes [`Instruction`]s from a channel.
//! While it waits it deepens the plan when told (expand depth, resimulate)
//! and reads what a pick would trigger on the page, so the other side can
//! judge the pick as the gate will; a decision that arrives meanwhile
//! cancels the deeper work. It knows nothing of who answers: the inspector
//! feeds it, and so could anything that speaks these two types.

use std::sync::Arc;

use async_trait::async_trait;
use tokio::sync::mpsc::UnboundedReceiver;

use super::decide::{
    Decider, Decision, DecisionPoint, HaltStatus, Recommendation, recommend, unvalued,
};
use super::event::Emitter;
use super::resample::resimulate;
use super::step::expand_depth;
use crate::browser::Browser;
use crate::domain::{Action, ActionEffects};

/// What the decider says to the side that decides; each goes on the run's
/// stream stamped with the step it is about.
#[derive(Debug, Clone, PartialEq)]
pub enum DeciderReport {
    /// What does the step execute? With the planner's proposal after the
    /// gate and what each candidate's action triggers (index-aligned with
    /// the step's candidates).
    Asked {
        proposed: Option<Recommendation>,
        effects: Vec<ActionEffects>,
    },
    /// What the action of [`Instruction::Assess`] holding `ticket` triggers.
    Assessed {
        ticket: u32,
        effects: Box<ActionEffects>,
    },
    /// The deeper work asked for is over (done or cancelled): the planner's
    /// proposal after it. The question stays open.
    WorkDone { proposed: Option<Recommendation> },
}

/// What the side that decides tells the decider. Each names the step it is
/// about, so an answer to a question no longer asked is ignored.
#[derive(Debug, Clone, PartialEq)]
pub enum Instruction {
    /// The answer: what step `step` executes.
    Decide {
        step: u32,
        decision: Decision,
        /// The candidate of the proposal an execution is, when a person
        /// picked one (`None` for an edit or anything else): a side that
        /// showed the candidates masked puts the proposed action back by it.
        candidate: Option<usize>,
    },
    /// Grow every open trajectory (or candidate `only`'s) one step deeper.
    Expand { step: u32, only: Option<usize> },
    /// Ask the reward model for `samples` more samples per trajectory (or of
    /// candidate `only`'s).
    Resimulate {
        step: u32,
        only: Option<usize>,
        samples: u32,
    },
    /// Read what `action` triggers on the page; answered as
    /// [`DeciderReport::Assessed`] with `ticket`.
    Assess {
        step: u32,
        ticket: u32,
        action: Action,
        /// The candidate `action` is, as in [`Instruction::Decide`].
        candidate: Option<usize>,
    },
}

impl Instruction {
    pub fn step(&self) -> u32 {
        match self {
            Instruction::Decide { step, .. }
            | Instruction::Expand { step, .. }
            | Instruction::Resimulate { step, .. }
            | Instruction::Assess { step, .. } => *step,
        }
    }
}

pub struct RemoteDecider {
    instructions: UnboundedReceiver<Instruction>,
    /// The run's browser, asked only while the run loop waits for a
    /// decision (it does nothing with the page meanwhile).
    browser: Arc<dyn Browser>,
}

impl RemoteDecider {
    /// A decider told what to do by `instructions`. Its questions go where
    /// the run's events go, so the run must report to a stream that takes
    /// them ([`Emitter::reporting`]); with any other emitter nobody hears
    /// the question and the decider halts the run at once.
    pub fn new(
        instructions: UnboundedReceiver<Instruction>,
        browser: Arc<dyn Browser>,
    ) -> RemoteDecider {
        RemoteDecider {
            instructions,
            browser,
        }
    }

    /// Reports what `action` triggers; a browser that cannot say leaves its
    /// reason, which the gate counts against the action.
    async fn assess(&self, events: &Emitter, ticket: u32, action: &Action) -> bool {
        let effects = match self.browser.effects(action).await {
            Ok(e) => e,
            Err(e) => {
                tracing::warn!("reading what a person's `{action}` triggers: {e}");
                ActionEffects::unreadable(e.to_string())
            }
        };
        events.report(DeciderReport::Assessed {
            ticket,
            effects: Box::new(effects),
        })
    }

    /// Waits for an instruction while `work` runs. The work finishing gives
    /// `None`; an instruction that arrives first cancels it (drops it) and is
    /// returned, except an assessment, which is kept for after.
    async fn meanwhile(
        &mut self,
        step: u32,
        work: impl Future<Output = ()>,
        next: &mut Option<Instruction>,
    ) -> Option<Waited> {
        tokio::select! {
            () = work => None,
            instruction = self.instructions.recv() => match instruction {
                Some(Instruction::Decide { step: s, decision, .. }) if s == step => {
                    Some(Waited::Decided(decision))
                }
                None => Some(Waited::Gone),
                // A pick while working: the work is dropped and the pick's
                // effects read next.
                Some(i @ Instruction::Assess { .. }) => {
                    *next = Some(i);
                    None
                }
                // Anything else while working: the work is dropped.
                Some(_) => None,
            },
        }
    }
}

/// How waiting beside deeper work ended, when it ends the question.
enum Waited {
    Decided(Decision),
    Gone,
}

fn quit() -> Decision {
    Decision::Halt {
        status: HaltStatus::Quit,
        reason: "the side that decides went away".into(),
    }
}

#[async_trait]
impl Decider for RemoteDecider {
    async fn decide(&mut self, point: DecisionPoint<'_>) -> Decision {
        let step = point.step;
        let asked = DeciderReport::Asked {
            proposed: point.proposed.clone(),
            effects: point.effects.to_vec(),
        };
        if !point.events.report(asked) {
            return quit();
        }
        // An instruction that arrived while deeper work ran, to carry out next.
        let mut next: Option<Instruction> = None;
        loop {
            let instruction = match next.take() {
                Some(i) => i,
                None => match self.instructions.recv().await {
                    Some(i) => i,
                    None => return quit(),
                },
            };
            if instruction.step() != step {
                // An answer to an earlier question: the person moved on.
                continue;
            }
            let waited = match instruction {
                Instruction::Decide { decision, .. } => return decision,
                Instruction::Assess { ticket, action, .. } => {
                    if !self.assess(point.events, ticket, &action).await {
                        return quit();
                    }
                    continue;
                }
                Instruction::Expand { only, .. } => {
                    let work = expand_depth(
                        point.roles,
                        point.settings,
                        point.ctx,
                        point.plan,
                        only,
                        point.events.clone(),
                    );
                    self.meanwhile(step, work, &mut next).await
                }
                Instruction::Resimulate { only, samples, .. } => {
                    let work = resimulate(
                        point.roles,
                        point.ctx,
                        point.plan,
                        only,
                        samples,
                        point.settings.unreadable_rewards,
                        point.events.clone(),
                    );
                    self.meanwhile(step, work, &mut next).await
                }
            };
            match waited {
                Some(Waited::Decided(decision)) => return decision,
                Some(Waited::Gone) => return quit(),
                None => {}
            }
            // Deeper work may have given the candidates values they lacked.
            let proposed = recommend(
                &point.plan.candidates,
                point.plan.chosen,
                &point.ctx.observation,
                point.effects,
                unvalued(&point.plan.candidates, point.settings),
                point.rules,
            );
            if !point.events.report(DeciderReport::WorkDone { proposed }) {
                return quit();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::browser::{BrowserError, Execution, ObserveOptions, ObserveTiming};
    use crate::domain::{Candidate, DecidedBy, ElementId, Observation};
    use crate::planner::event::RunReport;
    use crate::planner::gate::{Autonomy, GateRules, GateVerdict};
    use crate::planner::roles::StepContext;
    use crate::planner::step::{Settings, StepPlan};
    use tokio::sync::mpsc::{self, UnboundedReceiver};

    /// A page whose every action submits a form, as the browser reads it.
    struct Submitting;

    #[async_trait]
    impl Browser for Submitting {
        async fn observe(
            &self,
            _: ObserveOptions,
        ) -> Result<(Observation, ObserveTiming), BrowserError> {
            Ok((Observation::default(), ObserveTiming::default()))
        }
        async fn execute(&self, _: &Action) -> Result<Execution, BrowserError> {
            unreachable!("a decider never acts")
        }
        async fn effects(&self, _: &Action) -> Result<ActionEffects, BrowserError> {
            Ok(ActionEffects {
                submits: true,
                ..ActionEffects::default()
            })
        }
        async fn version(&self) -> Result<String, BrowserError> {
            Ok("test".into())
        }
        async fn close(&self) -> Result<(), BrowserError> {
            Ok(())
        }
    }

    fn click(id: u32) -> Action {
        Action::Click { id: ElementId(id) }
    }

    /// What the decider reported next, with the step it was stamped with.
    async fn heard(reports: &mut UnboundedReceiver<RunReport>) -> (u32, DeciderReport) {
        match reports.recv().await {
            Some(RunReport::Decider { step, report }) => (step, report),
            other => panic!("expected the decider's report, got {other:?}"),
        }
    }

    /// Asks the decider about step 4 of a one-candidate plan, with the
    /// stamped emitter the run loop would pass; `person` plays the other side.
    async fn decide_with<F: Future<Output = ()>>(
        decider: &mut RemoteDecider,
        reports: mpsc::UnboundedSender<RunReport>,
        person: F,
    ) -> Decision {
        let roles = crate::planner::offline::roles().expect("offline roles");
        let ctx = StepContext {
            task: "open the cart".into(),
            observation: Arc::default(),
            screenshot: None,
            history: Vec::new(),
            task_images: Arc::default(),
        };
        let mut plan = StepPlan {
            candidates: vec![Candidate {
                action: click(2),
                count: 1,
                prior: 1.0,
                first_seen: 0,
                refined_out: false,
                trajectories: Vec::new(),
                direct_samples: Vec::new(),
            }],
            chosen: Some((0, DecidedBy::Only)),
            ..StepPlan::default()
        };
        let settings = Settings::default();
        let policy = GateRules::for_start(Autonomy::Manual, "http://127.0.0.1:1/", &[]);
        let effects = [ActionEffects::default()];
        let events = Emitter::reporting(reports).at(4);
        let point = DecisionPoint {
            step: 4,
            ctx: &ctx,
            plan: &mut plan,
            proposed: Some(Recommendation {
                index: 0,
                decided_by: DecidedBy::Only,
                verdict: GateVerdict::Execute,
            }),
            roles: &roles,
            settings: &settings,
            rules: &policy,
            effects: &effects,
            events: &events,
        };
        let (decision, ()) = tokio::join!(decider.decide(point), person);
        decision
    }

    #[tokio::test]
    async fn the_decider_asks_on_the_runs_stream_reads_a_pick_and_takes_its_steps_answer() {
        let (reports_tx, mut reports) = mpsc::unbounded_channel();
        let (tell, instructions) = mpsc::unbounded_channel();
        let mut decider = RemoteDecider::new(instructions, Arc::new(Submitting));
        let answer = Decision::Execute {
            action: click(3),
            decided_by: DecidedBy::Human,
            reason: "a person edited the action".into(),
        };
        let person = async {
            let (step, asked) = heard(&mut reports).await;
            assert_eq!(step, 4, "stamped with the step it asks about");
            let DeciderReport::Asked { proposed, effects } = asked else {
                panic!("a question first: {asked:?}")
            };
            assert_eq!(proposed.map(|p| p.index), Some(0));
            assert_eq!(effects, [ActionEffects::default()]);
            tell.send(Instruction::Assess {
                step: 4,
                ticket: 7,
                action: click(3),
                candidate: None,
            })
            .unwrap();
            let (_, assessed) = heard(&mut reports).await;
            assert_eq!(
                assessed,
                DeciderReport::Assessed {
                    ticket: 7,
                    effects: Box::new(ActionEffects {
                        submits: true,
                        ..ActionEffects::default()
                    })
                }
            );
            // An answer to an earlier question is not this step's.
            let stale = Decision::Skip {
                reason: "late".into(),
                task: None,
            };
            for (step, decision) in [(3, stale), (4, answer.clone())] {
                tell.send(Instruction::Decide {
                    step,
                    decision,
                    candidate: None,
                })
                .unwrap();
            }
        };
        let decision = decide_with(&mut decider, reports_tx, person).await;
        assert_eq!(decision, answer);
    }

    #[tokio::test]
    async fn the_decider_halts_when_the_side_that_decides_goes_away() {
        let (reports_tx, mut reports) = mpsc::unbounded_channel();
        let (tell, instructions) = mpsc::unbounded_channel();
        let mut decider = RemoteDecider::new(instructions, Arc::new(Submitting));
        let person = async {
            heard(&mut reports).await;
            drop(tell);
        };
        let decision = decide_with(&mut decider, reports_tx, person).await;
        assert!(
            matches!(
                decision,
                Decision::Halt {
                    status: HaltStatus::Quit,
                    ..
                }
            ),
            "{decision:?}"
        );
    }
}
