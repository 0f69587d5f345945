//! What is drawn over the panes: the help screen, the editor and the
//! confirmations.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Clear, Paragraph, Wrap};

use super::ViewContext;
use crate::app::layout::Areas;
use crate::app::{EditPurpose, State};

fn centered(area: Rect, width: u16, height: u16) -> Rect {
    let w = width.min(area.width);
    let h = height.min(area.height);
    Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    )
}

pub(super) fn help(frame: &mut Frame, state: &State, look: &ViewContext) {
    let t = look.theme;
    let map = &state.config.keymap;
    let screen = frame.area();
    let entries: Vec<(String, &str)> = map
        .bindings
        .iter()
        .map(|(command, _)| (map.keys(*command), command.help()))
        .collect();
    // One column when it fits, else two (80 x 24 has room for 13 rows).
    let columns = if entries.len() + 3 <= usize::from(screen.height) {
        1
    } else {
        2
    };
    let per_column = entries.len().div_ceil(columns);
    let key_width = if columns == 1 { 16 } else { 9 };
    let line = |(keys, help): &(String, &str)| {
        Line::from(vec![
            Span::styled(format!("{keys:>key_width$}  "), t.key()),
            Span::styled(help.to_string(), t.text()),
        ])
    };
    let width = if columns == 1 {
        64
    } else {
        screen.width.min(100)
    };
    let area = centered(screen, width, per_column as u16 + 3);
    frame.render_widget(Clear, area);
    let block = Block::bordered()
        .border_style(t.border(true))
        .title(format!(" Help · theme {} · any key closes ", t.name));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let [body, foot] = Layout::vertical([Constraint::Min(1), Constraint::Length(1)]).areas(inner);
    let parts = Layout::horizontal(vec![Constraint::Ratio(1, columns as u32); columns]).split(body);
    for (i, part) in parts.iter().enumerate() {
        let lines: Vec<Line> = entries
            .iter()
            .skip(i * per_column)
            .take(per_column)
            .map(line)
            .collect();
        frame.render_widget(Paragraph::new(lines), *part);
    }
    frame.render_widget(
        Paragraph::new("your keys: $XDG_CONFIG_HOME/dreamscope/keymap.toml").style(t.dim()),
        foot,
    );
}

pub(super) fn editor_box(
    frame: &mut Frame,
    state: &State,
    look: &ViewContext,
    editor: &crate::app::Editor,
    areas: &Areas,
) {
    let t = look.theme;
    let title = match editor.purpose {
        EditPurpose::Action => " Override: the action to execute (enter accepts, esc cancels) ",
        EditPurpose::Answer => " Stop: the answer (enter stops the run, esc cancels) ",
        EditPurpose::Task => " Task (enter plans again with it, esc cancels) ",
        EditPurpose::Filter => " Filter elements (enter keeps, esc clears) ",
        EditPurpose::JumpStep => " Go to step (enter shows it, esc cancels) ",
    };
    let screen = frame.area();
    let w = screen.width.saturating_sub(4).min(100);
    // Room for the whole error message, wrapped.
    let error_rows = editor.error.as_ref().map_or(0, |e| {
        let per_row = usize::from(w.saturating_sub(2)).max(1);
        (e.chars().count() + 2).div_ceil(per_row).min(6) as u16
    });
    let height = 3 + error_rows;
    let area = if editor.purpose == EditPurpose::Filter {
        let e = areas.elements;
        Rect::new(e.x, e.y, e.width, 3)
    } else {
        Rect::new(
            (screen.width - w) / 2,
            screen.height.saturating_sub(height + 4),
            w,
            height,
        )
    };
    frame.render_widget(Clear, area);
    let block = Block::bordered().border_style(t.border(true)).title(title);
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let [input, error] = Layout::vertical([Constraint::Length(1), Constraint::Min(0)]).areas(inner);
    frame.render_widget(&editor.text, input);
    if let Some(e) = &editor.error {
        frame.render_widget(
            Paragraph::new(format!("✗ {e}"))
                .style(t.bad())
                .wrap(Wrap { trim: true }),
            error,
        );
    }
    let _ = state;
}

/// A person's risky pick: what the gate says it may do, and the yes it needs.
pub(super) fn confirm_pick(
    frame: &mut Frame,
    look: &ViewContext,
    confirm: &crate::app::ConfirmPick,
) {
    let t = look.theme;
    let screen = frame.area();
    let w = screen.width.saturating_sub(4).min(72);
    let per_row = usize::from(w.saturating_sub(2)).max(1);
    let mut lines = vec![Line::styled(confirm.pick.action.to_string(), t.accent())];
    for r in &confirm.reasons {
        lines.push(Line::styled(format!("! {r}"), t.bad()));
    }
    lines.push(Line::styled(
        "Execute it anyway? (y: execute, any other key: choose again)",
        t.warn(),
    ));
    let rows: usize = lines
        .iter()
        .map(|l| l.width().div_ceil(per_row).max(1))
        .sum();
    let height = (rows as u16 + 2).min(screen.height);
    let area = centered(screen, w, height);
    frame.render_widget(Clear, area);
    frame.render_widget(
        Paragraph::new(lines).wrap(Wrap { trim: true }).block(
            Block::bordered()
                .border_style(t.border(true))
                .title(" Risky action: confirm "),
        ),
        area,
    );
}

pub(super) fn confirm_quit(frame: &mut Frame, look: &ViewContext) {
    let t = look.theme;
    let area = centered(frame.area(), 56, 5);
    frame.render_widget(Clear, area);
    frame.render_widget(
        Paragraph::new(vec![
            Line::styled("Model or browser calls are still running.", t.text()),
            Line::styled(
                "Quit and cancel them? (q or y: quit, any other key: stay)",
                t.warn(),
            ),
        ])
        .wrap(Wrap { trim: true })
        .block(
            Block::bordered()
                .border_style(t.border(true))
                .title(" Quit "),
        ),
        area,
    );
}
