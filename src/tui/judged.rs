//! The judge's claims in the "Predicted vs actual" tab: each claim coloured
//! by its label, the reasons when asked for (the comparison key again).

use ratatui::text::{Line, Span};

use super::theme::Theme;
use crate::judge::{Label, StepJudgement};

fn mark(label: Label) -> &'static str {
    match label {
        Label::Supported => "✓",
        Label::Contradicted => "✗",
        Label::Unverifiable => "?",
    }
}

fn style(label: Label, t: &Theme) -> ratatui::style::Style {
    match label {
        Label::Supported => t.good(),
        Label::Contradicted => t.bad(),
        Label::Unverifiable => t.warn(),
    }
}

/// The lines for the judgements of `step`, after the predictions.
pub fn lines(judged: &[StepJudgement], step: u32, reasons: bool, t: &Theme) -> Vec<Line<'static>> {
    let mut out = Vec::new();
    for j in judged.iter().filter(|j| j.step == step) {
        out.push(Line::raw(""));
        let mut head = format!("judged by {}", j.judge);
        if j.lexical {
            head.push_str(" (lexical, no language model)");
        }
        head.push_str(&format!(", world model {}", j.world_model));
        if j.resimulated {
            head.push_str(" (re-simulated)");
        }
        out.push(Line::styled(head, t.accent()));
        for p in &j.predictions {
            let who = p.numbered();
            out.push(Line::styled(format!("trajectories {who}:"), t.dim()));
            if let Some(e) = &p.error {
                out.push(Line::styled(format!("  not judged: {e}"), t.bad()));
                continue;
            }
            for c in &p.claims {
                out.push(Line::from(vec![
                    Span::styled(
                        format!("  {} {}: ", mark(c.label), c.label),
                        style(c.label, t),
                    ),
                    Span::styled(c.text.clone(), t.text()),
                ]));
                if reasons && !c.reason.is_empty() {
                    out.push(Line::styled(format!("      because {}", c.reason), t.dim()));
                }
            }
            for m in &p.missed {
                out.push(Line::styled(format!("  missed: {m}"), t.dim()));
            }
        }
    }
    if !out.is_empty() && !reasons {
        out.push(Line::styled(
            "(the comparison key again shows the judge's reasons)",
            t.dim(),
        ));
    }
    out
}
