//! The detail pane's tabs: the selected candidate's trajectories (as a
//! list or a tree), the model calls, and the predicted change against the
//! actual one.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Modifier;
use ratatui::text::{Line, Span, Text};
use ratatui::widgets::{Block, Paragraph, Wrap};

use super::{ViewContext, pane_block};
use crate::app::state::Asking;
use crate::app::{DetailTab, Judgement, Pane, State};
use crate::domain::{Trajectory, TrajectoryState, Verdict};
use crate::planner::gate::GateVerdict;

pub(super) fn detail(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    let t = look.theme;
    let tab = |label: &str, which: DetailTab| {
        let style = if state.ui.detail == which {
            t.selected()
        } else {
            t.dim()
        };
        Span::styled(label.to_string(), style)
    };
    let title = Line::from(vec![
        Span::raw(" "),
        tab("1 Trajectories", DetailTab::Trajectories),
        Span::raw(" "),
        tab(&format!("2 Calls {}", state.calls.len()), DetailTab::Calls),
        Span::raw(" "),
        tab("3 Predicted vs actual", DetailTab::Comparison),
        Span::raw(" "),
    ]);
    let block = pane_block(title, state.ui.focus == Pane::Detail, look);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    match state.ui.detail {
        DetailTab::Trajectories => {
            let text = trajectory_tree(state, look);
            frame.render_widget(
                Paragraph::new(text)
                    .wrap(Wrap { trim: false })
                    .scroll((state.ui.detail_scroll, 0)),
                inner,
            );
        }
        DetailTab::Calls => calls(frame, state, look, inner),
        DetailTab::Comparison => comparison(frame, state, look, inner),
    }
}

/// Equal items once each, with how often they occur, in first-seen order.
fn grouped<T: PartialEq>(items: &[T]) -> Vec<(&T, usize)> {
    let mut out: Vec<(&T, usize)> = Vec::new();
    for item in items {
        match out.iter_mut().find(|(seen, _)| *seen == item) {
            Some((_, n)) => *n += 1,
            None => out.push((item, 1)),
        }
    }
    out
}

fn sample_line(n: usize, s: &crate::domain::ScoreSample, look: &ViewContext) -> Line<'static> {
    let t = look.theme;
    let (verdict, vstyle) = match s.verdict {
        Some(Verdict::Success) => ("success", t.good()),
        Some(Verdict::Failure) => ("failure", t.bad()),
        None => ("unreadable", t.warn()),
    };
    let track = match s.on_track {
        Some(true) => "on track",
        Some(false) => "off track",
        None => "-",
    };
    let reasoning = s.reasoning.split_whitespace().collect::<Vec<_>>().join(" ");
    Line::from(vec![
        Span::styled(format!("│   {n:>2}× "), t.dim()),
        Span::styled(format!("{verdict:<8}"), vstyle),
        Span::styled(format!(" {track:<9} "), t.text()),
        Span::styled(reasoning, t.dim()),
    ])
}

fn trajectory_lines(n: usize, tr: &Trajectory, look: &ViewContext, out: &mut Vec<Line<'static>>) {
    let t = look.theme;
    let score = tr.score();
    let state = match tr.state {
        TrajectoryState::Simulating => "simulating",
        TrajectoryState::Scoring => "scoring",
        TrajectoryState::Scored if score.is_none() => "no readable sample",
        TrajectoryState::Scored => "scored",
        TrajectoryState::Failed => "failed",
    };
    out.push(Line::from(vec![
        Span::styled(format!("trajectory {} ", n + 1), t.accent()),
        Span::styled(
            score.map_or("score -".into(), |s| format!("score {s:.2}")),
            t.value(score),
        ),
        Span::styled(format!("  ({state})"), t.dim()),
    ]));
    if let Some(e) = &tr.error {
        out.push(Line::styled(format!("│ error: {e}"), t.bad()));
    }
    for (k, step) in tr.steps.iter().enumerate() {
        out.push(Line::from(vec![
            Span::styled(format!("├ imagined step {}: ", k + 1), t.dim()),
            Span::styled(step.text(), t.text().add_modifier(Modifier::BOLD)),
        ]));
        if !step.change.is_empty() {
            let change = step.change.split_whitespace().collect::<Vec<_>>().join(" ");
            out.push(Line::styled(format!("│   ↳ {change}"), t.text()));
        }
    }
    if !tr.samples.is_empty() {
        out.push(Line::styled(
            format!(
                "└ {} samples{}",
                tr.samples.len(),
                match (
                    tr.unreadable_samples(),
                    tr.samples.iter().any(|s| s.counts_zero)
                ) {
                    (0, _) => String::new(),
                    (u, true) => format!(", {u} unreadable (counted as 0)"),
                    (u, false) => format!(", {u} unreadable (left out of the mean)"),
                }
            ),
            t.dim(),
        ));
        for (s, n) in grouped(&tr.samples) {
            out.push(sample_line(n, s, look));
        }
    }
}

fn trajectory_tree(state: &State, look: &ViewContext) -> Text<'static> {
    let t = look.theme;
    let Some(c) = state.selected() else {
        return Text::styled("no candidate selected", t.dim());
    };
    let value = c.value();
    let mut out = vec![Line::from(vec![
        Span::styled(c.action.to_string(), t.accent()),
        Span::styled(
            format!(
                "  value {}  prior {:.0}% ({} samples)",
                value.map_or("-".into(), |v| format!("{v:.2}")),
                c.prior * 100.0,
                c.count
            ),
            t.value(value),
        ),
    ])];
    match state.judgements.get(state.ui.selected) {
        Some(Judgement::Risky(risks)) => out.push(Line::styled(
            format!("! risky: {}", risks.join("; ")),
            t.bad(),
        )),
        Some(Judgement::Refused(reason)) => {
            out.push(Line::styled(format!("✗ refused: {reason}"), t.bad()))
        }
        _ => {}
    }
    if let Some(Asking {
        proposed: Some(p), ..
    }) = &state.asking
        && p.index == state.ui.selected
    {
        match &p.verdict {
            GateVerdict::Ask { reasons } => out.push(Line::styled(
                format!("gate asks: {}", reasons.join("; ")),
                t.warn(),
            )),
            GateVerdict::Refuse { reason } => {
                out.push(Line::styled(format!("gate refuses: {reason}"), t.bad()))
            }
            GateVerdict::Execute => {}
        }
    }
    if c.refined_out {
        out.push(Line::styled(
            "refined out: the refiner judged it irrelevant",
            t.dim(),
        ));
    }
    if !c.direct_samples.is_empty() {
        out.push(Line::styled("scored directly (rerank):", t.dim()));
        for (s, n) in grouped(&c.direct_samples) {
            out.push(sample_line(n, s, look));
        }
    }
    for (n, tr) in c.trajectories.iter().enumerate() {
        trajectory_lines(n, tr, look, &mut out);
    }
    if c.trajectories.is_empty() && c.direct_samples.is_empty() && !c.refined_out {
        out.push(Line::styled("no trajectory yet", t.dim()));
    }
    Text::from(out)
}

fn calls(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    let t = look.theme;
    let Some(call) = state.calls.get(state.ui.call) else {
        frame.render_widget(
            Paragraph::new("no model call in this step yet").style(t.dim()),
            area,
        );
        return;
    };
    let mut lines = vec![Line::from(vec![
        Span::styled(
            format!("call {}/{} ", state.ui.call + 1, state.calls.len()),
            t.accent(),
        ),
        Span::styled(
            format!(
                "{} · {} · {}→{} tok · {} · {} ms",
                call.role,
                call.model,
                call.input_tokens,
                call.output_tokens,
                call.cost_usd
                    .map_or("unpriced".into(), |c| format!("${c:.4}")),
                call.latency_ms
            ),
            t.dim(),
        ),
    ])];
    if let Some(error) = &call.error {
        lines.push(Line::styled(
            format!("FAILED after {} requests: {error}", call.requests),
            t.bad(),
        ));
    }
    lines.push(Line::styled("── prompt ──", t.key()));
    lines.extend(look.highlighter.lines(&call.prompt).iter().cloned());
    for (i, r) in call.responses.iter().enumerate() {
        lines.push(Line::styled(format!("── response {} ──", i + 1), t.key()));
        lines.extend(look.highlighter.lines(r).iter().cloned());
    }
    frame.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .scroll((state.ui.detail_scroll, 0)),
        area,
    );
}

/// `text` with each occurrence of a flagged phrase marked.
fn marked(text: &str, flagged: &[String], look: &ViewContext) -> Line<'static> {
    let lower = text.to_lowercase();
    let mut spans = Vec::new();
    let mut at = 0;
    while at < text.len() {
        let next = flagged
            .iter()
            .filter(|f| !f.is_empty())
            .filter_map(|f| {
                lower[at..]
                    .find(&f.to_lowercase())
                    .map(|p| (at + p, f.len()))
            })
            .min();
        match next {
            Some((p, len)) if text.is_char_boundary(p) && text.is_char_boundary(p + len) => {
                spans.push(Span::styled(text[at..p].to_string(), look.theme.text()));
                spans.push(Span::styled(
                    text[p..p + len].to_string(),
                    look.theme.bad().add_modifier(Modifier::UNDERLINED),
                ));
                at = p + len;
            }
            _ => {
                spans.push(Span::styled(text[at..].to_string(), look.theme.text()));
                break;
            }
        }
    }
    Line::from(spans)
}

fn comparison(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    let t = look.theme;
    let Some((step, cmp)) = &state.comparison else {
        frame.render_widget(
            Paragraph::new("nothing executed yet: after an action, its prediction is compared with the page that followed")
                .wrap(Wrap { trim: false })
                .style(t.dim()),
            area,
        );
        return;
    };
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(area);
    let mut predicted = vec![Line::styled(format!("Predicted (step {step})"), t.accent())];
    if cmp.predicted.is_empty() {
        predicted.push(Line::styled("no prediction (a person's action)", t.dim()));
    }
    // The S trajectories often predict the same change: each once, counted.
    for (p, n) in grouped(&cmp.predicted) {
        let text = p.split_whitespace().collect::<Vec<_>>().join(" ");
        let mut line = marked(&text, &cmp.unsupported, look);
        line.spans
            .insert(0, Span::styled(format!("{n}× "), t.dim()));
        predicted.push(line);
    }
    if !cmp.unsupported.is_empty() {
        predicted.push(Line::styled("likely hallucinations:", t.bad()));
        for (u, _) in grouped(&cmp.unsupported) {
            predicted.push(Line::styled(format!("✗ \"{u}\""), t.bad()));
        }
    }
    predicted.extend(crate::tui::judged::lines(
        &state.judged,
        *step,
        state.ui.reasons,
        t,
    ));
    let a = &cmp.actual;
    let mut actual = vec![Line::styled("Actual", t.accent())];
    if let Some((from, to)) = &a.url {
        actual.push(Line::styled(format!("url {from} → {to}"), t.text()));
    }
    if let Some((from, to)) = &a.title {
        actual.push(Line::styled(format!("title {from} → {to}"), t.text()));
    }
    for added in &a.added {
        actual.push(Line::styled(format!("+ {added}"), t.good()));
    }
    for removed in &a.removed {
        actual.push(Line::styled(format!("- {removed}"), t.bad()));
    }
    for (from, to) in &a.changed {
        actual.push(Line::styled(format!("~ {from} → {to}"), t.warn()));
    }
    if a.is_empty() {
        actual.push(Line::styled("no visible change", t.dim()));
    }
    let scroll = (state.ui.detail_scroll, 0);
    frame.render_widget(
        Paragraph::new(predicted)
            .wrap(Wrap { trim: false })
            .scroll(scroll),
        left,
    );
    frame.render_widget(
        Paragraph::new(actual)
            .wrap(Wrap { trim: false })
            .scroll(scroll)
            .block(
                Block::new()
                    .borders(ratatui::widgets::Borders::LEFT)
                    .border_style(t.border(false)),
            ),
        right,
    );
}
