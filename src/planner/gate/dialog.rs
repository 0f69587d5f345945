//! The gate's rules for JavaScript dialogs.
//!
//! A dialog holds the page: nothing but answering it acts, so any other
//! action is refused by name of the dialog. Accepting a `confirm`, `prompt`
//! or `beforeunload` lets the page carry on with what it asked about, so it
//! is judged by what the dialog says and by what opened it, as that control
//! would be judged. An alert decides nothing (the browser accepts it alone).

use super::words::risky_word;
use super::{GateRules, effect_risks, risks};
use crate::domain::effects::{ActionEffects, FormEffects};
use crate::domain::{Action, Observation};

/// Why `action` may not run on `obs`: a dialog is open and the action
/// neither answers it nor stops.
pub(super) fn refusal(action: &Action, obs: &Observation) -> Option<String> {
    let dialog = obs.dialog.as_ref()?;
    if action.answers_dialog() || action.is_stop() {
        return None;
    }
    Some(format!(
        "the page is held by the {} dialog; `{action}` cannot act until it is answered with accept_dialog or dismiss_dialog",
        dialog.short()
    ))
}

/// Why accepting the open dialog is risky: its text (and a prompt's
/// answer) names an irreversible effect, or what opened it would be risky.
pub(super) fn acceptance_risks(
    action: &Action,
    obs: &Observation,
    effects: Option<&ActionEffects>,
    rules: &GateRules,
) -> Vec<String> {
    let Action::AcceptDialog { text } = action else {
        return Vec::new();
    };
    let page = effects.and_then(|e| e.page_dialog.as_ref());
    let Some(dialog) = page.map(|p| &p.dialog).or(obs.dialog.as_ref()) else {
        return Vec::new();
    };
    if !dialog.kind.decides() {
        return Vec::new();
    }
    let mut out = Vec::new();
    if let Some(word) = risky_word(&dialog.message, false) {
        out.push(format!(
            "accepting the {} may {word} something that cannot be undone",
            dialog.short()
        ));
    }
    if let Some(answer) = text
        && let Some(word) = risky_word(answer, false)
    {
        out.push(format!(
            "answering the {} with \"{answer}\" may {word} something that cannot be undone",
            dialog.kind
        ));
    }
    let Some(opener) = page.and_then(|p| p.opened_by.as_ref()) else {
        return out;
    };
    let through = |r: String| format!("accepting lets through what opened it, `{opener}`: {r}");
    if let Some(before) = page.and_then(|p| p.opener.as_deref()) {
        // The control itself, by its label, as a click on it is judged.
        if let Some(focus) = &before.focus
            && !matches!(opener, Action::Type { .. })
        {
            let post = before.form.as_ref().is_some_and(FormEffects::is_post);
            if let Some(word) = risky_word(&focus.name, post) {
                out.push(through(format!(
                    "\"{}\" may {word} something that cannot be undone",
                    focus.name
                )));
            }
        }
        out.extend(effect_risks(opener, before, rules).into_iter().map(through));
    }
    // What the opener's own rules say (a `goto` off the allowed domains);
    // the page's elements are gone while the dialog is open.
    out.extend(risks(opener, obs, rules).into_iter().map(through));
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::super::{Autonomy, GateVerdict, assess};
    use super::*;
    use crate::domain::effects::{FocusedElement, PageDialog};
    use crate::domain::{Dialog, DialogKind, ElementId};

    fn guarded() -> GateRules {
        GateRules::for_start(Autonomy::Guarded, "http://127.0.0.1:8080/", &[])
    }

    fn held(kind: DialogKind, message: &str) -> Observation {
        Observation {
            url: "http://127.0.0.1:8080/listing/3".into(),
            dialog: Some(Dialog {
                kind,
                message: message.into(),
                default_text: None,
                opened_by: Some("click [4]".into()),
            }),
            ..Observation::default()
        }
    }

    fn opened_by(obs: &Observation, name: &str, form: Option<FormEffects>) -> ActionEffects {
        ActionEffects {
            page_dialog: Some(Box::new(PageDialog {
                dialog: obs.dialog.clone().expect("a dialog"),
                opened_by: Some(Action::Click { id: ElementId(4) }),
                opener: Some(Box::new(ActionEffects {
                    focus: Some(FocusedElement {
                        role: "button".into(),
                        name: name.into(),
                        submit_control: form.is_some(),
                        ..FocusedElement::default()
                    }),
                    submits: form.is_some(),
                    submitter: form.as_ref().map(|_| name.to_string()),
                    form,
                    ..ActionEffects::default()
                })),
            })),
            ..ActionEffects::default()
        }
    }

    fn accept() -> Action {
        Action::AcceptDialog { text: None }
    }

    #[test]
    fn accepting_a_delete_confirm_asks_under_guarded_and_dismissing_does_not() {
        let obs = held(DialogKind::Confirm, "Delete this listing?");
        let effects = opened_by(&obs, "✕", None);
        let v = assess(&accept(), &obs, Some(&effects), &[], None, &guarded());
        let GateVerdict::Ask { reasons } = v else {
            panic!("{v:?}")
        };
        assert!(
            reasons[0].contains("confirm \"Delete this listing?\"")
                && reasons[0].contains("delete"),
            "{reasons:?}"
        );
        assert_eq!(
            assess(
                &Action::DismissDialog,
                &obs,
                Some(&effects),
                &[],
                None,
                &guarded()
            ),
            GateVerdict::Execute
        );
    }

    #[test]
    fn a_harmless_question_opened_by_a_risky_control_is_judged_as_that_control() {
        let obs = held(DialogKind::Confirm, "Are you sure?");
        let form = FormEffects {
            method: "post".into(),
            action: "http://127.0.0.1:8080/account/close".into(),
            submit_controls: vec!["Close account".into()],
            ..FormEffects::default()
        };
        let plain = opened_by(&obs, "Continue", None);
        assert!(acceptance_risks(&accept(), &obs, Some(&plain), &guarded()).is_empty());
        let risky = opened_by(&obs, "Remove my data", Some(form));
        let r = acceptance_risks(&accept(), &obs, Some(&risky), &guarded());
        assert!(
            r.iter()
                .any(|r| r.contains("what opened it, `click [4]`") && r.contains("remove")),
            "{r:?}"
        );
    }

    #[test]
    fn a_prompt_answer_is_judged_by_its_text_too() {
        let obs = held(DialogKind::Prompt, "Type the word to go on");
        let r = acceptance_risks(
            &Action::AcceptDialog {
                text: Some("DELETE".into()),
            },
            &obs,
            None,
            &guarded(),
        );
        assert_eq!(r.len(), 1, "{r:?}");
        assert!(r[0].contains("\"DELETE\""), "{r:?}");
    }

    #[test]
    fn an_alert_decides_nothing() {
        let obs = held(DialogKind::Alert, "Delete done");
        assert!(acceptance_risks(&accept(), &obs, None, &guarded()).is_empty());
    }

    #[test]
    fn every_other_action_is_refused_by_the_dialogs_name_even_under_auto() {
        let obs = held(DialogKind::Beforeunload, "");
        let auto = GateRules {
            autonomy: Autonomy::Auto,
            ..guarded()
        };
        let v = assess(&Action::GoBack, &obs, None, &[], None, &auto);
        let GateVerdict::Refuse { reason } = v else {
            panic!("{v:?}")
        };
        assert!(
            reason.contains("beforeunload") && reason.contains("dismiss_dialog"),
            "{reason}"
        );
        let stop = Action::Stop {
            answer: String::new(),
        };
        assert_eq!(
            assess(&stop, &obs, None, &[], None, &auto),
            GateVerdict::Execute
        );
        assert_eq!(
            assess(&Action::DismissDialog, &obs, None, &[], None, &auto),
            GateVerdict::Execute
        );
    }
}
