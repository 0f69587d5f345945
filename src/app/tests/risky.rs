//! Picks whose effects the gate weighs: risky candidates, edits and
//! blind steps wait for the person's yes.

use super::*;

/// What the browser says of Enter or a click that submits the checkout form.
pub fn places_the_order() -> ActionEffects {
    use crate::domain::effects::FormEffects;
    ActionEffects {
        form: Some(FormEffects {
            method: "post".into(),
            action: "http://127.0.0.1:1/checkout/place".into(),
            submit_controls: vec!["Place order".into()],
            ..FormEffects::default()
        }),
        submits: true,
        submitter: Some("Place order".into()),
        ..ActionEffects::default()
    }
}

/// A question about the planned step whose second candidate (`click [2]`,
/// labelled "Cart") submits the checkout form.
pub fn ask_with_a_hidden_order(verdict: GateVerdict) -> Msg {
    let Msg::Asked { step, proposed, .. } = ask(verdict) else {
        unreachable!("ask builds a question")
    };
    Msg::Asked {
        step,
        proposed,
        effects: vec![ActionEffects::default(), places_the_order()],
    }
}

/// Opens the override editor, replaces its text with `action` and submits it.
pub fn edit_action(state: &mut State, action: &str) -> Vec<Effect> {
    assert!(update(state, key('e')).is_empty());
    for _ in 0..40 {
        update(state, special(Key::Backspace));
    }
    type_text(state, action);
    update(state, special(Key::Enter))
}

fn assess_asked(effects: &[Effect]) -> u32 {
    match effects {
        [
            Effect::Decider(Instruction::Assess {
                step: 1, ticket, ..
            }),
        ] => *ticket,
        _ => panic!("the browser is asked what the pick triggers: {effects:?}"),
    }
}

#[test]
fn every_candidate_is_flagged_by_what_its_action_triggers() {
    let mut state = planned(Autonomy::Guarded);
    assert!(
        state.judgements.iter().all(Judgement::is_clear),
        "by their labels both links are harmless"
    );
    update(&mut state, ask_with_a_hidden_order(GateVerdict::Execute));
    let Judgement::Risky(reasons) = &state.judgements[1] else {
        panic!("the cart link submits the order: {:?}", state.judgements)
    };
    assert!(
        reasons.iter().any(|r| r.contains("Place order")),
        "{reasons:?}"
    );
    assert!(state.judgements[0].is_clear());
}

#[test]
fn approving_another_risky_candidate_waits_for_a_yes() {
    let mut state = planned(Autonomy::Manual);
    update(
        &mut state,
        ask_with_a_hidden_order(GateVerdict::Ask {
            reasons: vec!["manual autonomy asks before every action".into()],
        }),
    );
    update(&mut state, key('j'));
    assert!(
        update(&mut state, key('a')).is_empty(),
        "nothing executed yet"
    );
    let Some(Overlay::ConfirmPick(confirm)) = &state.ui.overlay else {
        panic!("the person is asked to confirm")
    };
    assert!(
        confirm.reasons[0].contains("Place order"),
        "{:?}",
        confirm.reasons
    );
    let effects = update(&mut state, key('y'));
    let (action, by) = executes(&effects).expect("executed after the yes");
    assert_eq!(action, &Action::Click { id: ElementId(2) });
    assert_eq!(by, DecidedBy::Human);
    let [
        Effect::Decider(Instruction::Decide {
            decision: Decision::Execute { reason, .. },
            candidate: Some(picked),
            ..
        }),
    ] = effects.as_slice()
    else {
        panic!("the pick names its candidate: {effects:?}")
    };
    // The index, not the (maybe masked) text, says which action is meant.
    assert_eq!(
        state.candidates[*picked].action,
        Action::Click { id: ElementId(2) }
    );
    assert!(
        reason.contains("confirming") && reason.contains("Place order"),
        "{reason}"
    );
}

/// Enter approves a candidate, so a doubled Enter (or a repeating key) must
/// not also say yes to the risky pick it opened.
#[test]
fn enter_does_not_confirm_a_risky_pick() {
    let mut state = planned(Autonomy::Manual);
    update(
        &mut state,
        ask_with_a_hidden_order(GateVerdict::Ask {
            reasons: vec!["manual autonomy asks before every action".into()],
        }),
    );
    update(&mut state, key('j'));
    assert!(update(&mut state, special(Key::Enter)).is_empty());
    assert!(matches!(state.ui.overlay, Some(Overlay::ConfirmPick(_))));
    assert!(
        update(&mut state, special(Key::Enter)).is_empty(),
        "a second Enter executes nothing"
    );
    assert!(state.ui.overlay.is_none(), "back to the question");
    assert_eq!(state.phase, Phase::Asking);
}

#[test]
fn a_risky_edit_is_executed_only_after_the_persons_yes() {
    let mut state = asking(Autonomy::Guarded);
    let ticket = assess_asked(&edit_action(&mut state, "type [1] [12345] [1]"));
    assert_eq!(state.phase, Phase::Checking);
    // An answer for an earlier pick is not this pick's.
    let stale = Msg::Assessed {
        step: 1,
        ticket: ticket + 7,
        effects: ActionEffects::default(),
    };
    assert!(update(&mut state, stale).is_empty());
    assert_eq!(state.phase, Phase::Checking);
    let answer = |ticket| Msg::Assessed {
        step: 1,
        ticket,
        effects: places_the_order(),
    };
    assert!(update(&mut state, answer(ticket)).is_empty());
    assert_eq!(state.phase, Phase::Asking, "still the person's question");
    assert!(matches!(state.ui.overlay, Some(Overlay::ConfirmPick(_))));
    // Any other key than yes: nothing executed, the person chooses again.
    assert!(update(&mut state, key('n')).is_empty());
    assert!(state.ui.overlay.is_none());
    assert!(state.messages.last().unwrap().contains("choose again"));

    let ticket = assess_asked(&edit_action(&mut state, "type [1] [12345] [1]"));
    update(&mut state, answer(ticket));
    let effects = update(&mut state, key('y'));
    let (action, by) = executes(&effects).expect("executed after the yes");
    assert_eq!(action.to_string(), "type [1] [12345] [1]");
    assert_eq!(by, DecidedBy::Human);
}

#[test]
fn an_edit_the_effects_refuse_stays_in_the_question_and_the_person_picks_again() {
    let mut state = asking(Autonomy::Guarded);
    let ticket = assess_asked(&edit_action(&mut state, "press [Enter]"));
    let to_script = ActionEffects {
        navigates_to: Some("javascript:alert(1)".into()),
        ..ActionEffects::default()
    };
    let effects = update(
        &mut state,
        Msg::Assessed {
            step: 1,
            ticket,
            effects: to_script,
        },
    );
    assert!(effects.is_empty(), "no decision: the run would end on it");
    assert_eq!(state.phase, Phase::Asking);
    let Some(Overlay::Editor(editor)) = &state.ui.overlay else {
        panic!("the editor opens again to correct the action")
    };
    assert_eq!(editor.value(), "press [Enter]");
    let error = editor.error.as_deref().unwrap_or_default();
    assert!(
        error.contains("refused") && error.contains("javascript:"),
        "{error}"
    );
    assert!(state.messages.last().unwrap().contains("refused"));
    // The person leaves the editor and approves a candidate instead.
    update(&mut state, special(Key::Esc));
    let effects = update(&mut state, key('a'));
    let (action, _) = executes(&effects).expect("another pick");
    assert_eq!(action, &Action::Click { id: ElementId(1) });
}

/// The step of `planned`, but no trajectory got a score: nothing has a value.
fn planned_blind(autonomy: Autonomy) -> State {
    let mut state = State::new(config(autonomy));
    let events = step_events(1)
        .into_iter()
        .filter(|e| !matches!(e, PlanEvent::Scored { .. }))
        .map(|e| match e {
            // With no value the planner goes by the prior (`plan::choose`).
            PlanEvent::Chosen { chosen, action, .. } => PlanEvent::Chosen {
                chosen,
                action,
                decided_by: DecidedBy::Prior,
                value: None,
            },
            other => other,
        });
    for event in events {
        update(&mut state, Msg::Plan { step: 1, event });
    }
    assert!(state.candidates.iter().all(|c| c.value().is_none()));
    state
}

fn ask_blind(verdict: GateVerdict) -> Msg {
    Msg::Asked {
        step: 1,
        proposed: Some(Recommendation {
            index: 0,
            decided_by: DecidedBy::Prior,
            verdict,
        }),
        effects: vec![ActionEffects::default(); 2],
    }
}

#[test]
fn a_persons_yes_to_a_step_with_no_value_is_decided_by_the_person() {
    let mut state = planned_blind(Autonomy::Guarded);
    let asked = ask_blind(GateVerdict::Ask {
        reasons: vec!["reward model unavailable".into()],
    });
    assert!(update(&mut state, asked).is_empty(), "guarded asks");
    let effects = update(&mut state, key('a'));
    let (_, by) = executes(&effects).expect("approved");
    assert_eq!(by, DecidedBy::Human, "not a blind step: a person decided");
    let [
        Effect::Decider(Instruction::Decide {
            decision: Decision::Execute { reason, .. },
            ..
        }),
    ] = effects.as_slice()
    else {
        unreachable!()
    };
    assert!(reason.contains("no value"), "{reason}");

    // Auto acts on the prior alone: that stays the prior's (a blind step).
    let mut state = planned_blind(Autonomy::Auto);
    let effects = update(&mut state, ask_blind(GateVerdict::Execute));
    assert_eq!(executes(&effects).map(|e| e.1), Some(DecidedBy::Prior));
}

#[test]
fn picking_a_refined_out_candidate_asks_the_browser_first() {
    let mut state = asking(Autonomy::Manual);
    update(
        &mut state,
        Msg::Plan {
            step: 1,
            event: PlanEvent::Refined {
                kept: vec![0],
                readable: true,
            },
        },
    );
    update(&mut state, key('j'));
    assert_eq!(state.ui.selected, 1);
    // Its effects in the question are "nothing known", not what it triggers.
    let ticket = assess_asked(&update(&mut state, key('a')));
    let effects = update(
        &mut state,
        Msg::Assessed {
            step: 1,
            ticket,
            effects: places_the_order(),
        },
    );
    assert!(effects.is_empty());
    assert!(matches!(state.ui.overlay, Some(Overlay::ConfirmPick(_))));
}
