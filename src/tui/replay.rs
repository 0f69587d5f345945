//! The inspector over a recorded session: read-only, stepping
//! forward and back or jumping to a step, showing everything the live view
//! showed at the end of that step. No browser, no model: the runtime's
//! driver here only rebuilds the state for the step asked for.

use super::runtime::{self, Driver};
use super::theme::Theme;
use crate::app::replay::ReplayIndex;
use crate::app::{self, Effect, Msg, State};
use crate::domain::Screenshot;

/// Reads a step's screenshot from the session (None: it has none).
pub type ShotLoader = Box<dyn Fn(u32) -> Option<Screenshot> + Send>;

pub struct Replay {
    pub book: ReplayIndex,
    pub app: app::Config,
    pub theme: Theme,
    pub shots: ShotLoader,
    /// The same for the Set-of-Mark screenshots, where the run had them.
    pub marked: ShotLoader,
    /// The step to open on (default: the first).
    pub start: Option<u32>,
}

/// Shows the session until the person quits.
pub async fn replay(setup: Replay) -> std::io::Result<()> {
    let Replay {
        book,
        app: config,
        theme,
        shots,
        marked,
        start,
    } = setup;
    let mut recorded = Recorded {
        book,
        config,
        shots,
        marked,
    };
    let first = recorded.book.nearest(start.unwrap_or(1));
    let state = recorded.state_at(first, None);
    runtime::run(&theme, state, &mut recorded).await
}

/// A recorded session plugged into the runtime: nothing arrives but keys,
/// and the one effect is showing another step.
struct Recorded {
    book: ReplayIndex,
    config: app::Config,
    shots: ShotLoader,
    marked: ShotLoader,
}

impl Recorded {
    /// The state at the end of `step`, keeping the view of `shown`.
    fn state_at(&mut self, step: u32, shown: Option<&State>) -> State {
        let mut state = self
            .book
            .state_at(self.config.clone(), step, (self.shots)(step), shown);
        state.put_marked((self.marked)(step));
        state
    }
}

impl Driver for Recorded {
    async fn next(&mut self) -> Option<Msg> {
        None
    }

    fn ready(&mut self) -> Option<Msg> {
        None
    }

    fn carry_out(&mut self, state: &mut State, effect: Effect) {
        match effect {
            Effect::ShowStep { step } => *state = self.state_at(step, Some(state)),
            // Read-only: the state machine asks for nothing else here.
            other => tracing::debug!(?other, "replay ignores an effect"),
        }
    }
}
