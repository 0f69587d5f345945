//! The typed event stream of a run: everything inside a step as it happens,
//! and the run loop's own events, each stamped with its step by whoever
//! emitted it. The inspector and the session journal consume it; the
//! journal stores it one event per line, with the step.

use serde::{Deserialize, Serialize};
use tokio::sync::mpsc::UnboundedSender;

use super::decide::Decision;
use super::remote_decider::DeciderReport;
use super::report::{Comparison, RunSummary, StepReport};
use super::roles::CallRecord;
use crate::domain::{Action, Candidate, DecidedBy, ImaginedStep, Observation, ScoreSample};

mod cause;

pub use cause::{ErrorStage, FailureCause};

/// What a step reports as it goes; the inspector and the journal consume it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PlanEvent {
    Proposed {
        candidates: Vec<Candidate>,
        samples: usize,
        unreadable: usize,
    },
    Refined {
        kept: Vec<usize>,
        readable: bool,
    },
    /// A trajectory gained an imagined step.
    Imagined {
        candidate: usize,
        trajectory: usize,
        step: ImaginedStep,
    },
    /// A trajectory (or, for rerank, a candidate) got its score samples.
    Scored {
        candidate: usize,
        trajectory: Option<usize>,
        samples: Vec<ScoreSample>,
    },
    /// A candidate's (trajectory `None`) or a trajectory's model call
    /// failed: which call, and its message.
    Failed {
        candidate: usize,
        trajectory: Option<usize>,
        error: String,
        #[serde(default)]
        cause: FailureCause,
    },
    Call {
        call: CallRecord,
    },
    /// The planner chose a candidate by its value (or prior): what it
    /// would execute, before any decider weighs in (that is `Decision`).
    /// Journals have always called it `decided`.
    #[serde(rename = "decided")]
    Chosen {
        chosen: usize,
        action: Action,
        decided_by: DecidedBy,
        value: Option<f64>,
    },
    /// A stage went on without what failed; a notice, not a failed step.
    Error {
        stage: ErrorStage,
        message: String,
    },
    /// The run loop observed the page step `step` plans on. The screenshot is
    /// not serialized: the journal stores it as a file.
    Observed {
        step: u32,
        observation: Box<Observation>,
    },
    /// Who decided what the step executes, and why.
    Decision {
        step: u32,
        decision: Decision,
    },
    /// The run loop executed the decision.
    Executed {
        action: Action,
        error: Option<String>,
    },
    /// The run loop compared the prediction with the page that followed.
    Compared {
        comparison: Comparison,
    },
    /// A step is over: its full record, as `run --no-tui` prints it.
    StepEnded {
        report: Box<StepReport>,
    },
    /// The run is over.
    RunEnded {
        summary: RunSummary,
    },
    /// The judge's reading of a step's predictions against what really
    /// happened, beside the lexical `compared`: appended after the run by
    /// `dreamscope judge` (a session judged twice keeps both), or as the
    /// step ends under `run --judge`.
    Judged {
        judgement: Box<crate::judge::StepJudgement>,
    },
    /// The judge's verdict on the whole run, for suites no evaluator can
    /// check (live sites): appended after the run, with its reasons.
    Verdict {
        verdict: Box<crate::judge::trajectory::TrajectoryVerdict>,
    },
    /// What a tree-search run did: its searches, nodes, replays, commits.
    Tree {
        event: super::tree::TreeEvent,
    },
}

/// An event and the step it belongs to, stamped where it was emitted: the
/// run loop knows which step it is in, so no consumer has to guess from the
/// order of events (ARCHITECTURE.md, The event stream).
///
/// The step of an `Observed` event is the step that plans on that page: the
/// page that followed step k's action is stamped k + 1, like its own
/// `step` field. Everything else a step does (its plan, decision, action,
/// comparison, report) carries that step's number. Events outside any step
/// (the run's end, a tree search's start) carry the step the run was in.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StepEvent {
    pub step: u32,
    pub event: PlanEvent,
}

/// Everything a run tells whoever watches it, in the order it happened: its
/// events and what its decider says to the person deciding (a question, the
/// end of deeper work). One channel carries both, so a question never
/// overtakes the events of the plan it asks about.
#[derive(Debug, Clone)]
pub enum RunReport {
    Event(StepEvent),
    /// Stamped with the step the decider decides, like the step's events.
    Decider {
        step: u32,
        report: DeciderReport,
    },
}

/// Where a run's events go, stamped with the current step. Cloning shares
/// the listener; [`Emitter::at`] gives the same listener at another step.
/// With no listener (`Emitter::none`) every event is dropped.
#[derive(Debug, Clone, Default)]
pub struct Emitter {
    tx: Option<Listener>,
    step: u32,
}

/// Who hears an emitter: a consumer of events alone (the journal, a
/// benchmark), or of the whole [`RunReport`] stream (the inspector).
#[derive(Debug, Clone)]
enum Listener {
    Events(UnboundedSender<StepEvent>),
    Reports(UnboundedSender<RunReport>),
}

impl Emitter {
    /// Events go to `tx`, stamped step 0 until [`Emitter::at`] says otherwise.
    pub fn new(tx: UnboundedSender<StepEvent>) -> Emitter {
        Emitter {
            tx: Some(Listener::Events(tx)),
            step: 0,
        }
    }

    /// Events and the decider's reports go to `tx` as one stream, stamped
    /// step 0 until [`Emitter::at`] says otherwise.
    pub fn reporting(tx: UnboundedSender<RunReport>) -> Emitter {
        Emitter {
            tx: Some(Listener::Reports(tx)),
            step: 0,
        }
    }

    /// Nobody listens.
    pub fn none() -> Emitter {
        Emitter::default()
    }

    /// The same listener, stamping `step`.
    pub fn at(&self, step: u32) -> Emitter {
        Emitter {
            tx: self.tx.clone(),
            step,
        }
    }

    /// Sends `event` stamped with this emitter's step. A listener that went
    /// away does not stop the run: the event is dropped.
    pub fn emit(&self, event: PlanEvent) {
        let event = StepEvent {
            step: self.step,
            event,
        };
        match &self.tx {
            Some(Listener::Events(tx)) => {
                let _ = tx.send(event);
            }
            Some(Listener::Reports(tx)) => {
                let _ = tx.send(RunReport::Event(event));
            }
            None => {}
        }
    }

    /// Sends what the decider says, stamped with this emitter's step, after
    /// every event emitted before it. False when nobody can hear it: no
    /// listener, one that takes events alone, or one that went away; a
    /// decider waiting for an answer then has nobody to wait for.
    pub fn report(&self, report: DeciderReport) -> bool {
        match &self.tx {
            Some(Listener::Reports(tx)) => tx
                .send(RunReport::Decider {
                    step: self.step,
                    report,
                })
                .is_ok(),
            Some(Listener::Events(_)) | None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_emitter_stamps_its_step_and_at_moves_it_on_the_same_listener() {
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
        let first = Emitter::new(tx).at(3);
        let next = first.at(4);
        first.emit(PlanEvent::Refined {
            kept: vec![0],
            readable: true,
        });
        next.emit(PlanEvent::Refined {
            kept: vec![1],
            readable: true,
        });
        let steps: Vec<u32> = std::iter::from_fn(|| rx.try_recv().ok())
            .map(|e| e.step)
            .collect();
        assert_eq!(steps, [3, 4]);
    }

    #[test]
    fn a_reporting_emitter_keeps_the_deciders_reports_among_the_events_in_order() {
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
        let here = Emitter::reporting(tx).at(2);
        here.emit(PlanEvent::Refined {
            kept: vec![0],
            readable: true,
        });
        assert!(here.report(DeciderReport::WorkDone { proposed: None }));
        here.at(3).emit(PlanEvent::Refined {
            kept: vec![1],
            readable: true,
        });
        let order: Vec<String> = std::iter::from_fn(|| rx.try_recv().ok())
            .map(|r| match r {
                RunReport::Event(e) => format!("event {}", e.step),
                RunReport::Decider { step, .. } => format!("decider {step}"),
            })
            .collect();
        assert_eq!(order, ["event 2", "decider 2", "event 3"]);
    }

    #[test]
    fn a_decider_report_is_heard_only_by_a_stream_that_takes_it() {
        let (tx, _rx) = tokio::sync::mpsc::unbounded_channel();
        let events_only = Emitter::new(tx);
        assert!(!events_only.report(DeciderReport::WorkDone { proposed: None }));
        assert!(!Emitter::none().report(DeciderReport::WorkDone { proposed: None }));
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        let gone = Emitter::reporting(tx);
        drop(rx);
        assert!(!gone.report(DeciderReport::WorkDone { proposed: None }));
    }
}
