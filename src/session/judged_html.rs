//! The judge's claims in the HTML report: coloured by label, each claim's
//! reason folded under it (opened on demand), the missed changes listed.

use std::fmt::Write as _;

use super::html::escape;
use crate::judge::StepJudgement;

/// The report's classes for judged claims (appended to its style sheet).
pub const STYLE: &str = ".claim-supported{color:#1b5e20}.claim-contradicted{background:#ffebee;color:#b71c1c}\
.claim-unverifiable{color:#8d6e00}details.claim summary{cursor:pointer}details.claim div{color:#555;margin-left:1.5em}";

/// One block per judgement of the step, oldest first.
pub fn judgements(h: &mut String, judged: &[StepJudgement]) {
    for j in judged {
        let _ = write!(
            h,
            "<div class=\"judged\"><h4>Judged by {}{}: world model {}{}</h4>",
            escape(&j.judge),
            if j.lexical {
                " (lexical, no language model)"
            } else {
                ""
            },
            escape(&j.world_model),
            if j.resimulated { " (re-simulated)" } else { "" }
        );
        for p in &j.predictions {
            let who = p.numbered();
            let _ = write!(
                h,
                "<p>Trajectories {who}: <q>{}</q></p>",
                escape(&p.prediction)
            );
            if let Some(e) = &p.error {
                let _ = write!(
                    h,
                    "<p class=\"claim-contradicted\">Not judged: {}</p>",
                    escape(e)
                );
                continue;
            }
            h.push_str("<ul>");
            for c in &p.claims {
                let _ = write!(
                    h,
                    "<li><details class=\"claim claim-{0}\" data-label=\"{0}\"><summary>{0}: {1}</summary><div>{2}</div></details></li>",
                    c.label.as_str(),
                    escape(&c.text),
                    escape(&c.reason)
                );
            }
            h.push_str("</ul>");
            if !p.missed.is_empty() {
                h.push_str("<p>Missed real changes:</p><ul>");
                for m in &p.missed {
                    let _ = write!(h, "<li class=\"missed\">{}</li>", escape(m));
                }
                h.push_str("</ul>");
            }
        }
        h.push_str("</div>");
    }
}
