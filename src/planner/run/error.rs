//! What the run loop fails on, typed, and why a step planned again instead of
//! executing. Reports and summaries store these as text (their `error`
//! fields are strings in the journal); the text is the `Display` here, so a
//! journal written before these types existed reads the same.

use crate::browser::BrowserError;
use crate::planner::step::PlanError;

/// Why a run, or one of its steps, failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The start URL breaks the rules of `goto` (a local file, a browser
    /// page); nothing was opened.
    #[error("{reason}")]
    StartRefused { reason: String },
    /// The browser could not open the start URL.
    #[error(transparent)]
    Open(BrowserError),
    /// The browser could not observe the page.
    #[error(transparent)]
    Observe(BrowserError),
    /// The planning step failed (its proposals could not be had).
    #[error(transparent)]
    Plan(PlanError),
    /// Every proposal sample was unreadable. It fails the step; enough of
    /// them in a row end the run.
    #[error("none of the {samples} proposals could be read")]
    Unreadable { samples: usize },
    /// The decider ended the run because policy forbids what is left; its
    /// reason is already a sentence.
    #[error("{reason}")]
    Refused { reason: String },
    /// The gate refused what was decided, judged on the page as it is at
    /// execution time (a person's pick included).
    #[error("refused: {reason}")]
    GateRefused { reason: String },
    /// The browser failed to execute the action. It fails the step, not the
    /// run: the next page is observed and planned on.
    #[error(transparent)]
    Execute(BrowserError),
}

/// Why a step executed nothing and the loop plans again on a fresh page.
/// Not a failure, but the step's record says why it did nothing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Replan {
    /// The decider skipped the step (a person, or nothing to choose).
    #[error("skipped: {reason}")]
    Skipped { reason: String },
    /// A risk rose between the decision and execution (a timer opened a
    /// dialog, focus moved to a submit button): the new reasons to ask.
    #[error(
        "not executed: the page changed since the decision ({}); planning again",
        risen.join("; ")
    )]
    PageChanged { risen: Vec<String> },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::roles::RoleError;

    #[test]
    fn the_loops_own_failures_read_as_they_always_have() {
        let said = |e: RunError| e.to_string();
        assert_eq!(
            said(RunError::Unreadable { samples: 20 }),
            "none of the 20 proposals could be read"
        );
        assert_eq!(
            said(RunError::GateRefused {
                reason: "file:// is not a web page".into()
            }),
            "refused: file:// is not a web page"
        );
        assert_eq!(
            said(RunError::StartRefused {
                reason: "file:// is not a web page".into()
            }),
            "file:// is not a web page",
            "a refused start says the gate's reason alone"
        );
        assert_eq!(
            said(RunError::Refused {
                reason: "refused: deleting an account".into()
            }),
            "refused: deleting an account",
            "the decider's reason is not prefixed twice"
        );
    }

    #[test]
    fn a_browser_or_planning_failure_says_its_source_and_keeps_it() {
        let closed = RunError::Observe(BrowserError::Closed);
        assert_eq!(closed.to_string(), BrowserError::Closed.to_string());
        assert!(matches!(closed, RunError::Observe(BrowserError::Closed)));
        let execute = RunError::Execute(BrowserError::Action {
            action: "click [3]".into(),
            reason: "the element is hidden".into(),
        });
        assert_eq!(
            execute.to_string(),
            "`click [3]` failed: the element is hidden"
        );
        let plan = PlanError::Propose(RoleError::Offline {
            role: "policy",
            reason: "no page".into(),
        });
        let said = plan.to_string();
        let failed = RunError::Plan(plan);
        assert_eq!(failed.to_string(), said);
        assert!(said.starts_with("proposing failed: "), "{said}");
        assert!(matches!(failed, RunError::Plan(PlanError::Propose(_))));
    }

    #[test]
    fn a_replanned_step_says_why_it_did_nothing() {
        assert_eq!(
            Replan::Skipped {
                reason: "no candidate to choose".into()
            }
            .to_string(),
            "skipped: no candidate to choose"
        );
        assert_eq!(
            Replan::PageChanged {
                risen: vec!["a dialog is open".into(), "Enter may place an order".into()]
            }
            .to_string(),
            "not executed: the page changed since the decision \
             (a dialog is open; Enter may place an order); planning again"
        );
    }
}
