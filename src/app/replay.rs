//! A recorded run as the inspector steps through it: the journal's events
//! indexed by step, and the state the inspector showed at the end of any
//! one of them. Pure: events come from a [`Journal`] (the session reader
//! decodes them from the file when asked), screenshots from the caller.

use std::ops::Range;

use crate::domain::Screenshot;
use crate::planner::{PlanEvent, StepEvent};

use super::state::{Config, Overlay, ReplayCursor, State};

/// Every this many steps a rebuilt state is kept, so showing a step applies
/// at most this many steps' events (a key press stays quick in a long run).
const CHECKPOINT_EVERY: usize = 32;

/// Kinds whose effect on the inspector's state ends with their step: the
/// next `observed` page clears the candidates, their trajectories, the
/// choice and the page. Showing step N skips them before N's page, which
/// spares decoding most of a long journal. Every other kind (the model
/// calls' totals, the step records, notices, a new task; kinds added later)
/// is applied.
pub const STEP_LOCAL: &[&str] = &[
    "observed", "proposed", "refined", "imagined", "scored", "decided",
];

/// The recorded events, by index in journal order.
pub trait Journal: Send {
    /// How many events there are.
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Each `observed` event's index and page step, in order.
    fn pages(&self) -> Vec<(usize, u32)>;
    /// The events of `range` with their indices and steps; with `carried`,
    /// only those whose kind is not in [`STEP_LOCAL`], and a step's report
    /// may come without its candidates, gate verdict and comparison (no
    /// state that outlives the step reads them). Events that cannot be read
    /// are left out.
    fn events(&self, range: Range<usize>, carried: bool) -> Vec<(usize, StepEvent)>;
}

/// The kind name an event is journaled under.
pub fn kind_of(event: &PlanEvent) -> String {
    serde_json::to_value(event)
        .ok()
        .and_then(|v| v.get("kind")?.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Events in memory (tests, and sessions already decoded).
impl Journal for Vec<StepEvent> {
    fn len(&self) -> usize {
        Vec::len(self)
    }

    fn pages(&self) -> Vec<(usize, u32)> {
        self.iter()
            .enumerate()
            .filter(|(_, e)| matches!(e.event, PlanEvent::Observed { .. }))
            .map(|(i, e)| (i, e.step))
            .collect()
    }

    fn events(&self, range: Range<usize>, carried: bool) -> Vec<(usize, StepEvent)> {
        range
            .filter_map(|i| {
                let e = self.get(i)?;
                (!carried || !STEP_LOCAL.contains(&kind_of(&e.event).as_str()))
                    .then(|| (i, e.clone()))
            })
            .collect()
    }
}

/// One run of events under one step number: from the `observed` page that
/// starts it to the next page of another step.
#[derive(Debug, Clone, Copy)]
struct Run {
    step: u32,
    start: usize,
    end: usize,
}

/// The events of a session and where each step's events are.
pub struct ReplayIndex {
    journal: Box<dyn Journal>,
    /// In journal order, one entry per step number (a skipped step's
    /// replanning is the next number, on a page of its own).
    runs: Vec<Run>,
    pages: Vec<(usize, u32)>,
    /// Where checkpoints are taken: the end of every CHECKPOINT_EVERY-th run.
    checkpoint_ends: Vec<usize>,
    /// States after the first `index` events, applied as a step's prefix
    /// is (step-local kinds skipped): (index, state).
    checkpoints: Vec<(usize, State)>,
}

impl std::fmt::Debug for ReplayIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReplayIndex")
            .field("events", &self.journal.len())
            .field("runs", &self.runs.len())
            .finish_non_exhaustive()
    }
}

impl ReplayIndex {
    pub fn new(journal: impl Journal + 'static) -> ReplayIndex {
        let pages = journal.pages();
        let mut runs: Vec<Run> = Vec::new();
        for &(i, step) in &pages {
            if step == 0 {
                continue;
            }
            match runs.last_mut() {
                Some(r) if r.step == step => {}
                Some(r) => {
                    r.end = i;
                    runs.push(Run {
                        step,
                        start: i,
                        end: i,
                    });
                }
                None => runs.push(Run {
                    step,
                    start: i,
                    end: i,
                }),
            }
        }
        if let Some(r) = runs.last_mut() {
            r.end = journal.len();
        }
        let checkpoint_ends = runs
            .iter()
            .skip(CHECKPOINT_EVERY - 1)
            .step_by(CHECKPOINT_EVERY)
            .map(|r| r.end)
            .collect();
        ReplayIndex {
            journal: Box::new(journal),
            runs,
            pages,
            checkpoint_ends,
            checkpoints: Vec::new(),
        }
    }

    /// The highest step the session has (0: it never observed a page).
    pub fn last(&self) -> u32 {
        self.runs.iter().map(|r| r.step).max().unwrap_or(0)
    }

    /// The recorded step nearest to `step` from below (or the first one).
    pub fn nearest(&self, step: u32) -> u32 {
        self.runs
            .iter()
            .map(|r| r.step)
            .filter(|s| *s <= step)
            .max()
            .or_else(|| self.runs.first().map(|r| r.step))
            .unwrap_or(0)
    }

    /// The state at the end of `step`: every event up to its last one, with
    /// `screenshot` put into that step's latest observation (the journal
    /// keeps screenshots beside it). The view settings of `previous` carry
    /// over, so stepping keeps the panes the person arranged.
    pub fn state_at(
        &mut self,
        config: Config,
        step: u32,
        screenshot: Option<Screenshot>,
        previous: Option<&State>,
    ) -> State {
        let step = self.nearest(step);
        let run = self.runs.iter().find(|r| r.step == step).copied();
        let (start, end) = run.map_or((0, 0), |r| (r.start, r.end));
        // Before the step's first page only what outlives a step matters;
        // start from the latest checkpoint not past that page.
        let (mut state, from) = match self.checkpoints.iter().rev().find(|(i, _)| *i <= start) {
            Some((i, state)) => (state.clone(), *i),
            None => (State::from_events(config, std::iter::empty()), 0),
        };
        let mut at = from;
        for boundary in self
            .checkpoint_ends
            .iter()
            .copied()
            .filter(|b| *b > from && *b <= start)
            .chain(std::iter::once(start))
            .collect::<Vec<_>>()
        {
            self.carry(&mut state, at..boundary);
            at = boundary;
            if self.checkpoint_ends.binary_search(&boundary).is_ok()
                && let Err(k) = self
                    .checkpoints
                    .binary_search_by_key(&boundary, |(i, _)| *i)
            {
                self.checkpoints.insert(k, (boundary, state.clone()));
            }
        }
        let events = self.journal.events(start..end, false);
        let shown = events
            .iter()
            .rposition(|(_, e)| e.step == step && matches!(e.event, PlanEvent::Observed { .. }));
        let mut screenshot = screenshot;
        for (k, (_, mut e)) in events.into_iter().enumerate() {
            if let PlanEvent::Observed { observation, .. } = &mut e.event
                && Some(k) == shown
                && observation.screenshot.is_none()
            {
                observation.screenshot = screenshot.take();
            }
            state.apply(e.step, e.event);
        }
        state.replay = Some(ReplayCursor {
            step,
            last: self.last(),
        });
        if let Some(p) = previous {
            let ui = &mut state.ui;
            ui.width = p.ui.width;
            ui.height = p.ui.height;
            ui.focus = p.ui.focus;
            ui.detail = p.ui.detail;
            ui.screenshot = p.ui.screenshot;
            ui.marks = p.ui.marks;
            if matches!(p.ui.overlay, Some(Overlay::Help)) {
                ui.overlay = Some(Overlay::Help);
            }
            if !p.ui.filter.is_empty() {
                ui.filter.clone_from(&p.ui.filter);
                state.refilter();
            }
        }
        state
    }

    /// Applies the events of `range` that outlive their step. A page would
    /// clear the step's calls; they are cleared at each page here too, so
    /// the prefix holds no more than a step's.
    fn carry(&self, state: &mut State, range: Range<usize>) {
        let mut page = self.pages.partition_point(|(p, _)| *p < range.start);
        for (i, e) in self.journal.events(range, true) {
            while page < self.pages.len() && self.pages[page].0 <= i {
                state.calls.clear();
                page += 1;
            }
            state.apply(e.step, e.event);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::tests::{config, stamped_step_events};
    use crate::planner::gate::Autonomy;

    /// Showing a step from its prefix (step-local kinds skipped, from a
    /// checkpoint or not) gives the state a full replay of every event up
    /// to its end gives.
    #[test]
    fn a_step_shown_from_its_prefix_is_the_state_every_event_gives() {
        let mut events: Vec<StepEvent> = (1..=70).flat_map(stamped_step_events).collect();
        events.push(StepEvent {
            step: 70,
            event: PlanEvent::Error {
                stage: "observe".into(),
                message: "a notice that outlives its step".into(),
            },
        });
        let mut book = ReplayIndex::new(events.clone());
        let ends: Vec<(u32, usize)> = book.runs.iter().map(|r| (r.step, r.end)).collect();
        // In an order that uses checkpoints taken before and after.
        for (step, end) in ends.iter().rev().chain(ends.iter()) {
            let full = State::from_events(config(Autonomy::Manual), events[..*end].to_vec());
            let got = book.state_at(config(Autonomy::Manual), *step, None, None);
            assert_eq!(got.step, full.step, "step {step}");
            assert_eq!(got.history, full.history, "step {step}");
            assert_eq!(got.messages, full.messages, "step {step}");
            assert_eq!(got.totals, full.totals, "step {step}");
            assert_eq!(got.task, full.task, "step {step}");
            assert_eq!(got.candidates, full.candidates, "step {step}");
            assert_eq!(got.chosen, full.chosen, "step {step}");
            assert_eq!(got.phase, full.phase, "step {step}");
            assert_eq!(got.calls.len(), full.calls.len(), "step {step}");
            assert_eq!(got.observation, full.observation, "step {step}");
            assert_eq!(
                format!("{:?}", got.comparison),
                format!("{:?}", full.comparison),
                "step {step}"
            );
        }
        assert!(!book.checkpoints.is_empty());
    }
}
