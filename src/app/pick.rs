//! How the inspector judges an action a person may execute: by the gate's
//! own rules and what the browser said the action triggers. The run loop
//! judges every pick again the same way before it executes it, so a pick the
//! inspector lets through is never refused there (which would end the run),
//! and each candidate shows the risks the gate would name for it.

use crate::domain::{Action, ActionEffects, DecidedBy, Observation};
use crate::planner::gate::{self, Autonomy, GateRules, GateVerdict};

/// What the gate makes of one action a person may pick.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Judgement {
    #[default]
    Clear,
    /// Allowed, but only once a person confirms it; each reason says why.
    Risky(Vec<String>),
    /// Policy forbids it, whoever picks it.
    Refused(String),
}

impl Judgement {
    pub fn is_clear(&self) -> bool {
        *self == Judgement::Clear
    }
}

/// Whether what `action` triggers depends on the live page (the element it
/// acts on, or the focused element a key goes to): such an action is judged
/// with the browser's account of its effects, never by its labels alone.
pub fn reads_page(action: &Action) -> bool {
    action.element().is_some() || matches!(action, Action::Press { .. })
}

/// The judgement on `action` in `obs`, with `effects` when the browser told
/// them (`None` for an action that touches no element, which is judged by its
/// URL and labels).
pub fn judge(
    action: &Action,
    obs: &Observation,
    effects: Option<&ActionEffects>,
    rules: &GateRules,
) -> Judgement {
    // Refusals are the run's own rules': auto, for one, refuses leaving the
    // allowed domains where guarded asks.
    if let GateVerdict::Refuse { reason } = gate::assess(action, obs, effects, &[], None, rules) {
        return Judgement::Refused(reason);
    }
    // Risks are named by guarded's rules whatever the autonomy: manual asks
    // about everything and auto about nothing, yet a person about to execute
    // an action should hear what it may do. No `chosen`: the planner's doubts
    // are about its own choice, not about a person's.
    let guarded = GateRules {
        autonomy: Autonomy::Guarded,
        ..rules.clone()
    };
    match gate::assess(action, obs, effects, &[], None, &guarded) {
        GateVerdict::Execute => Judgement::Clear,
        GateVerdict::Ask { reasons } => Judgement::Risky(reasons),
        GateVerdict::Refuse { reason } => Judgement::Refused(reason),
    }
}

/// An action a person chose to execute, on its way through the gate.
#[derive(Debug, Clone, PartialEq)]
pub struct Pick {
    pub action: Action,
    pub decided_by: DecidedBy,
    pub reason: String,
    /// The person already answered the gate's reasons: approving the
    /// planner's own choice after the question named them.
    pub confirmed: bool,
    /// It came from the override editor, which opens again on a refusal so
    /// the person can correct it.
    pub edited: bool,
    /// The proposal's candidate it is, when the person picked one. Shown
    /// candidates are masked, and two of them may read the same
    /// (`type [5] [********]` for two passwords): the index is what says
    /// which real action was meant.
    pub candidate: Option<usize>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::effects::FocusedElement;
    use crate::domain::{Element, ElementId};

    fn checkout() -> Observation {
        Observation {
            url: "http://127.0.0.1:1/checkout".into(),
            elements: vec![
                Element {
                    id: Some(ElementId(1)),
                    role: "textbox".into(),
                    name: "Postcode".into(),
                    ..Element::default()
                },
                Element {
                    id: Some(ElementId(2)),
                    role: "link".into(),
                    name: "Partner".into(),
                    href: Some("https://elsewhere.example/".into()),
                    ..Element::default()
                },
            ],
            ..Observation::default()
        }
    }

    /// The checkout's submission (the app tests' fixture), from its postcode field.
    fn enter_places_the_order() -> ActionEffects {
        ActionEffects {
            focus: Some(FocusedElement {
                role: "textbox".into(),
                name: "Postcode".into(),
                ..FocusedElement::default()
            }),
            ..crate::app::tests::places_the_order()
        }
    }

    fn rules(autonomy: Autonomy) -> GateRules {
        GateRules::for_start(autonomy, "http://127.0.0.1:1/", &[])
    }

    #[test]
    fn enter_in_a_harmless_field_is_risky_by_the_form_it_submits() {
        let action = Action::parse("type [1] [12345] [1]").unwrap();
        let obs = checkout();
        let p = rules(Autonomy::Guarded);
        assert_eq!(judge(&action, &obs, None, &p), Judgement::Clear);
        let Judgement::Risky(reasons) = judge(&action, &obs, Some(&enter_places_the_order()), &p)
        else {
            panic!("Enter that places an order must be risky")
        };
        assert!(
            reasons.iter().any(|r| r.contains("Place order")),
            "{reasons:?}"
        );
    }

    #[test]
    fn risks_are_named_under_every_autonomy_and_auto_refuses_leaving_the_domains() {
        let obs = checkout();
        let enter = Action::parse("type [1] [12345] [1]").unwrap();
        let effects = enter_places_the_order();
        for autonomy in [Autonomy::Manual, Autonomy::Guarded, Autonomy::Auto] {
            assert!(
                matches!(
                    judge(&enter, &obs, Some(&effects), &rules(autonomy)),
                    Judgement::Risky(_)
                ),
                "{autonomy:?}"
            );
        }
        let away = Action::Click { id: ElementId(2) };
        assert!(matches!(
            judge(&away, &obs, None, &rules(Autonomy::Guarded)),
            Judgement::Risky(_)
        ));
        assert!(matches!(
            judge(&away, &obs, None, &rules(Autonomy::Auto)),
            Judgement::Refused(_)
        ));
    }

    #[test]
    fn a_local_file_is_refused_and_a_stop_is_clear() {
        let obs = checkout();
        let p = rules(Autonomy::Manual);
        let file = Action::Goto {
            url: "file:///etc/passwd".into(),
        };
        assert!(matches!(
            judge(&file, &obs, None, &p),
            Judgement::Refused(_)
        ));
        let stop = Action::Stop {
            answer: "done".into(),
        };
        assert_eq!(judge(&stop, &obs, None, &p), Judgement::Clear);
        assert!(!reads_page(&stop) && !reads_page(&file));
        assert!(reads_page(&Action::parse("press [Enter]").unwrap()));
    }
}
