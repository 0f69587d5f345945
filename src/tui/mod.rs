//! The inspector's terminal side (ARCHITECTURE.md, Code map): the runtime that takes the
//! terminal and feeds `app::update` (`runtime`), the live run and the replay
//! that plug into it, the views, theme and highlighting. The agent runs in
//! its own task and talks to the runtime through channels only, so no model
//! or browser call ever blocks a frame.

pub mod graphics;
pub mod highlight;
pub mod judged;
pub mod replay;
pub(crate) mod runtime;
pub mod terminal;
pub mod theme;
pub mod tree;
pub mod view;

#[cfg(test)]
mod tests;

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::mpsc::{self, UnboundedReceiver, UnboundedSender};
use tokio::task::JoinHandle;

use crate::app::{self, Effect, Msg, State};
use crate::browser::Browser;
use crate::planner::Roles;
use crate::planner::decide::Decision;
use crate::planner::remote_decider::{DeciderReport, Instruction, RemoteDecider};
use crate::planner::report::RunSummary;
use crate::planner::run::{RunConfig, run_with};
use crate::planner::{Emitter, PlanEvent, RunReport, StepEvent};
use crate::session::mask::Masker;
use theme::Theme;

/// Everything an inspected run needs, composed by the command line.
pub struct Inspect {
    pub browser: Arc<dyn Browser>,
    pub roles: Roles,
    pub run: RunConfig,
    pub app: app::Config,
    pub theme: Theme,
    /// Where every plan event goes as well (the session's recorder), in the
    /// order the inspector receives them.
    pub record: Option<UnboundedSender<StepEvent>>,
    /// What the inspector shows passes this first (the journal's masker).
    pub masker: Masker,
}

/// Runs the agent under the inspector until the person quits. Returns the
/// run's summary when the run got to one.
pub async fn inspect(setup: Inspect) -> std::io::Result<Option<RunSummary>> {
    let Inspect {
        browser,
        roles,
        run,
        app: config,
        theme,
        record,
        masker,
    } = setup;
    // One stream for the run's events and its decider's questions, so a
    // question comes after the events of the plan it asks about.
    let (report_tx, reports) = mpsc::unbounded_channel::<RunReport>();
    let (instruction_tx, instructions) = mpsc::unbounded_channel::<Instruction>();
    let agent = {
        let browser = browser.clone();
        let mut decider = RemoteDecider::new(instructions, browser.clone());
        Box::pin(async move {
            run_with(
                browser.as_ref(),
                &roles,
                &run,
                &mut decider,
                Emitter::reporting(report_tx),
                |_| {},
            )
            .await
        })
    };
    let mut live = Live {
        unstarted: Some(agent),
        agent: None,
        reports,
        reports_open: true,
        instructions: Some(instruction_tx),
        tagger: Tagger {
            record,
            masker,
            originals: std::collections::HashMap::new(),
        },
        summary: None,
        halted: false,
    };
    let shown = runtime::run(&theme, State::new(config), &mut live).await;
    if let Err(e) = browser.close().await {
        tracing::warn!("closing the browser: {e}");
    }
    shown.map(|()| live.summary)
}

/// The agent's task, before the terminal is taken.
type Agent = Pin<Box<dyn Future<Output = RunSummary> + Send>>;

/// A live run plugged into the runtime: the run's stream in, the decider's
/// instructions out.
struct Live {
    unstarted: Option<Agent>,
    agent: Option<JoinHandle<RunSummary>>,
    reports: UnboundedReceiver<RunReport>,
    reports_open: bool,
    /// Dropped on leaving, which tells a decider still waiting to halt.
    instructions: Option<UnboundedSender<Instruction>>,
    tagger: Tagger,
    summary: Option<RunSummary>,
    /// A person halted the run: it gets a moment to finish its record.
    halted: bool,
}

impl Live {
    /// A report of the run as the state machine takes it: events recorded
    /// and masked, questions masked.
    fn msg(&mut self, report: RunReport) -> Msg {
        match report {
            RunReport::Event(event) => {
                if let PlanEvent::RunEnded { summary } = &event.event {
                    self.summary = Some(summary.clone());
                }
                self.tagger.tag(event)
            }
            RunReport::Decider { step, report } => question(&self.tagger.masker, step, report),
        }
    }
}

impl runtime::Driver for Live {
    fn start(&mut self) {
        if let Some(agent) = self.unstarted.take() {
            self.agent = Some(tokio::spawn(agent));
        }
    }

    async fn next(&mut self) -> Option<Msg> {
        loop {
            tokio::select! {
                // Everything the run sent comes before the news that it ended.
                biased;
                report = self.reports.recv(), if self.reports_open => match report {
                    Some(report) => return Some(self.msg(report)),
                    None => self.reports_open = false,
                },
                joined = async {
                    match self.agent.as_mut() {
                        Some(handle) => handle.await,
                        // Not polled: the branch runs only while there is an agent.
                        None => std::future::pending().await,
                    }
                }, if self.agent.is_some() => {
                    self.agent = None;
                    match joined {
                        Ok(summary) => {
                            self.summary.get_or_insert(summary);
                        }
                        Err(e) => return Some(Msg::AgentStopped { error: Some(e.to_string()) }),
                    }
                }
                else => return None,
            }
        }
    }

    fn ready(&mut self) -> Option<Msg> {
        let report = self.reports.try_recv().ok()?;
        Some(self.msg(report))
    }

    fn carry_out(&mut self, _state: &mut State, effect: Effect) {
        match effect {
            Effect::Decider(instruction) => {
                if let Instruction::Decide {
                    decision: Decision::Halt { .. },
                    ..
                } = &instruction
                {
                    self.halted = true;
                }
                let instruction = self.tagger.unmask_instruction(instruction);
                if let Some(tx) = &self.instructions {
                    let _ = tx.send(instruction);
                }
            }
            // Only a replay steps through recorded steps.
            Effect::ShowStep { .. } => {}
            Effect::Quit => {}
        }
    }

    /// A run that was halted gets a moment to finish its record; anything
    /// still planning is cancelled by aborting its task, which drops the
    /// planning future and every model call in it.
    async fn leave(&mut self) {
        self.instructions.take();
        if let Some(handle) = self.agent.take() {
            let grace = if self.halted { 3000 } else { 0 };
            let abort = handle.abort_handle();
            match tokio::time::timeout(Duration::from_millis(grace), handle).await {
                Ok(Ok(summary)) => {
                    self.summary.get_or_insert(summary);
                }
                Ok(Err(_)) => {}
                Err(_) => abort.abort(),
            }
        }
        // What the run sent while it finished still belongs in its record.
        while let Ok(report) = self.reports.try_recv() {
            self.msg(report);
        }
    }
}

/// Passes each event on to the record and, masked, to the state with the
/// step its emitter stamped.
struct Tagger {
    record: Option<UnboundedSender<StepEvent>>,
    masker: Masker,
    /// The latest proposal's candidates by (step, index), each as shown
    /// (masked) and as proposed: a person approving `type [5] [********]`
    /// means the password, not the stars. Keyed by index, not by the shown
    /// text, as two passwords mask to the same text.
    originals: std::collections::HashMap<(u32, usize), Original>,
}

/// A candidate action as the person saw it and as it was proposed.
#[derive(Debug)]
struct Original {
    shown: crate::domain::Action,
    real: crate::domain::Action,
}

impl Tagger {
    fn tag(&mut self, stamped: StepEvent) -> Msg {
        let step = stamped.step;
        if let Some(record) = &self.record
            && record.send(stamped.clone()).is_err()
        {
            // The recorder stopped (it logged why); the run goes on.
            self.record = None;
        }
        let event = stamped.event;
        let shown = self.masker.mask_event(&event);
        if let (
            PlanEvent::Proposed { candidates, .. },
            PlanEvent::Proposed {
                candidates: masked, ..
            },
        ) = (&event, &shown)
        {
            // A new proposal's indices name other candidates.
            self.originals.clear();
            for (i, (real, masked)) in candidates.iter().zip(masked).enumerate() {
                if real.action != masked.action {
                    self.originals.insert(
                        (step, i),
                        Original {
                            shown: masked.action.clone(),
                            real: real.action.clone(),
                        },
                    );
                }
            }
        }
        Msg::Plan { step, event: shown }
    }

    /// A person's decision with a masked candidate action put back as it was
    /// proposed: the pick of `candidate` of step `step`'s proposal.
    fn unmask(&self, step: u32, candidate: Option<usize>, decision: Decision) -> Decision {
        match decision {
            Decision::Execute {
                action,
                decided_by,
                reason,
            } => Decision::Execute {
                action: self.unmask_action(step, candidate, action),
                decided_by,
                reason,
            },
            other => other,
        }
    }

    /// Candidate `candidate`'s action as it was proposed, when the person
    /// saw it masked and `action` is what they saw; anything else (an edit)
    /// is taken as written.
    fn unmask_action(
        &self,
        step: u32,
        candidate: Option<usize>,
        action: crate::domain::Action,
    ) -> crate::domain::Action {
        match candidate.and_then(|i| self.originals.get(&(step, i))) {
            Some(o) if o.shown == action => o.real.clone(),
            _ => action,
        }
    }

    /// An instruction for the decider with a pick put back as it was
    /// proposed (see [`Tagger::unmask`]).
    fn unmask_instruction(&self, instruction: Instruction) -> Instruction {
        match instruction {
            Instruction::Decide {
                step,
                decision,
                candidate,
            } => Instruction::Decide {
                step,
                decision: self.unmask(step, candidate, decision),
                candidate,
            },
            Instruction::Assess {
                step,
                ticket,
                action,
                candidate,
            } => Instruction::Assess {
                step,
                ticket,
                action: self.unmask_action(step, candidate, action),
                candidate,
            },
            other => other,
        }
    }
}

/// What the decider says, as the state machine takes it, with the
/// candidates' effects and the gate's words masked as the events of its
/// step are; the candidates' real actions stay with the decider, which
/// executes a pick by its index.
fn question(masker: &Masker, step: u32, report: DeciderReport) -> Msg {
    let proposal = |p: Option<crate::planner::decide::Recommendation>| {
        p.map(|p| masker.mask(&p).unwrap_or_else(|| redacted_proposal(p)))
    };
    match report {
        DeciderReport::Asked { proposed, effects } => Msg::Asked {
            step,
            proposed: proposal(proposed),
            // Effects name fields and addresses, which may hold secrets too.
            effects: masker
                .mask(&effects)
                .unwrap_or_else(|| effects.iter().map(|_| redacted_effects()).collect()),
        },
        DeciderReport::Assessed { ticket, effects } => Msg::Assessed {
            step,
            ticket,
            effects: masker.mask(&*effects).unwrap_or_else(redacted_effects),
        },
        DeciderReport::WorkDone { proposed } => Msg::WorkDone {
            step,
            proposed: proposal(proposed),
        },
    }
}

/// What is shown of a proposal that could not be masked: which candidate
/// and who chose it, but none of the gate's words, which may quote a field.
fn redacted_proposal(
    p: crate::planner::decide::Recommendation,
) -> crate::planner::decide::Recommendation {
    use crate::planner::gate::GateVerdict;
    let verdict = match p.verdict {
        GateVerdict::Execute => GateVerdict::Execute,
        GateVerdict::Ask { .. } => GateVerdict::Ask {
            reasons: vec![UNMASKABLE.into()],
        },
        GateVerdict::Refuse { .. } => GateVerdict::Refuse {
            reason: UNMASKABLE.into(),
        },
    };
    crate::planner::decide::Recommendation { verdict, ..p }
}

/// What is shown of effects that could not be masked: that they are not
/// known, which the inspector reads as a reason to ask, as for a browser
/// that could not tell.
fn redacted_effects() -> crate::domain::effects::ActionEffects {
    crate::domain::effects::ActionEffects::unreadable(UNMASKABLE)
}

const UNMASKABLE: &str = "not shown: it could not be masked";
