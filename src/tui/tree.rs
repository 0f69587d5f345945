//! The inspector over a recorded tree search: the searches as trees on the
//! left (values coloured, the committed path marked), the selected row's
//! details below, until the person quits. Read-only: no browser, no model.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::Modifier;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Wrap};
use ratatui_textarea::Key;

use super::runtime::Console;
use super::theme::Theme;
use crate::app::Msg;
use crate::app::tree::{TreeKey, TreeView};
use crate::planner::tree::record::{NodeState, RowKind};

/// Which key does what (also the help line at the bottom).
fn key_of(input: &ratatui_textarea::Input) -> Option<TreeKey> {
    Some(match input.key {
        Key::Up | Key::Char('k') => TreeKey::Up,
        Key::Down | Key::Char('j') => TreeKey::Down,
        Key::PageUp => TreeKey::PageUp,
        Key::PageDown | Key::Char(' ') => TreeKey::PageDown,
        Key::Home | Key::Char('g') => TreeKey::First,
        Key::End | Key::Char('G') => TreeKey::Last,
        Key::Char('n') | Key::Tab => TreeKey::NextSearch,
        Key::Char('p') => TreeKey::PreviousSearch,
        Key::Char('q') | Key::Esc => TreeKey::Quit,
        Key::Char('c') if input.ctrl => TreeKey::Quit,
        _ => return None,
    })
}

const HELP: &str = "↑↓/jk move · n/p next/previous search · g/G first/last · q quit";

/// Draws one frame of the view.
pub fn render(f: &mut Frame, view: &mut TreeView, theme: &Theme) {
    let [list, detail, help] = Layout::vertical([
        Constraint::Min(5),
        Constraint::Length(8),
        Constraint::Length(1),
    ])
    .areas(f.area());
    view.resize(list.height.saturating_sub(2) as usize);
    let lines: Vec<Line> = view
        .visible()
        .map(|(i, row)| {
            let style = match row.kind {
                RowKind::Heading | RowKind::Search => theme.accent(),
                RowKind::Commit | RowKind::End => theme.good(),
                RowKind::Node(NodeState::Valued) => theme.value(row.value),
                RowKind::Node(NodeState::Failed | NodeState::Dropped) => theme.bad(),
                RowKind::Node(NodeState::Queued) => theme.dim(),
                RowKind::Node(NodeState::Root) => theme.text(),
            };
            let style = if i == view.selected {
                theme.selected()
            } else {
                style
            };
            let mark = match (row.kind, row.committed) {
                (RowKind::Node(_), true) => "* ",
                _ => "  ",
            };
            let mut spans = vec![Span::raw("  ".repeat(row.depth)), Span::raw(mark)];
            let style = if row.committed && matches!(row.kind, RowKind::Node(_)) {
                style.add_modifier(Modifier::BOLD)
            } else {
                style
            };
            spans.push(Span::styled(row.text.clone(), style));
            Line::from(spans)
        })
        .collect();
    f.render_widget(
        Paragraph::new(lines).block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(theme.border(true))
                .title(format!(
                    " {} · row {}/{} · * = committed ",
                    view.title,
                    view.selected + 1,
                    view.rows.len()
                )),
        ),
        list,
    );
    let detail_lines: Vec<Line> = view
        .selected_row()
        .map(|r| r.detail.iter().map(|l| Line::from(l.clone())).collect())
        .unwrap_or_default();
    f.render_widget(
        Paragraph::new(detail_lines)
            .wrap(Wrap { trim: false })
            .block(
                Block::default()
                    .borders(Borders::ALL)
                    .border_style(theme.border(false))
                    .title(" selected "),
            ),
        detail,
    );
    f.render_widget(Paragraph::new(Span::styled(HELP, theme.dim())), help);
}

/// Shows `view` until the person quits.
pub async fn show(mut view: TreeView, theme: &Theme) -> std::io::Result<()> {
    let mut console = Console::enter()?;
    let shown = keys(&mut console, &mut view, theme).await;
    console.leave().await;
    shown
}

/// Draws the view after each key until the person quits.
async fn keys(console: &mut Console, view: &mut TreeView, theme: &Theme) -> std::io::Result<()> {
    loop {
        console.guard.terminal.draw(|f| render(f, view, theme))?;
        let Some(msg) = console.input.recv().await else {
            return Ok(());
        };
        let quit = match msg {
            Msg::Key(input) => key_of(&input).is_some_and(|k| view.key(k)),
            _ => false,
        };
        if quit {
            return Ok(());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::tree::record::one_committed_search;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    #[test]
    fn the_view_draws_the_nodes_their_values_and_the_committed_path() {
        let record = one_committed_search("Home", &["click [4]"], "http://s/shoes", "Shoes");
        let mut view = TreeView::new("Open shoes".into(), &record);
        view.key(TreeKey::Last);
        let mut terminal = Terminal::new(TestBackend::new(100, 24)).unwrap();
        terminal
            .draw(|f| render(f, &mut view, &Theme::plain()))
            .unwrap();
        let screen: String = terminal
            .backend()
            .buffer()
            .content()
            .chunks(100)
            .map(|row| row.iter().map(|c| c.symbol()).collect::<String>() + "\n")
            .collect();
        assert!(screen.contains("* click [4]  value 1.00"), "{screen}");
        assert!(
            screen.contains("committed: click [4] (value 1.00)"),
            "{screen}"
        );
        assert!(screen.contains("search 1 after 0 committed"), "{screen}");
        assert!(screen.contains("q quit"), "{screen}");
    }
}
