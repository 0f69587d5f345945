//! How the offline roles meet a JavaScript dialog: the page can only be
//! answered, so the policy proposes the two answers, the one whose question
//! shares words with the task first, and the world model says what each
//! answer leads to.

use super::{coverage, query_of};
use crate::domain::dialog::the_dialog;
use crate::domain::{Action, Dialog, DialogKind};

/// The answers to `dialog`, scored: a question the task speaks of is
/// accepted first (a prompt with the task's quoted text, when it has one),
/// any other is dismissed first, since Cancel leaves the page as it was.
pub(super) fn answers(task: &str, dialog: &Dialog) -> Vec<(Action, f64)> {
    let text = match dialog.kind {
        DialogKind::Prompt => query_of(task),
        _ => None,
    };
    let accept = Action::AcceptDialog { text };
    if !dialog.kind.decides() {
        return vec![(accept, 1.0)];
    }
    let wanted = coverage(task, &dialog.message) > 0.0;
    let dismiss = Action::DismissDialog;
    if wanted {
        vec![(accept, 2.0), (dismiss, 1.0)]
    } else {
        vec![(dismiss, 2.0), (accept, 1.0)]
    }
}

/// What answering the page's dialog changes, as the offline world model says it.
pub(super) fn change(action: &Action, dialog: Option<&Dialog>) -> Option<String> {
    let named = the_dialog(dialog);
    let leaves = dialog.is_some_and(|d| d.kind == DialogKind::Beforeunload);
    Some(match action {
        Action::AcceptDialog { .. } if leaves => {
            format!("[offline] {named} closes and the browser leaves the page")
        }
        Action::AcceptDialog { text: Some(text) } => {
            format!("[offline] {named} closes and the page goes on with \"{text}\"")
        }
        Action::AcceptDialog { text: None } => {
            format!("[offline] {named} closes and the page goes on with what it asked about")
        }
        Action::DismissDialog => {
            format!("[offline] {named} closes and the page leaves undone what it asked about")
        }
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_question_the_task_speaks_of_is_accepted_first_any_other_dismissed_first() {
        let first = |task: &str, d: &Dialog| answers(task, d)[0].clone();
        let delete = Dialog::confirm("Delete this listing?");
        let (a, _) = first("Delete my bicycle listing", &delete);
        assert_eq!(a, Action::AcceptDialog { text: None });
        let mut ranked = answers("Find a cheap kettle", &delete);
        ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
        assert_eq!(ranked[0].0, Action::DismissDialog);
    }

    #[test]
    fn a_prompt_is_answered_with_the_tasks_quoted_text() {
        let prompt = Dialog {
            kind: DialogKind::Prompt,
            ..Dialog::confirm("New name for your saved search:")
        };
        let ranked = answers("Rename the saved search to \"Road bikes\"", &prompt);
        assert!(ranked.iter().any(|(a, _)| *a
            == Action::AcceptDialog {
                text: Some("Road bikes".into())
            }));
    }

    #[test]
    fn answers_change_the_page_and_other_actions_are_not_ours() {
        let d = Dialog::confirm("Delete this listing?");
        let said = change(&Action::DismissDialog, Some(&d)).unwrap();
        assert!(
            said.contains("\"Delete this listing?\"") && said.contains("undone"),
            "{said}"
        );
        assert!(change(&Action::GoBack, Some(&d)).is_none());
    }
}
