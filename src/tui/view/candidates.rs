//! The candidate list: each candidate's state, value bar and prior, best
//! first in the planner's own order.

use ratatui::Frame;
use ratatui::layout::Constraint;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Cell, Paragraph, Row, Table};

use super::{ViewContext, pane_block};
use crate::app::layout::{self, Areas};
use crate::app::{Judgement, Pane, Phase, State};
use crate::domain::{Candidate, TrajectoryState};

fn candidate_state(state: &State, c: &Candidate) -> (&'static str, Style) {
    let t_ = &c.trajectories;
    if c.refined_out {
        return ("out", Style::new().add_modifier(Modifier::DIM));
    }
    let expected = state.expected_trajectories(c);
    let simulates = matches!(
        state.config.settings.planner,
        crate::planner::PlannerKind::Dreamer | crate::planner::PlannerKind::NoRefine
    );
    if t_.iter().any(|t| {
        matches!(
            t.state,
            TrajectoryState::Simulating | TrajectoryState::Scoring
        )
    }) || (simulates && state.phase == Phase::Planning && c.done_trajectories() < expected)
    {
        return ("sim…", Style::new());
    }
    if !t_.is_empty() && t_.iter().all(|t| t.state == TrajectoryState::Failed) {
        return ("failed", Style::new());
    }
    if c.value().is_some() {
        ("scored", Style::new())
    } else {
        ("-", Style::new())
    }
}

fn bar(value: Option<f64>, width: usize) -> String {
    match value {
        None => "·".repeat(width),
        Some(v) => {
            let eighths = (v.clamp(0.0, 1.0) * (width * 8) as f64).round() as usize;
            let mut s = "█".repeat(eighths / 8);
            const PARTS: [&str; 8] = ["", "▏", "▎", "▍", "▌", "▋", "▊", "▉"];
            if !eighths.is_multiple_of(8) {
                s.push_str(PARTS[eighths % 8]);
            }
            let used = s.chars().count();
            s.push_str(&" ".repeat(width.saturating_sub(used)));
            s
        }
    }
}

pub(super) fn candidates(frame: &mut Frame, state: &State, look: &ViewContext, areas: &Areas) {
    let t = look.theme;
    let area = areas.candidates;
    let live = state.candidates.iter().filter(|c| !c.refined_out).count();
    let title = format!(
        " Candidates {live}/{} · {} samples{} ",
        state.candidates.len(),
        state.proposal_samples,
        if state.unreadable > 0 {
            format!(", {} unreadable", state.unreadable)
        } else {
            String::new()
        }
    );
    let block = pane_block(Line::raw(title), state.ui.focus == Pane::Candidates, look);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    if state.candidates.is_empty() {
        let text = match state.phase {
            Phase::Planning => "proposing…",
            Phase::Starting => "waiting for the first page…",
            _ => "no candidates",
        };
        frame.render_widget(Paragraph::new(text).style(t.dim()), inner);
        return;
    }
    let wide = inner.width >= 56;
    let rows_visible = layout::candidate_rows(areas);
    let offset = layout::candidate_offset(state, rows_visible);
    let chosen = state.chosen.map(|(i, _)| i);
    let rows: Vec<Row> = state
        .order()
        .into_iter()
        .skip(offset)
        .take(rows_visible)
        .map(|i| {
            let c = &state.candidates[i];
            let value = c.value();
            let (st, st_style) = candidate_state(state, c);
            let judgement = state.judgements.get(i).cloned().unwrap_or_default();
            let mark = if chosen == Some(i) { "*" } else { " " };
            let mut cells = vec![
                Cell::from(format!("{mark}{}", c.action)),
                Cell::from(Line::from(vec![
                    Span::styled(bar(value, 4), t.bar()),
                    Span::styled(
                        value.map_or("  - ".into(), |v| format!(" {v:.2}")),
                        t.value(value),
                    ),
                ])),
                Cell::from(format!(
                    "{}/{}",
                    c.done_trajectories(),
                    state.expected_trajectories(c)
                )),
            ];
            if wide {
                cells.push(Cell::from(format!("{:>4.0}%", c.prior * 100.0)));
            }
            cells.push(Cell::from(Span::styled(st, st_style)));
            cells.push(Cell::from(match judgement {
                Judgement::Clear => Span::raw(" "),
                Judgement::Risky(_) => Span::styled("!", t.bad()),
                Judgement::Refused(_) => Span::styled("✗", t.bad()),
            }));
            let style = if i == state.ui.selected {
                t.selected()
            } else if c.refined_out {
                t.dim()
            } else {
                t.text()
            };
            Row::new(cells).style(style)
        })
        .collect();
    let mut widths = vec![
        Constraint::Fill(1),
        Constraint::Length(9),
        Constraint::Length(5),
    ];
    let mut head = vec!["action", "value", "traj"];
    if wide {
        widths.push(Constraint::Length(5));
        head.push("prior");
    }
    widths.extend([Constraint::Length(6), Constraint::Length(1)]);
    head.extend(["state", "!"]);
    let table = Table::new(rows, widths)
        .header(Row::new(head).style(t.dim()))
        .column_spacing(1);
    frame.render_widget(table, inner);
}
