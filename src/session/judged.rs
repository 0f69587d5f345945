//! The judge's readings of a session's steps: gathering what the judge is
//! shown from the journal, and appending its judgements to the journal (the
//! session stays append-only: a session judged twice keeps both).

use std::io::{Read as _, Seek as _, SeekFrom, Write as _};
use std::path::Path;
use std::sync::Arc;

use super::SessionError;
use super::journal::{EVENTS_FILE, Line};
use super::mask::Masker;
use super::reader::{Session, StepView};
use crate::domain::{Action, Executed, Observation};
use crate::judge::{Judge, JudgeNames, StepEvidence, StepJudgement, judge_step};
use crate::llm::Png;
use crate::planner::PlanEvent;
use crate::planner::report::{Comparison, StepReport};

/// The judgements the journal holds, in the order they were appended (only
/// those lines are decoded).
pub fn judgements(session: &Session) -> Vec<StepJudgement> {
    session
        .events_of_kind("judged")
        .into_iter()
        .filter_map(|e| match e {
            PlanEvent::Judged { judgement } => Some(*judgement),
            _ => None,
        })
        .collect()
}

/// Every step's judgements, oldest first.
pub type ByStep = std::collections::BTreeMap<u32, Vec<StepJudgement>>;

pub fn by_step(session: &Session) -> ByStep {
    let mut out = ByStep::new();
    for j in judgements(session) {
        out.entry(j.step).or_default().push(j);
    }
    out
}

/// The judgements of one step, oldest first.
pub fn judgements_of(session: &Session, step: u32) -> Vec<StepJudgement> {
    judgements(session)
        .into_iter()
        .filter(|j| j.step == step)
        .collect()
}

/// Whether the executed action was the candidate the planner valued best
/// (ties count as best); `None` when no candidate had a value or none was
/// the executed action.
pub fn best_valued(report: &StepReport) -> Option<bool> {
    let chosen = report.chosen.as_ref()?;
    let live = || report.candidates.iter().filter(|c| !c.refined_out);
    let best = live()
        .filter_map(|c| c.value)
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))?;
    let own = live().find(|c| &c.action == chosen)?.value?;
    Some(own >= best)
}

/// What one executed step holds for the judge, owned (screenshots read).
#[derive(Debug, Clone)]
pub struct Evidence {
    pub step: u32,
    pub action: Action,
    pub described: String,
    pub before: Observation,
    pub after: Observation,
    pub comparison: Comparison,
    pub before_shot: Option<Png>,
    pub after_shot: Option<Png>,
    pub best_valued: Option<bool>,
}

impl Evidence {
    /// The evidence with `predicted` in place of the recorded predictions.
    pub fn view<'a>(&'a self, predicted: &'a [String]) -> StepEvidence<'a> {
        StepEvidence {
            step: self.step,
            action: &self.action,
            described: self.described.clone(),
            before: &self.before,
            after: &self.after,
            predicted,
            actual: &self.comparison.actual,
            before_shot: self.before_shot.clone(),
            after_shot: self.after_shot.clone(),
            best_valued: self.best_valued,
        }
    }
}

/// The evidence of a step that executed an action and observed the page
/// after it; `None` for any other step.
pub fn evidence(session: &Session, view: &StepView<'_>) -> Option<Evidence> {
    let report = view.report()?;
    if !report.executed {
        return None;
    }
    let action = report.chosen.clone()?;
    let comparison = report.comparison.clone().or(view.comparison().cloned())?;
    let before = view.observation()?.clone();
    let (after, after_path) = view.after()?;
    let read = |p: Option<&Path>| {
        p.and_then(|p| session.read_shot(p).ok())
            .map(|b| Png(Arc::new(b)))
    };
    let described = Executed {
        action: action.clone(),
        target: report.target.clone(),
    }
    .to_string();
    Some(Evidence {
        step: view.step,
        action,
        described,
        before_shot: read(view.shot()),
        after_shot: read(after_path),
        before,
        after: after.clone(),
        comparison,
        best_valued: best_valued(report),
    })
}

/// Judges every executed step's recorded predictions; `on_step` sees each
/// judgement as it comes. Steps with no prediction (a person's own action)
/// are left out.
pub async fn judge_session(
    session: &Session,
    judge: &dyn Judge,
    judge_name: &str,
    mut on_step: impl FnMut(&StepJudgement),
) -> Vec<StepJudgement> {
    let names = JudgeNames {
        judge: judge_name.to_string(),
        world_model: session.meta.models.world_model.clone(),
        resimulated: false,
    };
    let mut out = Vec::new();
    for view in session.steps() {
        let Some(ev) = evidence(session, &view) else {
            continue;
        };
        if ev.comparison.predicted.iter().all(|p| p.trim().is_empty()) {
            continue;
        }
        let j = judge_step(judge, &names, &ev.view(&ev.comparison.predicted)).await;
        on_step(&j);
        out.push(j);
    }
    out
}

/// Appends events to a session's journal after its run, numbered after its
/// last event. A journal whose last line was cut short is refused: a line
/// written after it would leave a corrupt line inside the journal.
pub struct Appender {
    file: std::fs::File,
    path: std::path::PathBuf,
    n: u64,
    t_ms: u64,
    /// The run's last step: what an appended event about the whole run
    /// (a verdict) is stamped with.
    last_step: u32,
    masker: Masker,
}

impl Appender {
    pub fn open(session: &Session, masker: Masker) -> Result<Appender, SessionError> {
        let path = session.dir.join(EVENTS_FILE);
        if let Some(t) = &session.truncated {
            return Err(SessionError::Corrupt {
                path,
                reason: format!("{t}; nothing can be appended after it"),
            });
        }
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .append(true)
            .open(&path)
            .map_err(SessionError::io("open", &path))?;
        let len = file
            .metadata()
            .map_err(SessionError::io("read", &path))?
            .len();
        if len > 0 {
            let mut last = [0u8];
            file.seek(SeekFrom::Start(len - 1))
                .and_then(|_| file.read_exact(&mut last))
                .map_err(SessionError::io("read", &path))?;
            if last[0] != b'\n' {
                return Err(SessionError::Corrupt {
                    path,
                    reason: "its last line has no end; nothing can be appended after it".into(),
                });
            }
        }
        let (n, t_ms) = session.heads().last().map_or((0, 0), |h| (h.n, h.t_ms));
        Ok(Appender {
            file,
            path,
            n,
            t_ms,
            last_step: session.last_step(),
            masker,
        })
    }

    /// Appends one event in one write; returns its number. Its time is the
    /// last event's: it happened after the run, which has no clock for it.
    pub fn append(&mut self, event: &PlanEvent) -> Result<u64, SessionError> {
        let mut value = serde_json::to_value(event)?;
        self.masker.scrub_value(&mut value);
        // A judgement belongs to the step it judges; anything else appended
        // is about the run, which ended in its last step.
        let step = match event {
            PlanEvent::Judged { judgement } => judgement.step,
            _ => self.last_step,
        };
        let line = Line {
            n: self.n + 1,
            t_ms: self.t_ms,
            step: Some(step),
            shot: None,
            som_shot: None,
            event: value,
        };
        let mut text = serde_json::to_string(&line)?;
        text.push('\n');
        self.file
            .write_all(text.as_bytes())
            .map_err(SessionError::io("append to", &self.path))?;
        self.n += 1;
        Ok(self.n)
    }
}

/// `replay --resimulate --judge`: every executed step's action predicted
/// again by `roles`' world model (the first imagined step, `sims` times, as
/// the run compared it), and both the recorded and the new predictions
/// judged by `roles`' judge against what really happened. `on_step` sees
/// each pair (recorded, re-simulated) as it comes.
pub async fn resimulate_and_judge(
    session: &Session,
    roles: &crate::planner::Roles,
    sims: u32,
    mut on_step: impl FnMut(&StepJudgement, &StepJudgement),
) -> Vec<StepJudgement> {
    use crate::planner::decide::Decision;
    let recorded_names = JudgeNames {
        judge: roles.describe.judge.clone(),
        world_model: session.meta.models.world_model.clone(),
        resimulated: false,
    };
    let new_names = JudgeNames {
        judge: roles.describe.judge.clone(),
        world_model: roles.describe.world_model.clone(),
        resimulated: true,
    };
    let mut task = session.meta.task.clone();
    let mut out = Vec::new();
    for view in session.steps() {
        let skip_task = match view.decision() {
            Some(Decision::Skip { task: Some(t), .. }) => Some(t.clone()),
            _ => None,
        };
        if let Some(ev) = evidence(session, &view) {
            let ctx = crate::planner::StepContext {
                task: task.clone(),
                observation: Arc::new(ev.before.clone()),
                screenshot: ev.before_shot.clone(),
                history: view.history(),
                // A session does not record the task's images.
                task_images: Arc::default(),
            };
            let (predicted, error) = match roles
                .world_model
                .predict(&ctx, &[], &ev.action, sims.max(1))
                .await
            {
                Ok((p, _)) => (p, None),
                Err(e) => (Vec::new(), Some(e.to_string())),
            };
            let recorded = judge_step(
                roles.judge.as_ref(),
                &recorded_names,
                &ev.view(&ev.comparison.predicted),
            )
            .await;
            let mut again =
                judge_step(roles.judge.as_ref(), &new_names, &ev.view(&predicted)).await;
            // The planner's values were the recorded world model's: whether
            // it chose well says nothing about the new one.
            again.best_valued = None;
            if let Some(e) = error {
                again.predictions.push(crate::judge::PredictionVerdict {
                    trajectories: Vec::new(),
                    prediction: String::new(),
                    claims: Vec::new(),
                    missed: Vec::new(),
                    changes: 0,
                    error: Some(format!("the world model: {e}")),
                });
            }
            on_step(&recorded, &again);
            out.push(recorded);
            out.push(again);
        }
        if let Some(t) = skip_task {
            task = t;
        }
    }
    out
}

/// The judged labels of a step's recorded predictions, as an intrinsic
/// state carries them: the latest judgement of the run's own world model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JudgedOutcome {
    pub judge: String,
    pub lexical: bool,
    pub supported: usize,
    pub contradicted: usize,
    pub unverifiable: usize,
    /// Real changes no prediction mentioned, of those shown to the judge.
    pub missed: usize,
    pub changes: usize,
    pub claims: Vec<crate::judge::Claim>,
}

impl JudgedOutcome {
    /// The judge checked something and found nothing false.
    pub fn verified(&self) -> bool {
        self.supported > 0 && self.contradicted == 0
    }
}

pub fn outcome(session: &Session, step: u32) -> Option<JudgedOutcome> {
    use crate::judge::Label;
    let j = judgements_of(session, step)
        .into_iter()
        .rev()
        .find(|j| !j.resimulated && j.judged())?;
    let judged = j.predictions.iter().filter(|p| p.error.is_none());
    Some(JudgedOutcome {
        judge: j.judge.clone(),
        lexical: j.lexical,
        supported: j.count(Label::Supported),
        contradicted: j.count(Label::Contradicted),
        unverifiable: j.count(Label::Unverifiable),
        missed: judged.clone().map(|p| p.missed.len()).sum(),
        changes: judged.clone().map(|p| p.changes).sum(),
        claims: judged.flat_map(|p| p.claims.iter().cloned()).collect(),
    })
}
