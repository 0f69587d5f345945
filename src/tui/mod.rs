//! The inspector's terminal side (ARCHITECTURE.md, Code map): terminal setup and restore,
//! the event loop that feeds `app::update` and carries out its effects, the
//! views, theme and highlighting. The agent runs in its own task and talks
//! to this loop through channels only, so no model or browser call ever
//! blocks a frame.

pub mod decider;
pub mod graphics;
pub mod highlight;
pub mod judged;
pub mod replay;
pub mod terminal;
pub mod theme;
pub mod tree;
pub mod view;

#[cfg(test)]
mod tests;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use ratatui::crossterm::event::{self, Event, KeyEventKind, MouseButton, MouseEventKind};
use tokio::sync::mpsc::{self, UnboundedSender};

use crate::app::{self, Effect, MouseKind, Msg, State};
use crate::browser::Browser;
use crate::planner::Roles;
use crate::planner::report::RunSummary;
use crate::planner::run::{RunConfig, run_with};
use crate::planner::{Emitter, PlanEvent, StepEvent};
use crate::session::mask::Masker;
use decider::{Order, PersonDecider};
use highlight::Highlighter;
use theme::Theme;
use view::Look;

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
    let mut tagger = Tagger {
        record,
        masker: masker.clone(),
        originals: std::collections::HashMap::new(),
    };
    let highlighter = Highlighter::new(theme.syntax.as_deref());
    let mut guard = terminal::enter()?;
    let size = guard.terminal.size()?;

    let (ui_tx, mut ui_rx) = mpsc::unbounded_channel::<Msg>();
    let (ev_tx, mut ev_rx) = mpsc::unbounded_channel::<StepEvent>();
    let (order_tx, order_rx) = mpsc::unbounded_channel::<Order>();

    let stop_input = Arc::new(AtomicBool::new(false));
    let input = spawn_input(ui_tx.clone(), stop_input.clone());

    let agent = {
        let browser = browser.clone();
        let mut decider = PersonDecider {
            ui: ui_tx.clone(),
            orders: order_rx,
            browser: browser.clone(),
        };
        tokio::spawn(async move {
            run_with(
                browser.as_ref(),
                &roles,
                &run,
                &mut decider,
                Emitter::new(ev_tx),
                |_| {},
            )
            .await
        })
    };
    let mut agent = Some(agent);

    let mut state = State::new(config);
    app::update(
        &mut state,
        Msg::Resize {
            width: size.width,
            height: size.height,
        },
    );
    let mut screen = Screen::new(&theme);
    let look = Look {
        theme: &theme,
        highlighter: &highlighter,
        images: screen.draws_images(),
    };
    let mut tick = tokio::time::interval(Duration::from_millis(120));
    let mut summary = None;
    let mut halted = false;
    let mut order_tx = Some(order_tx);

    'main: loop {
        screen.draw(&mut guard, &state, &look)?;
        let mut batch: Vec<Msg> = Vec::new();
        tokio::select! {
            Some(event) = ev_rx.recv() => batch.push(tagger.tag(event)),
            Some(msg) = ui_rx.recv() => {
                // The decider asks only after it sent the step's events: take
                // them first, or the question would be about a step the state
                // has not reached, and be dropped as stale.
                if matches!(msg, Msg::Asked { .. } | Msg::WorkDone { .. }) {
                    tagger.drain(&mut ev_rx, &mut batch);
                }
                batch.push(mask_question(&masker, msg));
            }
            _ = tick.tick() => batch.push(Msg::Tick),
            // select! polls this branch only while `agent.is_some()`; the
            // pending arm is never reached and only keeps the types whole.
            joined = async {
                match agent.as_mut() {
                    Some(handle) => handle.await,
                    None => std::future::pending().await,
                }
            }, if agent.is_some() => {
                agent = None;
                if let Err(e) = joined {
                    batch.push(Msg::AgentStopped { error: Some(e.to_string()) });
                }
            }
        }
        // Take what else is waiting, events first: the decider sends its
        // question only after the events of the step, so draining events
        // before each decider message keeps their order.
        tagger.drain(&mut ev_rx, &mut batch);
        while let Ok(msg) = ui_rx.try_recv() {
            if matches!(msg, Msg::Asked { .. } | Msg::WorkDone { .. }) {
                tagger.drain(&mut ev_rx, &mut batch);
            }
            batch.push(mask_question(&masker, msg));
        }
        for msg in batch {
            if let Msg::Plan {
                event: PlanEvent::RunEnded { summary: s },
                ..
            } = &msg
            {
                summary = Some(s.clone());
            }
            for effect in app::update(&mut state, msg) {
                tracing::debug!(?effect, "effect");
                let order = match effect {
                    Effect::Quit => break 'main,
                    Effect::Decide {
                        step,
                        decision,
                        candidate,
                    } => {
                        halted |= matches!(decision, crate::planner::decide::Decision::Halt { .. });
                        Order::Decide {
                            step,
                            decision: tagger.unmask(step, candidate, decision),
                        }
                    }
                    Effect::Expand { step, only } => Order::Expand { step, only },
                    Effect::Assess {
                        step,
                        ticket,
                        action,
                        candidate,
                    } => Order::Assess {
                        step,
                        ticket,
                        action: tagger.unmask_action(step, candidate, action),
                    },
                    // Only a replay steps through recorded steps.
                    Effect::ShowStep { .. } => continue,
                    Effect::Resimulate {
                        step,
                        only,
                        samples,
                    } => Order::Resimulate {
                        step,
                        only,
                        samples,
                    },
                };
                if let Some(tx) = &order_tx {
                    let _ = tx.send(order);
                }
            }
        }
    }

    // Leaving: a run that was halted gets a moment to finish its record;
    // anything still planning is cancelled by aborting its task, which
    // drops the planning future and every model call in it.
    order_tx.take();
    if let Some(handle) = agent.take() {
        let grace = if halted { 3000 } else { 0 };
        let abort = handle.abort_handle();
        match tokio::time::timeout(Duration::from_millis(grace), handle).await {
            Ok(Ok(s)) => summary = summary.or(Some(s)),
            Ok(Err(_)) => {}
            Err(_) => abort.abort(),
        }
    }
    // What the run sent while it finished still belongs in its record.
    tagger.drain(&mut ev_rx, &mut Vec::new());
    stop_input.store(true, Ordering::Relaxed);
    screen.leave();
    drop(guard);
    let _ = tokio::task::spawn_blocking(move || input.join()).await;
    if let Err(e) = browser.close().await {
        tracing::warn!("closing the browser: {e}");
    }
    Ok(summary)
}

/// One frame on the real terminal: ratatui's cells, then the screenshot as
/// an image where the terminal can show one.
pub(crate) struct Screen {
    protocol: graphics::Protocol,
    layer: graphics::ImageLayer,
    size: (u16, u16),
}

impl Screen {
    pub(crate) fn new(theme: &Theme) -> Screen {
        let protocol = if theme.is_plain() {
            // NO_COLOR: no pictures either.
            graphics::Protocol::HalfBlocks
        } else {
            graphics::Protocol::detect(|name| std::env::var(name).ok())
        };
        tracing::info!(?protocol, "screenshot drawing");
        Screen {
            protocol,
            layer: graphics::ImageLayer::default(),
            size: (0, 0),
        }
    }

    pub(crate) fn draws_images(&self) -> bool {
        self.protocol.draws_images()
    }

    pub(crate) fn draw(
        &mut self,
        guard: &mut terminal::Guard,
        state: &State,
        look: &Look,
    ) -> std::io::Result<()> {
        let frame = guard.terminal.draw(|f| view::render(f, state, look))?;
        if !self.protocol.draws_images() {
            return Ok(());
        }
        let size = (frame.area.width, frame.area.height);
        let redrawn = size != self.size;
        self.size = size;
        // An overlay (help, editor) is drawn over the pane: the image, which
        // would cover it, goes away meanwhile.
        let area = match &state.ui.overlay {
            None => app::layout::areas(state).screenshot.map(|r| {
                ratatui::layout::Rect::new(
                    r.x + 1,
                    r.y + 1,
                    r.width.saturating_sub(2),
                    r.height.saturating_sub(2),
                )
            }),
            Some(_) => None,
        };
        let png = state.shown_screenshot().map(|s| s.png.as_slice());
        self.layer
            .sync(self.protocol, &mut std::io::stdout(), area, png, redrawn)
    }

    /// No image may stay on the terminal we give back.
    pub(crate) fn leave(&mut self) {
        if let Err(e) = self.layer.clear(self.protocol, &mut std::io::stdout()) {
            tracing::warn!("removing the screenshot image: {e}");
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
    fn unmask(
        &self,
        step: u32,
        candidate: Option<usize>,
        decision: crate::planner::decide::Decision,
    ) -> crate::planner::decide::Decision {
        use crate::planner::decide::Decision;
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

    /// Tags every event already waiting, in order, onto `batch`.
    fn drain(&mut self, events: &mut mpsc::UnboundedReceiver<StepEvent>, batch: &mut Vec<Msg>) {
        while let Ok(event) = events.try_recv() {
            batch.push(self.tag(event));
        }
    }
}

/// A question from the decider with its candidates masked, as the events
/// of its step are; the candidates' real actions stay with the decider,
/// which executes a pick by its index.
fn mask_question(masker: &Masker, msg: Msg) -> Msg {
    match msg {
        Msg::Asked {
            step,
            proposed,
            effects,
        } => Msg::Asked {
            step,
            proposed: proposed.map(|p| masker.mask(&p).unwrap_or_else(|| redacted_proposal(p))),
            // Effects name fields and addresses, which may hold secrets too.
            effects: masker
                .mask(&effects)
                .unwrap_or_else(|| effects.iter().map(|_| redacted_effects()).collect()),
        },
        Msg::Assessed {
            step,
            ticket,
            effects,
        } => Msg::Assessed {
            step,
            ticket,
            effects: masker.mask(&effects).unwrap_or_else(redacted_effects),
        },
        Msg::WorkDone { step, proposed } => Msg::WorkDone {
            step,
            proposed: proposed.map(|p| masker.mask(&p).unwrap_or_else(|| redacted_proposal(p))),
        },
        other => other,
    }
}

/// What is shown of a proposal that could not be masked: which candidate
/// and who chose it, but none of the gate's words, which may quote a field.
fn redacted_proposal(p: crate::planner::decide::Proposed) -> crate::planner::decide::Proposed {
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
    crate::planner::decide::Proposed { verdict, ..p }
}

/// What is shown of effects that could not be masked: that they are not
/// known, which the inspector reads as a reason to ask, as for a browser
/// that could not tell.
fn redacted_effects() -> crate::domain::effects::ActionEffects {
    crate::domain::effects::ActionEffects::unreadable(UNMASKABLE)
}

const UNMASKABLE: &str = "not shown: it could not be masked";

/// Terminal input on a thread of its own (crossterm's reads block).
pub(crate) fn spawn_input(
    tx: UnboundedSender<Msg>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            match event::poll(Duration::from_millis(50)) {
                Ok(true) => {}
                Ok(false) => continue,
                Err(e) => {
                    tracing::warn!("terminal input: {e}");
                    return;
                }
            }
            let msg = match event::read() {
                Ok(Event::Key(key)) if key.kind != KeyEventKind::Release => {
                    Msg::Key(ratatui_textarea::Input::from(key))
                }
                Ok(Event::Mouse(m)) => {
                    let kind = match m.kind {
                        MouseEventKind::Down(MouseButton::Left) => MouseKind::Click,
                        MouseEventKind::ScrollUp => MouseKind::ScrollUp,
                        MouseEventKind::ScrollDown => MouseKind::ScrollDown,
                        _ => continue,
                    };
                    Msg::Mouse {
                        kind,
                        column: m.column,
                        row: m.row,
                    }
                }
                Ok(Event::Resize(width, height)) => Msg::Resize { width, height },
                Ok(_) => continue,
                Err(e) => {
                    tracing::warn!("terminal input: {e}");
                    return;
                }
            };
            if tx.send(msg).is_err() {
                return;
            }
        }
    })
}
