//! The inspector's one runtime, for live runs and replays alike: it takes
//! the terminal and gives it back ([`Console`]), reads input on a thread of
//! its own, draws a frame after each batch of messages, and feeds
//! `app::update`. What differs between a live run and a replay is a
//! [`Driver`]: where messages come from besides the terminal (the run's
//! stream, or nothing) and what the state machine's effects do.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use ratatui::crossterm::event::{self, Event, KeyEventKind, MouseButton, MouseEventKind};
use tokio::sync::mpsc::{self, UnboundedReceiver, UnboundedSender};

use super::graphics;
use super::highlight::Highlighter;
use super::terminal;
use super::theme::Theme;
use super::view::{self, ViewContext};
use crate::app::{self, Effect, MouseKind, Msg, State};

/// One side of the inspector: its sources of messages besides the terminal
/// and what the state machine's effects mean to it.
pub(crate) trait Driver {
    /// Called once the terminal is taken, before the first frame: a live
    /// run starts its agent here, so nothing runs when the terminal could
    /// not be had.
    fn start(&mut self) {}

    /// The next message from the driver's sources; `None` once they will
    /// never send another.
    async fn next(&mut self) -> Option<Msg>;

    /// A message already waiting, if any, without waiting.
    fn ready(&mut self) -> Option<Msg>;

    /// Carries out `effect`; `Effect::Quit` never reaches it (the runtime
    /// leaves).
    fn carry_out(&mut self, state: &mut State, effect: Effect);

    /// The loop is over (quit, or the terminal failed): called before the
    /// terminal is given back, whatever ended the loop.
    async fn leave(&mut self) {}
}

/// Shows `state` and feeds it messages until the person quits; the terminal
/// is given back on every way out.
pub(crate) async fn run(
    theme: &Theme,
    mut state: State,
    driver: &mut impl Driver,
) -> io::Result<()> {
    let highlighter = Highlighter::new(theme.syntax.as_deref());
    let mut screen = Screen::new(theme);
    let look = ViewContext {
        theme,
        highlighter: &highlighter,
        images: screen.draws_images(),
    };
    let mut console = Console::enter()?;
    driver.start();
    let shown = feed(&mut console, &mut screen, &look, &mut state, driver).await;
    driver.leave().await;
    screen.leave();
    console.leave().await;
    shown
}

/// The loop: draw, wait for a message, take what else is waiting, update.
async fn feed(
    console: &mut Console,
    screen: &mut Screen,
    look: &ViewContext<'_>,
    state: &mut State,
    driver: &mut impl Driver,
) -> io::Result<()> {
    let size = console.guard.terminal.size()?;
    app::update(
        state,
        Msg::Resize {
            width: size.width,
            height: size.height,
        },
    );
    let mut tick = tokio::time::interval(Duration::from_millis(120));
    // Ticks only turn the spinner: while nothing runs there are none, and
    // the ones missed meanwhile are not made up for.
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let (mut input_open, mut sources_open) = (true, true);
    loop {
        screen.draw(&mut console.guard, state, look)?;
        let first = tokio::select! {
            msg = console.input.recv(), if input_open => match msg {
                Some(msg) => msg,
                None => {
                    input_open = false;
                    continue;
                }
            },
            msg = driver.next(), if sources_open => match msg {
                Some(msg) => msg,
                None => {
                    sources_open = false;
                    continue;
                }
            },
            _ = tick.tick(), if state.busy() => Msg::Tick,
            // Nothing can ever come any more.
            else => return Ok(()),
        };
        let mut batch = vec![first];
        // What else is waiting goes into the same frame: a burst of events,
        // keys held down.
        while let Some(msg) = driver.ready() {
            batch.push(msg);
        }
        while let Ok(msg) = console.input.try_recv() {
            batch.push(msg);
        }
        for msg in batch {
            for effect in app::update(state, msg) {
                tracing::debug!(?effect, "effect");
                match effect {
                    Effect::Quit => return Ok(()),
                    other => driver.carry_out(state, other),
                }
            }
        }
    }
}

/// The terminal while the inspector has it: raw mode and the alternate
/// screen, restored when dropped ([`terminal::Guard`]), and the input thread,
/// which stops when the console goes.
pub(crate) struct Console {
    pub(crate) guard: terminal::Guard,
    /// Keys, mouse and resizes, in the order the terminal sent them.
    pub(crate) input: UnboundedReceiver<Msg>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Console {
    pub(crate) fn enter() -> io::Result<Console> {
        let guard = terminal::enter()?;
        let (tx, input) = mpsc::unbounded_channel();
        let stop = Arc::new(AtomicBool::new(false));
        let thread = Some(spawn_input(tx, stop.clone()));
        Ok(Console {
            guard,
            input,
            stop,
            thread,
        })
    }

    /// Gives the terminal back and waits for the input thread to end (it
    /// looks at its stop flag between reads).
    pub(crate) async fn leave(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let thread = self.thread.take();
        drop(self);
        if let Some(thread) = thread {
            let _ = tokio::task::spawn_blocking(move || thread.join()).await;
        }
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        // On an early return too: the thread must not read a terminal that
        // was given back.
        self.stop.store(true, Ordering::Relaxed);
    }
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
        look: &ViewContext,
    ) -> io::Result<()> {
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
            .sync(self.protocol, &mut io::stdout(), area, png, redrawn)
    }

    /// No image may stay on the terminal we give back.
    pub(crate) fn leave(&mut self) {
        if let Err(e) = self.layer.clear(self.protocol, &mut io::stdout()) {
            tracing::warn!("removing the screenshot image: {e}");
        }
    }
}

/// Terminal input on a thread of its own (crossterm's reads block).
fn spawn_input(tx: UnboundedSender<Msg>, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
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
