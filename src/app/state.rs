//! The inspector's state, built only by applying [`PlanEvent`]s and the
//! person's input: a recorded session replays into the same state.

use std::sync::Arc;

use ratatui_textarea::TextArea;

use super::keymap::Keymap;
use super::pick::{self, Judgement, Pick};
use super::picture::{self, Picture};
use crate::domain::{
    ActionEffects, Candidate, DecidedBy, Observation, Screenshot, Trajectory, TrajectoryState,
};
use crate::planner::decide::Recommendation;
use crate::planner::gate::{Autonomy, GateRules};
use crate::planner::report::{Comparison, LlmTotals, RunSummary};
use crate::planner::{CallRecord, PlanEvent, RoleDescriptions, Settings, StepEvent};

/// What does not change during a run.
#[derive(Debug, Clone)]
pub struct Config {
    pub task: String,
    pub gate: GateRules,
    pub settings: Settings,
    pub models: RoleDescriptions,
    pub keymap: Keymap,
    /// A recorded session: everything can be looked at, nothing decided.
    pub read_only: bool,
}

/// Where the agent is in its loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Before the first observation (browser start, first page load).
    Starting,
    Planning,
    /// The decider waits for the person.
    Asking,
    /// The decider deepens the plan at the person's request.
    Expanding,
    Resimulating,
    /// The browser tells what a person's pick triggers before it is judged.
    Checking,
    /// Executing the decision, then observing the next page.
    Executing,
    Ended,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pane {
    Elements,
    Candidates,
    Detail,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DetailTab {
    Trajectories,
    Calls,
    Comparison,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EditPurpose {
    /// Override: the action to execute instead.
    Action,
    /// The answer of a `stop`.
    Answer,
    Task,
    Filter,
    /// Replay: the step to show.
    JumpStep,
}

#[derive(Debug, Clone)]
pub struct Editor {
    pub purpose: EditPurpose,
    pub text: TextArea<'static>,
    /// Why the last submission was not accepted, shown in place.
    pub error: Option<String>,
}

impl Editor {
    pub fn new(purpose: EditPurpose, initial: &str) -> Editor {
        let mut text = TextArea::new(vec![initial.to_string()]);
        text.move_cursor(ratatui_textarea::CursorMove::End);
        Editor {
            purpose,
            text,
            error: None,
        }
    }

    pub fn value(&self) -> String {
        self.text.lines().join(" ")
    }
}

#[derive(Debug, Clone)]
pub enum Overlay {
    Help,
    Editor(Box<Editor>),
    /// Quitting while calls run: asked once.
    ConfirmQuit,
    /// A person's risky pick waits for their yes.
    ConfirmPick(Box<ConfirmPick>),
}

/// A pick the gate would let through only with a person's explicit yes.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfirmPick {
    pub pick: Pick,
    pub reasons: Vec<String>,
}

/// The decider's open question.
#[derive(Debug, Clone, PartialEq)]
pub struct Asking {
    pub step: u32,
    pub proposed: Option<Recommendation>,
    /// What each candidate's action triggers, as the browser said when the
    /// question was asked (index-aligned with `State::candidates`; empty when
    /// the decider could not tell).
    pub effects: Vec<ActionEffects>,
    /// A pick waiting for the browser to say what it triggers, with the
    /// ticket its answer carries.
    pub checking: Option<(u32, Pick)>,
}

/// What the person looks at: selection, scrolling, panes.
#[derive(Debug, Clone)]
pub struct Ui {
    pub width: u16,
    pub height: u16,
    pub focus: Pane,
    /// Index into `State::candidates` (not the sorted order).
    pub selected: usize,
    /// First element row shown, into `filtered`.
    pub element_scroll: usize,
    pub filter: String,
    /// Indices of the elements the filter lets through.
    pub filtered: Vec<usize>,
    pub detail: DetailTab,
    pub detail_scroll: u16,
    /// Index into `State::calls`.
    pub call: usize,
    pub screenshot: bool,
    /// The pane shows the Set-of-Mark screenshot (boxes and ids drawn).
    pub marks: bool,
    /// The comparison shows the judge's reason under each judged claim.
    pub reasons: bool,
    pub overlay: Option<Overlay>,
    /// The spinner frame: advanced by ticks while calls run, so a frame
    /// never depends on the clock.
    pub tick: usize,
}

#[derive(Debug, Clone)]
pub struct State {
    pub config: Config,
    pub step: u32,
    pub task: String,
    pub paused: bool,
    pub phase: Phase,
    pub observation: Option<Arc<Observation>>,
    pub picture: Option<Arc<Picture>>,
    pub candidates: Vec<Candidate>,
    /// What the gate makes of each candidate, by candidate index: by labels
    /// while the step is planned, by what it triggers once the question
    /// brings the browser's account of its effects.
    pub judgements: Vec<Judgement>,
    /// The last ticket handed to a pick whose effects were asked for.
    pub tickets: u32,
    pub proposal_samples: usize,
    pub unreadable: usize,
    pub chosen: Option<(usize, DecidedBy)>,
    pub asking: Option<Asking>,
    /// A question about a step whose proposal the state does not show yet,
    /// held until it does (`app::update` asks it then).
    pub pending: Option<Asking>,
    /// The model calls of the current step, in completion order.
    pub calls: Vec<CallRecord>,
    /// Every call of the run so far.
    pub totals: LlmTotals,
    /// Predicted versus actual of the last executed action, with its step.
    pub comparison: Option<(u32, Comparison)>,
    /// The judge's readings of that comparison's step, oldest first (a
    /// session judged twice has two).
    pub judged: Vec<crate::judge::StepJudgement>,
    /// One line per finished step.
    pub history: Vec<String>,
    /// Notices and errors, newest last.
    pub messages: Vec<String>,
    pub summary: Option<RunSummary>,
    /// In a replay: which recorded step is shown, of how many.
    pub replay: Option<ReplayCursor>,
    pub ui: Ui,
}

/// The replayed step and the last one the session has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplayCursor {
    pub step: u32,
    pub last: u32,
}

const MAX_MESSAGES: usize = 50;

impl State {
    pub fn new(config: Config) -> State {
        State {
            task: config.task.clone(),
            config,
            step: 0,
            paused: false,
            phase: Phase::Starting,
            observation: None,
            picture: None,
            candidates: Vec::new(),
            judgements: Vec::new(),
            tickets: 0,
            proposal_samples: 0,
            unreadable: 0,
            chosen: None,
            asking: None,
            pending: None,
            calls: Vec::new(),
            totals: LlmTotals::default(),
            comparison: None,
            judged: Vec::new(),
            history: Vec::new(),
            messages: Vec::new(),
            summary: None,
            replay: None,
            ui: Ui {
                width: 80,
                height: 24,
                focus: Pane::Candidates,
                selected: 0,
                element_scroll: 0,
                filter: String::new(),
                filtered: Vec::new(),
                detail: DetailTab::Trajectories,
                detail_scroll: 0,
                reasons: false,
                call: 0,
                screenshot: false,
                marks: false,
                overlay: None,
                tick: 0,
            },
        }
    }

    /// A recorded run, replayed into the state it ended in (read-only).
    pub fn from_events(mut config: Config, events: impl IntoIterator<Item = StepEvent>) -> State {
        config.read_only = true;
        let mut state = State::new(config);
        for e in events {
            state.apply(e.step, e.event);
        }
        state
    }

    pub fn notice(&mut self, text: impl Into<String>) {
        self.messages.push(text.into());
        if self.messages.len() > MAX_MESSAGES {
            self.messages.remove(0);
        }
    }

    /// Whether model or browser calls are running (the spinner turns).
    pub fn busy(&self) -> bool {
        // A replay shows a recorded phase; nothing of it runs.
        !self.config.read_only
            && matches!(
                self.phase,
                Phase::Starting
                    | Phase::Planning
                    | Phase::Expanding
                    | Phase::Resimulating
                    | Phase::Checking
                    | Phase::Executing
            )
    }

    pub fn autonomy(&self) -> Autonomy {
        self.config.gate.autonomy
    }

    /// Candidate indices, best first, in the planner's own order
    /// (`domain::plan::rank`): live ones by value (unscored last), then count,
    /// then proposal order; refined-out ones at the end.
    pub fn order(&self) -> Vec<usize> {
        crate::domain::plan::rank(&self.candidates)
    }

    pub fn selected(&self) -> Option<&Candidate> {
        self.candidates.get(self.ui.selected)
    }

    /// How many trajectories a candidate will have when simulation is done.
    pub fn expected_trajectories(&self, c: &Candidate) -> usize {
        c.trajectories.len().max(self.config.settings.sims as usize)
    }

    pub fn refilter(&mut self) {
        let needle = self.ui.filter.to_lowercase();
        self.ui.filtered = match &self.observation {
            Some(obs) => obs
                .elements
                .iter()
                .enumerate()
                .filter(|(_, e)| {
                    needle.is_empty()
                        || e.name.to_lowercase().contains(&needle)
                        || e.role.to_lowercase().contains(&needle)
                        || e.id.is_some_and(|id| id.to_string() == needle)
                })
                .map(|(i, _)| i)
                .collect(),
            None => Vec::new(),
        };
        self.ui.element_scroll = 0;
    }

    /// Applies one event of the run, stamped with the step it belongs to.
    /// Results of an older step are dropped: they arrive when the person
    /// moved on while calls were still answering.
    pub fn apply(&mut self, step: u32, event: PlanEvent) {
        let stale = step < self.step;
        // A step planned again on the same page (its proposals could not be
        // read) gets no new page: its first planning event starts it, or its
        // question would wait for a page that never comes.
        if step > self.step && starts_a_step(&event) {
            self.begin_step(step);
        }
        match event {
            // Stamped with the step it compares (it arrives after the next
            // step's page).
            PlanEvent::Compared { comparison } => {
                self.judged.retain(|j| j.step == step);
                self.comparison = Some((step, comparison));
            }
            PlanEvent::Judged { judgement } => self.judged.push(*judgement),
            PlanEvent::StepEnded { report } => {
                let chosen = report
                    .chosen
                    .as_ref()
                    .map(ToString::to_string)
                    .unwrap_or_else(|| "nothing".into());
                let how = if report.executed {
                    "executed"
                } else {
                    "not executed"
                };
                let mut line = format!("step {}: {chosen} ({how})", report.step);
                if let Some(e) = &report.error {
                    line.push_str(&format!(": {e}"));
                }
                self.history.push(line);
            }
            PlanEvent::RunEnded { summary } => {
                self.phase = Phase::Ended;
                self.asking = None;
                let mut line = format!("run ended: {:?}", summary.status).to_lowercase();
                if let Some(a) = &summary.answer {
                    line.push_str(&format!(", answer: {a}"));
                }
                if let Some(e) = &summary.error {
                    line.push_str(&format!(", {e}"));
                }
                self.notice(line);
                self.summary = Some(summary);
            }
            PlanEvent::Call { call } => {
                self.totals.add_calls(std::slice::from_ref(&call));
                if !stale {
                    self.calls.push(call);
                }
            }
            _ if stale => {}
            PlanEvent::Observed { step, observation } => self.observed(step, observation),
            PlanEvent::Proposed {
                candidates,
                samples,
                unreadable,
            } => {
                self.candidates = candidates;
                self.judge_candidates(&[]);
                self.proposal_samples = samples;
                self.unreadable = unreadable;
                self.ui.selected = self.order().first().copied().unwrap_or(0);
                self.follow_selection();
            }
            PlanEvent::Refined { kept, .. } => {
                for (i, c) in self.candidates.iter_mut().enumerate() {
                    c.refined_out = !kept.contains(&i);
                }
            }
            PlanEvent::Imagined {
                candidate,
                trajectory,
                step,
            } => {
                if let Some(t) = self.trajectory(candidate, trajectory) {
                    t.steps.push(step);
                    t.state = TrajectoryState::Simulating;
                }
            }
            PlanEvent::Scored {
                candidate,
                trajectory,
                samples,
            } => match trajectory {
                Some(t) => {
                    if let Some(t) = self.trajectory(candidate, t) {
                        t.samples = samples;
                        t.state = TrajectoryState::Scored;
                    }
                }
                None => {
                    if let Some(c) = self.candidates.get_mut(candidate) {
                        c.direct_samples = samples;
                    }
                }
            },
            PlanEvent::Failed {
                candidate,
                trajectory,
                error,
                ..
            } => {
                let sims = self.config.settings.sims.max(1) as usize;
                let failed = |t: &mut Trajectory| {
                    t.state = TrajectoryState::Failed;
                    t.error = Some(error.clone());
                };
                match trajectory {
                    Some(t) => {
                        if let Some(t) = self.trajectory(candidate, t) {
                            failed(t);
                        }
                    }
                    None => {
                        if let Some(c) = self.candidates.get_mut(candidate) {
                            while c.trajectories.len() < sims {
                                c.trajectories.push(Trajectory::new());
                            }
                            c.trajectories.iter_mut().for_each(failed);
                        }
                        self.notice(format!("candidate {candidate} failed: {error}"));
                    }
                }
            }
            PlanEvent::Chosen {
                chosen, decided_by, ..
            } => {
                self.chosen = Some((chosen, decided_by));
                self.settle();
            }
            PlanEvent::Error { stage, message } => self.notice(format!("{stage}: {message}")),
            PlanEvent::Decision { decision, .. } => {
                use crate::planner::decide::Decision;
                self.asking = None;
                self.ui.overlay = None;
                let line = match &decision {
                    Decision::Execute {
                        action, decided_by, ..
                    } => {
                        self.phase = Phase::Executing;
                        format!("decided: {action} (by {decided_by:?})").to_lowercase()
                    }
                    Decision::Skip { reason, task } => {
                        self.phase = Phase::Executing;
                        if let Some(t) = task {
                            self.task.clone_from(t);
                        }
                        format!("skipped: {reason}")
                    }
                    Decision::Halt { reason, .. } => format!("halted: {reason}"),
                };
                self.notice(line);
            }
            PlanEvent::Executed { action, error } => {
                if let Some(e) = error {
                    self.notice(format!("{action} failed: {e}"));
                }
            }
            // A tree search's record has a view of its own (app::tree).
            PlanEvent::Tree { .. } => {}
            PlanEvent::Verdict { .. } => {}
        }
    }

    /// A round of planning is over: a trajectory whose extension stopped
    /// early (or was cancelled) keeps the score it had.
    pub fn settle(&mut self) {
        for c in &mut self.candidates {
            for t in &mut c.trajectories {
                if matches!(
                    t.state,
                    TrajectoryState::Simulating | TrajectoryState::Scoring
                ) && !t.samples.is_empty()
                {
                    t.state = TrajectoryState::Scored;
                }
            }
        }
    }

    fn trajectory(&mut self, candidate: usize, t: usize) -> Option<&mut Trajectory> {
        let c = self.candidates.get_mut(candidate)?;
        while c.trajectories.len() <= t {
            c.trajectories.push(Trajectory::new());
        }
        c.trajectories.get_mut(t)
    }

    /// `v`: hidden, then the plain screenshot, then the Set-of-Mark one (when
    /// the step has one), then hidden again.
    pub fn cycle_screenshot(&mut self) {
        let has_marks = self
            .observation
            .as_ref()
            .is_some_and(|o| o.som_screenshot.is_some());
        (self.ui.screenshot, self.ui.marks) = match (self.ui.screenshot, self.ui.marks) {
            (false, _) => (true, false),
            (true, false) if has_marks => (true, true),
            (true, _) => (false, false),
        };
        self.refresh_picture();
    }

    /// The screenshot the pane shows: the marked one when asked for and
    /// recorded, else the plain one.
    pub fn shown_screenshot(&self) -> Option<&Screenshot> {
        let o = self.observation.as_ref()?;
        let marked = o.som_screenshot.as_ref().filter(|_| self.ui.marks);
        marked.or(o.screenshot.as_ref())
    }

    /// Whether the pane shows the Set-of-Mark screenshot right now.
    pub fn shows_marks(&self) -> bool {
        self.ui.marks
            && self
                .observation
                .as_ref()
                .is_some_and(|o| o.som_screenshot.is_some())
    }

    /// Replay: the step's Set-of-Mark screenshot, read from the session
    /// (the journal keeps it beside the plain one).
    pub fn put_marked(&mut self, shot: Option<Screenshot>) {
        if let (Some(shot), Some(obs)) = (shot, self.observation.as_mut()) {
            Arc::make_mut(obs).som_screenshot = Some(shot);
            self.refresh_picture();
        }
    }

    fn refresh_picture(&mut self) {
        self.picture = self
            .shown_screenshot()
            .and_then(|s| picture::decode(&s.png))
            .map(Arc::new);
    }

    fn observed(&mut self, step: u32, observation: Box<Observation>) {
        self.begin_step(step);
        self.observation = Some(Arc::from(observation));
        self.refresh_picture();
        self.refilter();
    }

    /// Step `step` begins: what the last step planned goes.
    fn begin_step(&mut self, step: u32) {
        self.step = step;
        self.phase = Phase::Planning;
        // A risky pick waiting for a yes belonged to the step that is gone.
        if matches!(self.ui.overlay, Some(Overlay::ConfirmPick(_))) {
            self.ui.overlay = None;
        }
        self.candidates.clear();
        self.judgements.clear();
        self.chosen = None;
        self.asking = None;
        self.calls.clear();
        self.proposal_samples = 0;
        self.unreadable = 0;
        self.ui.selected = 0;
        self.ui.call = 0;
        self.ui.detail_scroll = 0;
        self.refilter();
    }

    /// Judges every candidate with what its action triggers (`effects`,
    /// index-aligned; a candidate without one is judged by its labels).
    pub fn judge_candidates(&mut self, effects: &[ActionEffects]) {
        self.judgements = match &self.observation {
            Some(obs) => self
                .candidates
                .iter()
                .enumerate()
                .map(|(i, c)| pick::judge(&c.action, obs, effects.get(i), &self.config.gate))
                .collect(),
            None => vec![Judgement::Clear; self.candidates.len()],
        };
    }

    /// Scrolls the element list to the element the selected candidate acts on.
    pub fn follow_selection(&mut self) {
        let Some(target) = self.selected().and_then(|c| c.action.element()) else {
            return;
        };
        let Some(obs) = &self.observation else {
            return;
        };
        let Some(row) = self
            .ui
            .filtered
            .iter()
            .position(|&i| obs.elements[i].id == Some(target))
        else {
            return;
        };
        let visible = super::layout::areas(self).elements.height.saturating_sub(2) as usize;
        if row < self.ui.element_scroll || row >= self.ui.element_scroll + visible.max(1) {
            self.ui.element_scroll = row.saturating_sub(visible / 2);
        }
    }
}

/// Whether `event`, stamped with a step the state has not reached, is that
/// step's own planning (rather than a page, which starts it by itself, or
/// an earlier step's comparison, report or judgement arriving late).
fn starts_a_step(event: &PlanEvent) -> bool {
    matches!(
        event,
        PlanEvent::Call { .. }
            | PlanEvent::Proposed { .. }
            | PlanEvent::Refined { .. }
            | PlanEvent::Imagined { .. }
            | PlanEvent::Scored { .. }
            | PlanEvent::Failed { .. }
            | PlanEvent::Chosen { .. }
            | PlanEvent::Error { .. }
    )
}
