//! The page's panes: its screenshot (or the space an image protocol draws
//! it in) and its elements, with the dialog that holds a page.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Wrap};

use super::{ViewContext, pane_block};
use crate::app::{Pane, State};

pub(super) fn screenshot(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    let title = if state.shows_marks() {
        " Screenshot · Set-of-Mark "
    } else {
        " Screenshot "
    };
    let block = pane_block(Line::raw(title), false, look);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let note = match (&state.picture, look.theme.is_plain()) {
        (_, true) => Some("no colours (NO_COLOR): screenshot not shown"),
        (None, _) => Some("no screenshot"),
        (Some(_), false) => None,
    };
    if let Some(note) = note {
        frame.render_widget(Paragraph::new(note).style(look.theme.dim()), inner);
        return;
    }
    if look.images {
        return;
    }
    let Some(pic) = &state.picture else { return };
    let buf = frame.buffer_mut();
    let (w, h) = (usize::from(inner.width), usize::from(inner.height) * 2);
    if w == 0 || h == 0 {
        return;
    }
    // Two pixels per cell: the upper half block in the top pixel's colour
    // over the bottom pixel's colour.
    for cy in 0..inner.height {
        for cx in 0..inner.width {
            let px = usize::from(cx) * pic.width / w;
            let top = pic.pixel(px, usize::from(cy) * 2 * pic.height / h);
            let bottom = pic.pixel(px, (usize::from(cy) * 2 + 1) * pic.height / h);
            if let Some(cell) = buf.cell_mut((inner.x + cx, inner.y + cy)) {
                cell.set_char('▀')
                    .set_fg(Color::Rgb(top[0], top[1], top[2]))
                    .set_bg(Color::Rgb(bottom[0], bottom[1], bottom[2]));
            }
        }
    }
}

pub(super) fn elements(frame: &mut Frame, state: &State, look: &ViewContext, area: Rect) {
    let t = look.theme;
    let total = state.observation.as_ref().map_or(0, |o| o.elements.len());
    let mut title = vec![Span::raw(format!(
        " Elements {}/{} ",
        state.ui.filtered.len(),
        total
    ))];
    if !state.ui.filter.is_empty() {
        title.push(Span::styled(format!("/{} ", state.ui.filter), t.warn()));
    }
    let block = pane_block(Line::from(title), state.ui.focus == Pane::Elements, look);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let Some(obs) = &state.observation else {
        return;
    };
    let target = state.selected().and_then(|c| c.action.element());
    // A dialog holds the page: what it says comes first, above whatever
    // elements there are (none while it is open).
    let mut lines = dialog_lines(obs, look);
    let room = usize::from(inner.height).saturating_sub(lines.len());
    lines.extend(
        state
            .ui
            .filtered
            .iter()
            .skip(state.ui.element_scroll)
            .take(room)
            .map(|&i| {
                let e = &obs.elements[i];
                let style = if target.is_some() && e.id == target {
                    t.target()
                } else if e.id.is_some() {
                    t.text()
                } else {
                    t.dim()
                };
                Line::styled(e.to_string(), style)
            }),
    );
    // A held page has no elements: the dialog's whole text fits, wrapped.
    let paragraph = match obs.dialog {
        Some(_) => Paragraph::new(lines).wrap(Wrap { trim: false }),
        None => Paragraph::new(lines),
    };
    frame.render_widget(paragraph, inner);
}

/// The open dialog (its kind, text, a prompt's offered text, what opened it
/// and how to answer it) and the alerts answered since the last page.
fn dialog_lines(obs: &crate::domain::Observation, look: &ViewContext) -> Vec<Line<'static>> {
    let t = look.theme;
    let mut lines: Vec<Line> = obs
        .dialog_notes
        .iter()
        .map(|n| Line::styled(n.note(), t.dim()))
        .collect();
    if let Some(d) = &obs.dialog {
        lines.push(Line::styled(
            d.line(),
            t.warn().add_modifier(Modifier::BOLD),
        ));
        let opened = match &d.opened_by {
            Some(action) => format!("opened by `{action}`; "),
            None => "opened by the page; ".into(),
        };
        lines.push(Line::styled(
            format!("{opened}the page waits: accept_dialog or dismiss_dialog"),
            t.warn(),
        ));
    }
    lines
}
