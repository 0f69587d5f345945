//! `update` without IO: messages in, effects and state out.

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

/// Three recorded steps; step 2's page is titled differently so it shows.
fn three_step_book() -> replay::ReplayIndex {
    let mut events = Vec::new();
    for step in 1..=3 {
        let mut step_events = stamped_step_events(step);
        if let PlanEvent::Observed { observation, .. } = &mut step_events[0].event {
            observation.title = format!("Page of step {step}");
        }
        events.extend(step_events);
    }
    replay::ReplayIndex::new(events)
}

#[test]
fn a_replay_steps_forward_and_back_within_the_recorded_steps() {
    let mut book = three_step_book();
    assert_eq!(book.last(), 3);
    let mut state = book.state_at(config(Autonomy::Manual), 1, None, None);
    assert!(state.config.read_only);
    assert_eq!(state.replay, Some(ReplayCursor { step: 1, last: 3 }));
    assert_eq!(
        update(&mut state, special(Key::Left)),
        Vec::new(),
        "nothing before the first step"
    );
    assert_eq!(
        update(&mut state, special(Key::Right)),
        vec![Effect::ShowStep { step: 2 }]
    );
    let mut state = book.state_at(config(Autonomy::Manual), 2, None, Some(&state));
    assert_eq!(
        state.observation.as_ref().map(|o| o.title.as_str()),
        Some("Page of step 2")
    );
    assert_eq!(state.candidates.len(), 2, "step 2's candidates, scored");
    assert_eq!(
        update(&mut state, key('<')),
        vec![Effect::ShowStep { step: 1 }]
    );
    let mut last = book.state_at(config(Autonomy::Manual), 3, None, None);
    assert_eq!(
        update(&mut last, key('>')),
        Vec::new(),
        "nothing after the last"
    );
}

#[test]
fn jumping_to_a_step_checks_the_number_in_place() {
    let mut book = three_step_book();
    let mut state = book.state_at(config(Autonomy::Manual), 1, None, None);
    update(&mut state, key('g'));
    for _ in 0..3 {
        update(&mut state, special(Key::Backspace));
    }
    type_text(&mut state, "9");
    assert!(update(&mut state, special(Key::Enter)).is_empty());
    match &state.ui.overlay {
        Some(Overlay::Editor(e)) => assert_eq!(e.error.as_deref(), Some("a step from 1 to 3")),
        other => panic!("the editor stays open with the error, got {other:?}"),
    }
    update(&mut state, special(Key::Backspace));
    type_text(&mut state, "3");
    assert_eq!(
        update(&mut state, special(Key::Enter)),
        vec![Effect::ShowStep { step: 3 }]
    );
}

#[test]
fn a_replay_keeps_the_view_and_puts_the_screenshot_on_the_shown_step() {
    let mut book = three_step_book();
    let mut state = book.state_at(config(Autonomy::Manual), 1, None, None);
    update(&mut state, key('3'));
    update(&mut state, key('v'));
    let png = picture::solid_png(8, 8, [10, 20, 30]);
    let next = book.state_at(
        config(Autonomy::Manual),
        2,
        Some(crate::domain::Screenshot { png: png.clone() }),
        Some(&state),
    );
    assert_eq!(next.ui.detail, DetailTab::Comparison);
    assert!(next.ui.screenshot);
    let shown = next
        .observation
        .as_ref()
        .and_then(|o| o.screenshot.as_ref());
    assert_eq!(shown.map(|s| s.png.len()), Some(png.len()));
}

#[test]
fn stepping_is_refused_with_a_notice_in_a_live_run() {
    let mut state = planned(Autonomy::Manual);
    assert!(update(&mut state, special(Key::Right)).is_empty());
    assert!(
        state
            .messages
            .last()
            .is_some_and(|m| m.contains("for replays"))
    );
}

#[test]
fn a_long_replay_shows_the_same_state_from_a_checkpoint_as_from_the_start() {
    let events: Vec<_> = (1..=100).flat_map(stamped_step_events).collect();
    let fresh = |step| {
        let mut book = replay::ReplayIndex::new(events.clone());
        book.state_at(config(Autonomy::Manual), step, None, None)
    };
    let (s40, s99) = (fresh(40), fresh(99));
    let mut book = replay::ReplayIndex::new(events.clone());
    // Walk to the end first, so the later views start from checkpoints.
    book.state_at(config(Autonomy::Manual), 100, None, None);
    for (step, expected) in [(40, s40), (99, s99)] {
        let png = picture::solid_png(4, 4, [9, 9, 9]);
        let got = book.state_at(
            config(Autonomy::Manual),
            step,
            Some(crate::domain::Screenshot { png }),
            None,
        );
        assert_eq!(got.step, expected.step);
        assert_eq!(got.candidates, expected.candidates);
        assert_eq!(got.chosen, expected.chosen);
        assert_eq!(got.history, expected.history);
        assert_eq!(got.phase, expected.phase);
        assert!(got.picture.is_some(), "step {step} gets its screenshot");
    }
}

#[test]
fn v_cycles_the_pane_through_plain_marked_and_hidden() {
    let mut state = State::new(config(Autonomy::Manual));
    let mut obs = observation();
    obs.screenshot = Some(crate::domain::Screenshot {
        png: picture::solid_png(8, 8, [10, 20, 30]),
    });
    obs.som_screenshot = Some(crate::domain::Screenshot {
        png: picture::solid_png(8, 8, [200, 0, 0]),
    });
    let event = PlanEvent::Observed {
        step: 1,
        observation: Box::new(obs),
    };
    update(&mut state, Msg::Plan { step: 1, event });
    let colour = |s: &State| s.picture.as_ref().map(|p| p.pixel(0, 0));
    update(&mut state, key('v'));
    assert!(state.ui.screenshot && !state.shows_marks());
    assert_eq!(colour(&state), Some([10, 20, 30]));
    update(&mut state, key('v'));
    assert!(state.ui.screenshot && state.shows_marks());
    assert_eq!(colour(&state), Some([200, 0, 0]), "the marked picture");
    update(&mut state, key('v'));
    assert!(!state.ui.screenshot);

    // A step without a marked screenshot toggles plain and hidden only.
    let mut plain = State::new(config(Autonomy::Manual));
    let event = PlanEvent::Observed {
        step: 1,
        observation: Box::new(observation()),
    };
    update(&mut plain, Msg::Plan { step: 1, event });
    update(&mut plain, key('v'));
    update(&mut plain, key('v'));
    assert!(!plain.ui.screenshot && !plain.shows_marks());
}

#[test]
fn a_replayed_step_shows_its_marked_screenshot_when_the_session_has_one() {
    let mut book = three_step_book();
    let mut state = book.state_at(
        config(Autonomy::Manual),
        1,
        Some(crate::domain::Screenshot {
            png: picture::solid_png(8, 8, [10, 20, 30]),
        }),
        None,
    );
    state.put_marked(Some(crate::domain::Screenshot {
        png: picture::solid_png(8, 8, [0, 0, 200]),
    }));
    update(&mut state, key('v'));
    update(&mut state, key('v'));
    assert!(state.shows_marks());
    // The next step keeps showing the marks, from its own marked file.
    let mut next = book.state_at(config(Autonomy::Manual), 2, None, Some(&state));
    next.put_marked(Some(crate::domain::Screenshot {
        png: picture::solid_png(8, 8, [0, 200, 0]),
    }));
    assert!(next.shows_marks());
    assert_eq!(
        next.picture.as_ref().map(|p| p.pixel(0, 0)),
        Some([0, 200, 0])
    );
}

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
