//! A recorded run as the inspector steps through it: the journal's events
//! indexed by step, and the state the inspector showed at the end of any
//! one of them. Pure: screenshots come in from the caller, who reads them.

use crate::domain::Screenshot;
use crate::planner::PlanEvent;

use super::state::{Config, Overlay, ReplayCursor, State};

/// Every this many steps a rebuilt state is kept, so showing a step applies
/// at most this many steps' events (a key press stays quick in a long run).
const CHECKPOINT_EVERY: usize = 32;

/// The events of a session and where each step's events end.
#[derive(Debug, Clone)]
pub struct Book {
    events: Vec<PlanEvent>,
    /// (step, index one past its last event), in journal order, one entry
    /// per step number (a step planned again after a skip keeps its number).
    ends: Vec<(u32, usize)>,
    /// Where checkpoints are taken: the end of every CHECKPOINT_EVERY-th step.
    checkpoint_ends: Vec<usize>,
    /// States after the first `index` events: (index, step tag, state).
    checkpoints: Vec<(usize, u32, State)>,
}

impl Book {
    pub fn new(events: Vec<PlanEvent>) -> Book {
        let mut ends: Vec<(u32, usize)> = Vec::new();
        let mut step = 0;
        for (i, event) in events.iter().enumerate() {
            if let PlanEvent::Observed { step: s, .. } = event {
                step = *s;
            }
            if step == 0 {
                continue;
            }
            match ends.last_mut() {
                Some((s, end)) if *s == step => *end = i + 1,
                _ => ends.push((step, i + 1)),
            }
        }
        let checkpoint_ends = ends
            .iter()
            .skip(CHECKPOINT_EVERY - 1)
            .step_by(CHECKPOINT_EVERY)
            .map(|(_, e)| *e)
            .collect();
        Book {
            events,
            ends,
            checkpoint_ends,
            checkpoints: Vec::new(),
        }
    }

    /// The highest step the session has (0: it never observed a page).
    pub fn last(&self) -> u32 {
        self.ends.iter().map(|(s, _)| *s).max().unwrap_or(0)
    }

    /// The recorded step nearest to `step` from below (or the first one).
    pub fn nearest(&self, step: u32) -> u32 {
        self.ends
            .iter()
            .map(|(s, _)| *s)
            .filter(|s| *s <= step)
            .max()
            .or_else(|| self.ends.first().map(|(s, _)| *s))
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
        let end = self
            .ends
            .iter()
            .find(|(s, _)| *s == step)
            .map_or(0, |(_, e)| *e);
        let shown = self.events[..end]
            .iter()
            .rposition(|e| matches!(e, PlanEvent::Observed { step: s, .. } if *s == step));
        // Start from the latest checkpoint that is not past the shown page
        // (it must still receive its screenshot).
        let limit = shown.unwrap_or(end);
        let (mut state, from, mut tag) = match self
            .checkpoints
            .iter()
            .rev()
            .find(|(index, _, _)| *index <= limit)
        {
            Some((index, tag, state)) => (state.clone(), *index, *tag),
            None => (State::from_events(config, std::iter::empty()), 0, 0),
        };
        let mut screenshot = screenshot;
        for i in from..end {
            let mut event = self.events[i].clone();
            if let PlanEvent::Observed {
                step: s,
                observation,
            } = &mut event
            {
                tag = *s;
                if Some(i) == shown && observation.screenshot.is_none() {
                    observation.screenshot = screenshot.take();
                }
            }
            state.apply(tag, event);
            let done = i + 1;
            if self.checkpoint_ends.binary_search(&done).is_ok()
                && let Err(at) = self
                    .checkpoints
                    .binary_search_by_key(&done, |(index, _, _)| *index)
            {
                self.checkpoints.insert(at, (done, tag, state.clone()));
            }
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
}
