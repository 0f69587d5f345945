//! The screen, rendered from `&State` alone (as television renders): no IO,
//! no clock. Only visible rows are built, so a page of thousands of elements
//! costs what one screenful costs.
//!
//! This module lays the frame out and draws the header and the bottom lines;
//! the panes are drawn by `page` (screenshot, elements), `candidates` and
//! `detail`, and whatever covers them by `overlay`.

mod candidates;
mod detail;
mod overlay;
mod page;

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Modifier;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};

use self::candidates::candidates;
use self::detail::detail;
use self::overlay::{confirm_pick, confirm_quit, editor_box, help};
use self::page::{elements, screenshot};
use super::highlight::Highlighter;
use super::theme::Theme;
use crate::app::layout::{self};
use crate::app::{Command, Overlay, Phase, State};
use crate::planner::gate::Autonomy;

/// What a frame needs besides the state.
pub struct ViewContext<'a> {
    pub theme: &'a Theme,
    pub highlighter: &'a Highlighter,
    /// The terminal shows the screenshot as an image (see `graphics`): the
    /// view leaves its pane blank for it.
    pub images: bool,
}

const SPINNER: [&str; 10] = ["⠋", "⠙", "⠹", "⠸", "⠼", "⠴", "⠦", "⠧", "⠇", "⠏"];

pub fn render(frame: &mut Frame, state: &State, look: &ViewContext) {
    let areas = layout::areas(state);
    header(frame, state, look, areas.header);
    if let Some(shot) = areas.screenshot {
        screenshot(frame, state, look, shot);
    }
    elements(frame, state, look, areas.elements);
    candidates(frame, state, look, &areas);
    detail(frame, state, look, areas.detail);
    message(frame, state, look, areas.message);
    status(frame, state, look, areas.status);
    hints(frame, state, look, areas.hints);
    match &state.ui.overlay {
        Some(Overlay::Help) => help(frame, state, look),
        Some(Overlay::Editor(editor)) => editor_box(frame, state, look, editor, &areas),
        Some(Overlay::ConfirmQuit) => confirm_quit(frame, look),
        Some(Overlay::ConfirmPick(confirm)) => confirm_pick(frame, look, confirm),
        None => {}
    }
}

fn pane_block<'a>(title: Line<'a>, focused: bool, look: &ViewContext) -> Block<'a> {
    Block::bordered()
        .border_style(look.theme.border(focused))
        .title(title)
}

fn header(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    let t = look.theme;
    let mut lines = vec![Line::from(vec![
        Span::styled("Task ", t.dim()),
        Span::styled(state.task.clone(), t.accent()),
    ])];
    match &state.observation {
        Some(obs) => {
            lines.push(Line::from(vec![
                Span::styled("Page ", t.dim()),
                Span::styled(obs.url.clone(), t.text().add_modifier(Modifier::UNDERLINED)),
                Span::styled("  ", t.text()),
                Span::styled(obs.title.clone(), t.text().add_modifier(Modifier::BOLD)),
            ]));
            let mut tabs = vec![Span::styled("Tabs ", t.dim())];
            for tab in &obs.tabs {
                let style = if tab.active { t.selected() } else { t.dim() };
                tabs.push(Span::styled(
                    format!("[{}] {}", tab.index, tab.title),
                    style,
                ));
                tabs.push(Span::raw(" "));
            }
            lines.push(Line::from(tabs));
        }
        None => lines.push(Line::styled("Page (starting the browser)", t.dim())),
    }
    frame.render_widget(Paragraph::new(lines), area);
}

fn message(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    if let Some(m) = state.messages.last() {
        frame.render_widget(Paragraph::new(m.as_str()).style(look.theme.warn()), area);
    }
}

fn phase_text(state: &State) -> String {
    match state.phase {
        Phase::Starting => "starting".into(),
        Phase::Planning if state.candidates.is_empty() => "proposing".into(),
        Phase::Planning => {
            let live = state.candidates.iter().filter(|c| !c.refined_out);
            let (done, total) = live.fold((0, 0), |(d, t), c| {
                (
                    d + c.done_trajectories(),
                    t + state.expected_trajectories(c),
                )
            });
            format!("simulating {done}/{total}")
        }
        Phase::Asking => "waiting for you".into(),
        Phase::Expanding => "expanding depth".into(),
        Phase::Resimulating => "resimulating".into(),
        Phase::Checking => "reading what your pick triggers".into(),
        Phase::Executing => "executing".into(),
        Phase::Ended => "ended".into(),
    }
}

fn status(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    let t = look.theme;
    let s = &state.config.settings;
    let sep = || Span::styled(" │ ", t.dim());
    let autonomy = match state.autonomy() {
        Autonomy::Manual => "manual",
        Autonomy::Guarded => "guarded",
        Autonomy::Auto => "auto",
    };
    let models = &state.config.models;
    let model_span = if models.any_offline() {
        Span::styled("OFFLINE models", t.bad())
    } else {
        Span::styled(short_model(&models.policy), t.text())
    };
    let spinner = if state.busy() {
        SPINNER[state.ui.tick % SPINNER.len()]
    } else {
        "•"
    };
    let phase_style = if state.phase == Phase::Asking {
        t.warn()
    } else {
        t.text()
    };
    let tot = &state.totals;
    let tokens = tot.input_tokens + tot.output_tokens;
    let mut spans = vec![
        Span::styled(format!(" step {} ", state.step), t.accent()),
        sep(),
        Span::styled(
            format!("{autonomy}{}", if state.paused { " (paused)" } else { "" }),
            if state.paused { t.warn() } else { t.text() },
        ),
        sep(),
        model_span,
        sep(),
        Span::styled(format!("{spinner} {}", phase_text(state)), phase_style),
        sep(),
        Span::styled(
            format!(
                "{} req · {} tok · ${:.3}{}",
                tot.requests,
                compact(tokens),
                tot.cost_usd,
                if tot.unpriced_calls > 0 { "+" } else { "" }
            ),
            t.dim(),
        ),
        // Least needed at a glance: cut first on a narrow terminal.
        sep(),
        Span::styled(
            format!(
                "{} K{} S{} N{} H{}",
                s.planner.as_str(),
                s.candidates,
                s.sims,
                s.samples,
                s.horizon
            ),
            t.dim(),
        ),
    ];
    if let Some(cursor) = state.replay {
        spans[0] = Span::styled(
            format!(" step {}/{} ", cursor.step, cursor.last),
            t.accent(),
        );
    }
    if state.config.read_only {
        spans.insert(0, Span::styled(" REPLAY ", t.selected()));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), area);
}

fn short_model(describe: &str) -> String {
    describe.chars().take(24).collect()
}

fn compact(n: u64) -> String {
    if n >= 1_000_000 {
        format!("{:.1}M", n as f64 / 1e6)
    } else if n >= 1_000 {
        format!("{:.1}k", n as f64 / 1e3)
    } else {
        n.to_string()
    }
}

const HINTS: [(Command, &str); 12] = [
    (Command::Approve, "approve"),
    (Command::Override, "edit"),
    (Command::ExpandSelected, "expand"),
    (Command::ResimulateSelected, "resim"),
    (Command::Skip, "skip"),
    (Command::StopWithAnswer, "stop"),
    (Command::TogglePause, "pause"),
    (Command::EditTask, "task"),
    (Command::Filter, "filter"),
    (Command::ToggleScreenshot, "shot"),
    (Command::Help, "help"),
    (Command::Quit, "quit"),
];

/// A replay cannot act: its hints are about moving through the steps.
const REPLAY_HINTS: [(Command, &str); 9] = [
    (Command::PrevStep, "step before"),
    (Command::NextStep, "step after"),
    (Command::JumpStep, "go to step"),
    (Command::ShowTrajectories, "trajectories"),
    (Command::ShowCalls, "calls"),
    (Command::ShowComparison, "predicted/actual"),
    (Command::ToggleScreenshot, "shot"),
    (Command::Help, "help"),
    (Command::Quit, "quit"),
];

fn hints(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    let t = look.theme;
    let map = &state.config.keymap;
    let mut spans = vec![Span::raw(" ")];
    let hints: &[(Command, &str)] = if state.replay.is_some() {
        &REPLAY_HINTS
    } else {
        &HINTS
    };
    for &(command, label) in hints {
        let Some(first) = map.first_key(command) else {
            continue;
        };
        spans.push(Span::styled(first, t.key()));
        spans.push(Span::styled(format!(" {label}  "), t.dim()));
    }
    frame.render_widget(Paragraph::new(Line::from(spans)), area);
}
