//! `update` without IO: messages in, effects and state out. The shared
//! fixtures are here with the tests of planning, deciding and editing;
//! `replaying` holds the recorded-step tests, `risky` those of picks whose
//! effects the gate weighs.

mod replaying;
mod risky;

pub use risky::{ask_with_a_hidden_order, edit_action, places_the_order};

use ratatui_textarea::{Input, Key};

use super::*;
use crate::domain::{
    Candidate, Element, ElementId, ImaginedStep, Observation, ScoreSample, TrajectoryState,
};
use crate::planner::gate::{GateRules, GateVerdict};
use crate::planner::{PlannerKind, RoleDescriptions, Settings};

pub fn config(autonomy: Autonomy) -> Config {
    Config {
        task: "Find the page of the Voltra Portable Charger".into(),
        gate: GateRules::for_start(autonomy, "http://127.0.0.1:1/", &[]),
        settings: Settings {
            planner: PlannerKind::Dreamer,
            candidates: 5,
            sims: 2,
            samples: 2,
            horizon: 1,
            ..Settings::default()
        },
        models: RoleDescriptions {
            policy: "offline".into(),
            refiner: "offline".into(),
            world_model: "offline".into(),
            reward: "offline".into(),
            judge: "offline".into(),
        },
        keymap: Keymap::default(),
        read_only: false,
    }
}

fn link(id: u32, name: &str) -> Element {
    Element {
        id: Some(ElementId(id)),
        role: "link".into(),
        name: name.into(),
        href: Some(format!("http://127.0.0.1:1/p/{id}")),
        ..Element::default()
    }
}

fn observation() -> Observation {
    Observation {
        url: "http://127.0.0.1:1/".into(),
        title: "Marketly".into(),
        elements: vec![
            link(1, "Voltra Portable Charger"),
            link(2, "Cart"),
            Element {
                role: "StaticText".into(),
                name: "Free shipping".into(),
                ..Element::default()
            },
        ],
        ..Observation::default()
    }
}

fn candidate(id: u32, count: u32) -> Candidate {
    Candidate {
        action: Action::Click { id: ElementId(id) },
        count,
        prior: f64::from(count) / 10.0,
        first_seen: id as usize,
        refined_out: false,
        trajectories: Vec::new(),
        direct_samples: Vec::new(),
    }
}

fn sample(success: bool) -> ScoreSample {
    ScoreSample {
        verdict: Some(if success {
            crate::domain::Verdict::Success
        } else {
            crate::domain::Verdict::Failure
        }),
        on_track: Some(!success),
        reasoning: "the product page is what the task asks for".into(),
        counts_zero: false,
    }
}

/// The events of one planned step: two candidates, one trajectory each, scored.
pub fn step_events(step: u32) -> Vec<PlanEvent> {
    vec![
        PlanEvent::Observed {
            step,
            observation: Box::new(observation()),
        },
        PlanEvent::Proposed {
            candidates: vec![candidate(1, 6), candidate(2, 4)],
            samples: 10,
            unreadable: 0,
        },
        PlanEvent::Imagined {
            candidate: 0,
            trajectory: 0,
            step: ImaginedStep {
                action: Some(Action::Click { id: ElementId(1) }),
                said: None,
                change: "State changes: the \"Voltra Portable Charger\" product page opens".into(),
            },
        },
        PlanEvent::Scored {
            candidate: 0,
            trajectory: Some(0),
            samples: vec![sample(true), sample(true)],
        },
        PlanEvent::Imagined {
            candidate: 1,
            trajectory: 0,
            step: ImaginedStep {
                action: Some(Action::Click { id: ElementId(2) }),
                said: None,
                change: "State changes: the cart opens, empty".into(),
            },
        },
        PlanEvent::Scored {
            candidate: 1,
            trajectory: Some(0),
            samples: vec![sample(false), sample(false)],
        },
        PlanEvent::Chosen {
            chosen: 0,
            action: Action::Click { id: ElementId(1) },
            decided_by: DecidedBy::Value,
            value: Some(1.0),
        },
    ]
}

/// `step_events(step)` stamped with their step, as the run loop sends them.
pub fn stamped_step_events(step: u32) -> Vec<crate::planner::StepEvent> {
    step_events(step)
        .into_iter()
        .map(|event| crate::planner::StepEvent { step, event })
        .collect()
}

pub fn planned(autonomy: Autonomy) -> State {
    let mut state = State::new(config(autonomy));
    for event in step_events(1) {
        assert!(update(&mut state, Msg::Plan { step: 1, event }).is_empty());
    }
    state
}

fn ask(verdict: GateVerdict) -> Msg {
    Msg::Asked {
        step: 1,
        proposed: Some(Recommendation {
            index: 0,
            decided_by: DecidedBy::Value,
            verdict,
        }),
        // Neither link submits anything: what the browser says of plain links.
        effects: vec![ActionEffects::default(); 2],
    }
}

pub fn asking(autonomy: Autonomy) -> State {
    let mut state = planned(autonomy);
    let effects = update(
        &mut state,
        ask(GateVerdict::Ask {
            reasons: vec!["manual autonomy asks before every action".into()],
        }),
    );
    assert!(effects.is_empty());
    state
}

pub fn key(c: char) -> Msg {
    Msg::Key(Input {
        key: Key::Char(c),
        ..Input::default()
    })
}

pub fn special(k: Key) -> Msg {
    Msg::Key(Input {
        key: k,
        ..Input::default()
    })
}

pub fn type_text(state: &mut State, text: &str) {
    for c in text.chars() {
        assert!(update(state, key(c)).is_empty());
    }
}

fn executes(effects: &[Effect]) -> Option<(&Action, DecidedBy)> {
    match effects {
        [
            Effect::Decider(Instruction::Decide {
                step: 1,
                decision:
                    Decision::Execute {
                        action, decided_by, ..
                    },
                ..
            }),
        ] => Some((action, *decided_by)),
        _ => None,
    }
}

#[test]
fn the_question_says_why_the_gate_asks_when_no_candidate_has_a_value() {
    let mut state = planned(Autonomy::Guarded);
    let effects = update(
        &mut state,
        ask(GateVerdict::Ask {
            reasons: vec!["world model unavailable".into()],
        }),
    );
    assert!(effects.is_empty(), "guarded waits for the person");
    assert!(
        state
            .messages
            .iter()
            .any(|m| m.contains("world model unavailable")),
        "{:?}",
        state.messages
    );
}

#[test]
fn events_build_the_candidates_sorted_by_value() {
    let state = planned(Autonomy::Manual);
    assert_eq!(state.step, 1);
    assert_eq!(state.phase, Phase::Planning);
    assert_eq!(state.candidates.len(), 2);
    assert_eq!(state.candidates[0].value(), Some(1.0));
    assert_eq!(state.candidates[1].value(), Some(0.5));
    assert_eq!(state.order(), vec![0, 1]);
    assert_eq!(
        state.candidates[0].trajectories[0].state,
        TrajectoryState::Scored
    );
    assert_eq!(state.chosen, Some((0, DecidedBy::Value)));
}

#[test]
fn approve_executes_the_selected_candidate() {
    let mut state = asking(Autonomy::Manual);
    assert_eq!(state.phase, Phase::Asking);
    let effects = update(&mut state, key('a'));
    let (action, by) = executes(&effects).expect("one execute decision");
    assert_eq!(action, &Action::Click { id: ElementId(1) });
    assert_eq!(by, DecidedBy::Human, "manual: a person approved it");
    assert_eq!(state.phase, Phase::Executing);
    assert!(
        update(&mut state, key('a')).is_empty(),
        "the question is answered once"
    );
}

#[test]
fn picking_another_candidate_is_the_persons_choice() {
    let mut state = asking(Autonomy::Manual);
    assert!(update(&mut state, key('j')).is_empty());
    assert_eq!(state.ui.selected, 1);
    let effects = update(&mut state, key('a'));
    let (action, by) = executes(&effects).expect("one execute decision");
    assert_eq!(action, &Action::Click { id: ElementId(2) });
    assert_eq!(by, DecidedBy::Human);
}

#[test]
fn nothing_is_approved_while_the_planner_works() {
    let mut state = planned(Autonomy::Manual);
    assert!(update(&mut state, key('a')).is_empty());
    assert!(update(&mut state, key('x')).is_empty());
    assert!(state.messages.last().unwrap().contains("still working"));
}

#[test]
fn an_override_with_a_bad_action_shows_the_error_and_executes_nothing() {
    let mut state = asking(Autonomy::Manual);
    assert!(update(&mut state, key('e')).is_empty());
    let Some(Overlay::Editor(editor)) = &state.ui.overlay else {
        panic!("the editor is open");
    };
    assert_eq!(editor.value(), "click [1]", "prefilled with the selection");
    for _ in 0..9 {
        update(&mut state, special(Key::Backspace));
    }
    type_text(&mut state, "clik [2]");
    assert!(update(&mut state, special(Key::Enter)).is_empty());
    let Some(Overlay::Editor(editor)) = &state.ui.overlay else {
        panic!("the editor stays open");
    };
    let error = editor.error.as_deref().expect("an error in place");
    assert!(error.contains("unknown action `clik`"), "{error}");
    assert_eq!(state.phase, Phase::Asking, "nothing executed");

    // Fixing the text is accepted.
    for _ in 0..8 {
        update(&mut state, special(Key::Backspace));
    }
    type_text(&mut state, "type [1] [voltra] [1]");
    // No candidate types there: the browser is asked what it triggers first.
    let effects = update(&mut state, special(Key::Enter));
    let [
        Effect::Decider(Instruction::Assess {
            step: 1,
            ticket,
            action,
            // An edit is no candidate, even one that reads like one.
            candidate: None,
        }),
    ] = effects.as_slice()
    else {
        panic!("the edit's effects are asked for: {effects:?}")
    };
    assert_eq!(action.to_string(), "type [1] [voltra] [1]");
    assert_eq!(state.phase, Phase::Checking);
    let effects = update(
        &mut state,
        Msg::Assessed {
            step: 1,
            ticket: *ticket,
            effects: ActionEffects::default(),
        },
    );
    let (action, by) = executes(&effects).expect("the edited action");
    assert_eq!(action.to_string(), "type [1] [voltra] [1]");
    assert_eq!(by, DecidedBy::Human);
    assert!(state.ui.overlay.is_none());
}

#[test]
fn expand_asks_the_decider_and_waits_for_it() {
    let mut state = asking(Autonomy::Manual);
    let effects = update(&mut state, key('x'));
    assert_eq!(
        effects,
        vec![Effect::Decider(Instruction::Expand {
            step: 1,
            only: Some(0)
        })]
    );
    assert_eq!(state.phase, Phase::Expanding);
    assert!(state.busy());
    assert!(
        update(&mut state, key('x')).is_empty(),
        "one expansion at a time"
    );
    // The deeper step streams in as events, then the decider is done.
    let deeper = PlanEvent::Imagined {
        candidate: 0,
        trajectory: 0,
        step: ImaginedStep {
            action: Some(Action::Stop {
                answer: "found".into(),
            }),
            said: None,
            change: String::new(),
        },
    };
    update(
        &mut state,
        Msg::Plan {
            step: 1,
            event: deeper,
        },
    );
    assert_eq!(state.candidates[0].trajectories[0].steps.len(), 2);
    update(
        &mut state,
        Msg::WorkDone {
            step: 1,
            proposed: None,
        },
    );
    assert_eq!(state.phase, Phase::Asking);
    assert_eq!(
        update(&mut state, key('X')),
        vec![Effect::Decider(Instruction::Expand {
            step: 1,
            only: None
        })]
    );
}

#[test]
fn resimulate_asks_for_more_samples() {
    let mut state = asking(Autonomy::Manual);
    assert_eq!(
        update(&mut state, key('R')),
        vec![Effect::Decider(Instruction::Resimulate {
            step: 1,
            only: None,
            samples: 2
        })]
    );
    assert_eq!(state.phase, Phase::Resimulating);
}

#[test]
fn a_decision_during_expansion_cancels_it() {
    let mut state = asking(Autonomy::Manual);
    update(&mut state, key('x'));
    let effects = update(&mut state, key('s'));
    assert!(matches!(
        effects.as_slice(),
        [Effect::Decider(Instruction::Decide {
            step: 1,
            decision: Decision::Skip { task: None, .. },
            candidate: None,
        })]
    ));
}

#[test]
fn quitting_while_calls_run_asks_once_then_cancels() {
    let mut state = planned(Autonomy::Manual);
    assert!(state.busy());
    assert!(update(&mut state, key('q')).is_empty());
    assert!(matches!(state.ui.overlay, Some(Overlay::ConfirmQuit)));
    assert_eq!(update(&mut state, key('q')), vec![Effect::Quit]);

    // Any other key stays.
    let mut state = planned(Autonomy::Manual);
    update(&mut state, key('q'));
    assert!(update(&mut state, key('n')).is_empty());
    assert!(state.ui.overlay.is_none());
}

#[test]
fn quitting_at_a_question_halts_the_run_first() {
    let mut state = asking(Autonomy::Manual);
    let effects = update(&mut state, key('q'));
    assert!(matches!(
        effects.as_slice(),
        [
            Effect::Decider(Instruction::Decide {
                decision: Decision::Halt {
                    status: HaltStatus::Quit,
                    ..
                },
                ..
            }),
            Effect::Quit
        ]
    ));
}

#[test]
fn results_of_an_older_step_are_dropped() {
    let mut state = planned(Autonomy::Manual);
    let next = step_events(2);
    update(
        &mut state,
        Msg::Plan {
            step: 2,
            event: next[0].clone(),
        },
    );
    assert_eq!(state.step, 2);
    assert!(state.candidates.is_empty());
    // A late score and a late question from step 1.
    for event in step_events(1).into_iter().skip(1) {
        update(&mut state, Msg::Plan { step: 1, event });
    }
    assert!(state.candidates.is_empty(), "step 1 results dropped");
    assert!(
        update(
            &mut state,
            ask(GateVerdict::Ask {
                reasons: Vec::new()
            })
        )
        .is_empty()
    );
    assert_eq!(state.phase, Phase::Planning);
    assert!(state.asking.is_none());
}

#[test]
fn guarded_executes_what_the_gate_lets_through_unless_paused() {
    let mut state = planned(Autonomy::Guarded);
    let effects = update(&mut state, ask(GateVerdict::Execute));
    let (action, by) = executes(&effects).expect("executed without asking");
    assert_eq!(action, &Action::Click { id: ElementId(1) });
    assert_eq!(by, DecidedBy::Value, "the planner decided");

    let mut state = planned(Autonomy::Guarded);
    update(&mut state, key('p'));
    assert!(state.paused);
    assert!(update(&mut state, ask(GateVerdict::Execute)).is_empty());
    assert_eq!(state.phase, Phase::Asking, "paused: the person decides");
    // Resuming hands the question back to the gate.
    let effects = update(&mut state, key('p'));
    assert!(executes(&effects).is_some());
}

#[test]
fn a_refused_proposal_is_shown_and_another_is_picked() {
    let mut state = planned(Autonomy::Guarded);
    let effects = update(
        &mut state,
        ask(GateVerdict::Refuse {
            reason: "`file:///etc/passwd` is a local file".into(),
        }),
    );
    assert!(effects.is_empty());
    assert!(state.messages.last().unwrap().contains("refuses"));
    update(&mut state, key('j'));
    assert!(executes(&update(&mut state, key('a'))).is_some());
}

#[test]
fn stop_with_an_answer_and_edit_the_task() {
    let mut state = asking(Autonomy::Manual);
    update(&mut state, key('S'));
    type_text(&mut state, "it costs $63.99");
    let effects = update(&mut state, special(Key::Enter));
    let (action, _) = executes(&effects).expect("a stop");
    assert_eq!(
        action,
        &Action::Stop {
            answer: "it costs $63.99".into()
        }
    );

    let mut state = asking(Autonomy::Manual);
    update(&mut state, key('t'));
    type_text(&mut state, " quickly");
    let effects = update(&mut state, special(Key::Enter));
    assert!(matches!(
        effects.as_slice(),
        [Effect::Decider(Instruction::Decide { decision: Decision::Skip { task: Some(t), .. }, .. })] if t.ends_with("Charger quickly")
    ));
}

#[test]
fn the_filter_narrows_the_elements_as_it_is_typed() {
    let mut state = planned(Autonomy::Manual);
    assert_eq!(state.ui.filtered.len(), 3);
    update(&mut state, key('/'));
    type_text(&mut state, "cart");
    assert_eq!(state.ui.filtered, vec![1]);
    update(&mut state, special(Key::Esc));
    assert_eq!(state.ui.filtered.len(), 3, "esc clears the filter");
}

#[test]
fn a_recorded_run_replays_into_the_same_state() {
    let live = planned(Autonomy::Manual);
    let replayed = State::from_events(config(Autonomy::Manual), stamped_step_events(1));
    assert_eq!(replayed.candidates, live.candidates);
    assert_eq!(replayed.chosen, live.chosen);
    let mut replayed = replayed;
    assert!(update(&mut replayed, key('a')).is_empty(), "read-only");
}

#[test]
fn the_spinner_turns_only_while_calls_run() {
    let mut state = planned(Autonomy::Manual);
    update(&mut state, Msg::Tick);
    assert_eq!(state.ui.tick, 1);
    let mut state = asking(Autonomy::Manual);
    update(&mut state, Msg::Tick);
    assert_eq!(state.ui.tick, 0);
}

#[test]
fn a_click_selects_the_candidate_under_the_mouse() {
    let mut state = asking(Autonomy::Manual);
    let areas = layout::areas(&state);
    // Border, column header, then rows in value order.
    update(
        &mut state,
        Msg::Mouse {
            kind: MouseKind::Click,
            column: areas.candidates.x + 3,
            row: areas.candidates.y + 3,
        },
    );
    assert_eq!(state.ui.selected, 1);
    assert_eq!(state.ui.focus, Pane::Candidates);
}

/// A step whose proposals could not be read is planned again on the same
/// page, with no new `Observed`: the next step's question must still be
/// taken, not held for a page that never comes (the run would wait on it).
#[test]
fn a_question_after_an_unreadable_step_on_the_same_page_is_taken() {
    let mut state = State::new(config(Autonomy::Guarded));
    let observed = step_events(1).remove(0);
    update(
        &mut state,
        Msg::Plan {
            step: 1,
            event: observed,
        },
    );
    let unreadable = PlanEvent::Proposed {
        candidates: Vec::new(),
        samples: 10,
        unreadable: 10,
    };
    update(
        &mut state,
        Msg::Plan {
            step: 1,
            event: unreadable,
        },
    );
    // Step 2 plans on the same page: its events, then its question.
    for event in step_events(2).into_iter().skip(1) {
        update(&mut state, Msg::Plan { step: 2, event });
    }
    assert_eq!(state.step, 2, "the step's planning starts it");
    assert_eq!(state.candidates.len(), 2, "{:?}", state.candidates);
    let Msg::Asked {
        proposed, effects, ..
    } = ask(GateVerdict::Execute)
    else {
        panic!("a question")
    };
    let out = update(
        &mut state,
        Msg::Asked {
            step: 2,
            proposed,
            effects,
        },
    );
    assert!(
        matches!(
            out.as_slice(),
            [Effect::Decider(Instruction::Decide { step: 2, .. })]
        ),
        "guarded lets the gate's yes through at once: {out:?}"
    );
}
