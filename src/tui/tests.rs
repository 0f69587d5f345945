//! Whole-screen snapshots on ratatui's TestBackend, as gitui tests its UI: each
//! screen is built from events and keys only, and the spinner frame comes
//! from the state, so nothing depends on the clock.

use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui_textarea::Key;

use super::highlight::Highlighter;
use super::theme::Theme;
use super::view::{ViewContext, render};
use crate::app::tests::{asking, key, planned, special, step_events, type_text};
use crate::app::{Msg, State, update};
use crate::domain::diff::ObservationDiff;
use crate::domain::{Action, ElementId, ImaginedStep};
use crate::planner::gate::Autonomy;
use crate::planner::remote_decider::Instruction;
use crate::planner::report::Comparison;
use crate::planner::{CallRecord, PlanEvent};

fn screen(state: &State, width: u16, height: u16) -> TestBackend {
    let mut state = state.clone();
    update(&mut state, Msg::Resize { width, height });
    let theme = Theme::default();
    let highlighter = Highlighter::plain();
    let look = ViewContext {
        theme: &theme,
        highlighter: &highlighter,
        images: false,
    };
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    terminal.draw(|f| render(f, &state, &look)).unwrap();
    terminal.backend().clone()
}

fn apply(state: &mut State, step: u32, event: PlanEvent) {
    update(state, Msg::Plan { step, event });
}

#[test]
fn planning_in_progress() {
    let mut state = State::new(crate::app::tests::config(Autonomy::Manual));
    for event in step_events(1).into_iter().take(3) {
        apply(&mut state, 1, event);
    }
    update(&mut state, Msg::Tick);
    update(&mut state, Msg::Tick);
    insta::assert_snapshot!(screen(&state, 120, 40));
}

#[test]
fn scored_candidates_waiting_for_the_person() {
    insta::assert_snapshot!(screen(&asking(Autonomy::Manual), 120, 40));
}

#[test]
fn scored_candidates_at_80_by_24() {
    insta::assert_snapshot!(screen(&asking(Autonomy::Manual), 80, 24));
}

#[test]
fn a_trajectory_tree_two_imagined_steps_deep() {
    let mut state = asking(Autonomy::Manual);
    update(&mut state, key('x'));
    apply(
        &mut state,
        1,
        PlanEvent::Imagined {
            candidate: 0,
            trajectory: 0,
            step: ImaginedStep {
                action: Some(Action::Click { id: ElementId(7) }),
                said: None,
                change: "State changes: \"Add to cart\" is pressed and the cart shows 1 item"
                    .into(),
            },
        },
    );
    update(
        &mut state,
        Msg::WorkDone {
            step: 1,
            proposed: None,
        },
    );
    update(&mut state, special(Key::Tab));
    update(&mut state, special(Key::Tab));
    insta::assert_snapshot!(screen(&state, 100, 32));
}

#[test]
fn the_override_editor_shows_a_bad_action_in_place() {
    let mut state = asking(Autonomy::Manual);
    update(&mut state, key('e'));
    for _ in 0..9 {
        update(&mut state, special(Key::Backspace));
    }
    type_text(&mut state, "click [x]");
    update(&mut state, special(Key::Enter));
    insta::assert_snapshot!(screen(&state, 120, 40));
}

#[test]
fn predicted_versus_actual_with_likely_hallucinations() {
    let mut state = planned(Autonomy::Manual);
    let mut next = step_events(2);
    apply(&mut state, 2, next.remove(0));
    // Stamped with the step it compares, as the run loop sends it.
    apply(
        &mut state,
        1,
        PlanEvent::Compared {
            comparison: Comparison {
                predicted: vec![
                    "State changes: the \"Voltra Portable Charger\" page opens with \"Buy now\""
                        .into(),
                    "State changes: the \"Voltra Portable Charger\" page opens with \"Buy now\""
                        .into(),
                ],
                actual: ObservationDiff {
                    url: Some((
                        "http://127.0.0.1:1/".into(),
                        "http://127.0.0.1:1/product/1001".into(),
                    )),
                    title: None,
                    added: vec!["[button] [Add to cart]".into()],
                    removed: vec!["[link] [Cart]".into()],
                    changed: Vec::new(),
                },
                unsupported: vec!["Buy now".into()],
            },
        },
    );
    update(&mut state, key('3'));
    insta::assert_snapshot!(screen(&state, 120, 40));
}

#[test]
fn a_model_call_prompt_and_response() {
    let mut state = asking(Autonomy::Manual);
    apply(
        &mut state,
        1,
        PlanEvent::Call {
            call: CallRecord {
                role: "reward".into(),
                model: "gpt-4o".into(),
                prompt: "# Task\nFind the page of the Voltra Portable Charger\n\n## Imagined trajectory\n1. `click [1]`".into(),
                responses: vec!["Thoughts: the product page opens.\nStatus: \"success\"\nOn the right track to success: \"yes\"".into()],
                input_tokens: 1200,
                output_tokens: 40,
                cost_usd: Some(0.0034),
                requests: 1,
                images: 1,
                prompt_chars: 0,
                latency_ms: 850,
                error: None,
            },
        },
    );
    update(&mut state, key('2'));
    let theme = Theme::default();
    // The real highlighter: colours change, the text does not.
    let highlighter = Highlighter::new(theme.syntax.as_deref());
    let look = ViewContext {
        theme: &theme,
        highlighter: &highlighter,
        images: false,
    };
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    update(
        &mut state,
        Msg::Resize {
            width: 120,
            height: 40,
        },
    );
    terminal.draw(|f| render(f, &state, &look)).unwrap();
    insta::assert_snapshot!(terminal.backend());
}

#[test]
fn help_is_generated_from_the_keymap() {
    let mut state = asking(Autonomy::Manual);
    update(&mut state, key('?'));
    insta::assert_snapshot!(screen(&state, 120, 40));
    insta::assert_snapshot!("help_at_80_by_24", screen(&state, 80, 24));
}

#[test]
fn the_screenshot_pane_and_no_color() {
    let mut state = State::new(crate::app::tests::config(Autonomy::Manual));
    let mut events = step_events(1);
    if let PlanEvent::Observed { observation, .. } = &mut events[0] {
        observation.screenshot = Some(crate::domain::Screenshot {
            png: crate::app::picture::solid_png(64, 36, [200, 10, 10]),
        });
    }
    for event in events {
        apply(&mut state, 1, event);
    }
    assert!(state.picture.is_some());
    update(&mut state, key('v'));
    let backend = screen(&state, 80, 24);
    let cell = &backend.buffer()[(2, 5)];
    assert_eq!(cell.symbol(), "▀");
    assert_eq!(cell.fg, ratatui::style::Color::Rgb(200, 10, 10));

    // A terminal that shows images gets the pane blank, for the image.
    let theme = Theme::default();
    let highlighter = Highlighter::plain();
    let look = ViewContext {
        theme: &theme,
        highlighter: &highlighter,
        images: true,
    };
    let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
    update(
        &mut state,
        Msg::Resize {
            width: 80,
            height: 24,
        },
    );
    terminal.draw(|f| render(f, &state, &look)).unwrap();
    assert_eq!(terminal.backend().buffer()[(2, 5)].symbol(), " ");

    // NO_COLOR: the plain theme shows no picture and sets no colour.
    let theme = Theme::plain();
    let highlighter = Highlighter::plain();
    let look = ViewContext {
        theme: &theme,
        highlighter: &highlighter,
        images: false,
    };
    let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
    update(
        &mut state,
        Msg::Resize {
            width: 80,
            height: 24,
        },
    );
    terminal.draw(|f| render(f, &state, &look)).unwrap();
    let buf = terminal.backend().buffer();
    assert!(
        buf.content()
            .iter()
            .all(|c| !matches!(c.fg, ratatui::style::Color::Rgb(..)))
    );
}

#[test]
fn every_size_down_to_80_by_24_renders_without_panicking() {
    let state = asking(Autonomy::Manual);
    for (w, h) in [
        (80, 24),
        (81, 25),
        (100, 30),
        (200, 60),
        (40, 12),
        (10, 5),
        (1, 1),
    ] {
        let _ = screen(&state, w, h);
    }
}

#[test]
fn a_replayed_step_shows_where_it_is_in_the_session() {
    let mut events = Vec::new();
    for step in 1..=3 {
        events.extend(crate::app::tests::stamped_step_events(step));
    }
    let mut book = crate::app::replay::ReplayIndex::new(events);
    let state = book.state_at(crate::app::tests::config(Autonomy::Manual), 2, None, None);
    insta::assert_snapshot!(screen(&state, 120, 40));
}

/// The inspector shows what the journal writes: a password typed into a
/// password field is masked in the state, and a person approving the masked
/// candidate still executes the real action.
#[test]
fn the_inspector_gets_events_masked_and_a_pick_back_unmasked() {
    use crate::planner::decide::Decision;
    use crate::session::mask::Masker;
    let masker = Masker::new();
    let mut tagger = super::Tagger {
        record: None,
        masker: masker.clone(),
        originals: Default::default(),
    };
    let observed: PlanEvent = serde_json::from_value(serde_json::json!({
        "kind": "observed", "step": 1,
        "observation": {"url": "http://u:pw@127.0.0.1/signin", "title": "Sign in", "tabs": [],
            "scroll": {"x": 0.0, "y": 0.0, "viewport_width": 0.0, "viewport_height": 0.0,
                       "page_width": 0.0, "page_height": 0.0},
            "elements": [{"id": 5, "role": "textbox", "name": "Password", "input_type": "password",
                          "bbox": {"x": 0.0, "y": 0.0, "width": 1.0, "height": 1.0}}]}
    }))
    .expect("an observation event");
    let Msg::Plan {
        event: PlanEvent::Observed { observation, .. },
        ..
    } = tagger.tag(crate::planner::StepEvent {
        step: 1,
        event: observed,
    })
    else {
        panic!("an observation stays one");
    };
    assert_eq!(observation.url, "http://********@127.0.0.1/signin");
    let typed = Action::Type {
        id: ElementId(5),
        text: "hunter22-pw".into(),
        enter: true,
    };
    let proposed: PlanEvent = serde_json::from_value(serde_json::json!({
        "kind": "proposed", "samples": 1, "unreadable": 0,
        "candidates": [{"action": typed.to_string(), "count": 1, "prior": 1.0, "first_seen": 0}]
    }))
    .expect("a proposal event");
    let Msg::Plan {
        event: PlanEvent::Proposed { candidates, .. },
        ..
    } = tagger.tag(crate::planner::StepEvent {
        step: 1,
        event: proposed,
    })
    else {
        panic!("a proposal stays one");
    };
    assert_eq!(candidates[0].action.to_string(), "type [5] [********] [1]");
    let Decision::Execute { action, .. } = tagger.unmask(
        1,
        Some(0),
        Decision::Execute {
            action: candidates[0].action.clone(),
            decided_by: crate::domain::DecidedBy::Human,
            reason: "approved".into(),
        },
    ) else {
        panic!("still an execution");
    };
    assert_eq!(action, typed, "the real password is typed");
    // An edit that reads like the masked candidate is taken as written.
    let edited = tagger.unmask_action(1, None, candidates[0].action.clone());
    assert_eq!(edited, candidates[0].action);
}

/// Two candidates typing different passwords into one field read the same
/// masked; approving one executes that one, not whichever was seen last.
#[test]
fn two_candidates_that_mask_alike_are_unmasked_by_their_index() {
    use crate::session::mask::Masker;
    let mut tagger = super::Tagger {
        record: None,
        masker: Masker::new(),
        originals: Default::default(),
    };
    let observed: PlanEvent = serde_json::from_value(serde_json::json!({
        "kind": "observed", "step": 3,
        "observation": {"url": "http://127.0.0.1/signin", "title": "Sign in", "tabs": [],
            "scroll": {"x": 0.0, "y": 0.0, "viewport_width": 0.0, "viewport_height": 0.0,
                       "page_width": 0.0, "page_height": 0.0},
            "elements": [{"id": 5, "role": "textbox", "name": "Password", "input_type": "password",
                          "bbox": {"x": 0.0, "y": 0.0, "width": 1.0, "height": 1.0}}]}
    }))
    .expect("an observation event");
    tagger.tag(crate::planner::StepEvent {
        step: 3,
        event: observed,
    });
    let typing = |pw: &str| Action::Type {
        id: ElementId(5),
        text: pw.into(),
        enter: true,
    };
    let (first, second) = (typing("first-secret-1"), typing("second-secret-2"));
    let proposed: PlanEvent = serde_json::from_value(serde_json::json!({
        "kind": "proposed", "samples": 2, "unreadable": 0,
        "candidates": [
            {"action": first.to_string(), "count": 1, "prior": 0.5, "first_seen": 0},
            {"action": second.to_string(), "count": 1, "prior": 0.5, "first_seen": 1}]
    }))
    .expect("a proposal event");
    let Msg::Plan {
        event: PlanEvent::Proposed { candidates, .. },
        ..
    } = tagger.tag(crate::planner::StepEvent {
        step: 3,
        event: proposed,
    })
    else {
        panic!("a proposal stays one");
    };
    assert_eq!(
        candidates[0].action, candidates[1].action,
        "both read the same"
    );
    let shown = candidates[0].action.clone();
    assert_eq!(tagger.unmask_action(3, Some(0), shown.clone()), first);
    assert_eq!(tagger.unmask_action(3, Some(1), shown.clone()), second);
    // A pick of another step's proposal is not this one's candidate.
    assert_eq!(tagger.unmask_action(2, Some(1), shown.clone()), shown);
}

/// A call that failed after its retries says so, with its requests and error.
#[test]
fn a_failed_model_call_is_shown_failed_with_its_requests() {
    let mut state = asking(Autonomy::Manual);
    apply(
        &mut state,
        1,
        PlanEvent::Call {
            call: CallRecord {
                role: "world_model".into(),
                model: "openai:scripted".into(),
                prompt: "# Task\npredict".into(),
                requests: 3,
                error: Some(
                    "world_model: http://x/v1 answered 0 choices where 3 were asked for".into(),
                ),
                ..CallRecord::default()
            },
        },
    );
    update(&mut state, key('2'));
    let theme = Theme::default();
    let highlighter = Highlighter::new(theme.syntax.as_deref());
    let look = ViewContext {
        theme: &theme,
        highlighter: &highlighter,
        images: false,
    };
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
    update(
        &mut state,
        Msg::Resize {
            width: 120,
            height: 40,
        },
    );
    terminal.draw(|f| render(f, &state, &look)).unwrap();
    let screen = terminal.backend().to_string();
    assert!(
        screen.contains("FAILED after 3 requests: world_model: http://x/v1 answered 0 choices"),
        "{screen}"
    );
}

#[test]
fn a_candidate_flagged_by_what_it_triggers_shows_why() {
    use crate::app::tests::ask_with_a_hidden_order;
    use crate::planner::gate::GateVerdict;
    let mut state = planned(Autonomy::Manual);
    update(
        &mut state,
        ask_with_a_hidden_order(GateVerdict::Ask {
            reasons: vec!["manual autonomy asks before every action".into()],
        }),
    );
    update(&mut state, key('j'));
    insta::assert_snapshot!(screen(&state, 120, 40));
}

#[test]
fn a_risky_edit_asks_for_a_yes() {
    use crate::app::tests::{edit_action, places_the_order};
    let mut state = asking(Autonomy::Guarded);
    let effects = edit_action(&mut state, "type [1] [12345] [1]");
    let [crate::app::Effect::Decider(Instruction::Assess { ticket, .. })] = effects.as_slice()
    else {
        panic!("{effects:?}")
    };
    update(
        &mut state,
        Msg::Assessed {
            step: 1,
            ticket: *ticket,
            effects: places_the_order(),
        },
    );
    insta::assert_snapshot!(screen(&state, 100, 32));
}

#[test]
fn a_refused_edit_opens_again_with_the_reason() {
    use crate::app::tests::edit_action;
    use crate::domain::ActionEffects;
    let mut state = asking(Autonomy::Guarded);
    let effects = edit_action(&mut state, "press [Enter]");
    let [crate::app::Effect::Decider(Instruction::Assess { ticket, .. })] = effects.as_slice()
    else {
        panic!("{effects:?}")
    };
    update(
        &mut state,
        Msg::Assessed {
            step: 1,
            ticket: *ticket,
            effects: ActionEffects {
                navigates_to: Some("javascript:alert(1)".into()),
                ..ActionEffects::default()
            },
        },
    );
    insta::assert_snapshot!(screen(&state, 100, 32));
}

#[test]
fn a_page_held_by_a_dialog_shows_the_dialog_and_how_to_answer_it() {
    use crate::domain::{Dialog, DialogKind, Observation};
    let mut state = State::new(crate::app::tests::config(Autonomy::Guarded));
    let dialog = |kind, message: &str, opened_by: Option<&str>| Dialog {
        kind,
        message: message.into(),
        default_text: None,
        opened_by: opened_by.map(str::to_string),
    };
    let observation = Observation {
        url: "http://127.0.0.1:1/__lab/dialogs/listing".into(),
        title: "Your listing".into(),
        dialog: Some(dialog(
            DialogKind::Confirm,
            "Delete this listing?",
            Some("click [4]"),
        )),
        dialog_notes: vec![dialog(DialogKind::Alert, "Welcome back", None)],
        ..Observation::default()
    };
    apply(
        &mut state,
        1,
        PlanEvent::Observed {
            step: 1,
            observation: Box::new(observation),
        },
    );
    let text = screen(&state, 120, 40).to_string();
    assert!(
        text.contains("Dialog: confirm \"Delete this listing?\""),
        "{text}"
    );
    // The pane is narrow: the block wraps, so each piece is looked for on its own.
    for piece in [
        "opened by `click [4]`;",
        "accept_dialog or",
        "Note: the page showed alert",
    ] {
        assert!(text.contains(piece), "{piece}: {text}");
    }
}

/// The decider asks after its step's events on one stream, but the screen
/// does not hang on that order: a question placed anywhere among the
/// events of the step it asks about (before the step's page, between its
/// proposal and its scores, last) leaves the same screen and the same
/// effects. One question the person must answer (the gate asks, and picks
/// the second candidate, whose click the browser says places the order);
/// one the gate lets through on its own, approved with the planner's reason.
#[test]
fn a_question_anywhere_among_its_steps_events_leaves_the_same_screen() {
    use crate::app::Effect;
    use crate::app::tests::{config, places_the_order};
    use crate::domain::{ActionEffects, DecidedBy};
    use crate::planner::decide::Recommendation;
    use crate::planner::gate::GateVerdict;
    let cases = [
        (
            1,
            GateVerdict::Ask {
                reasons: vec!["the planner's choice is refused".into()],
            },
        ),
        (0, GateVerdict::Execute),
    ];
    for (index, verdict) in cases {
        let question = Msg::Asked {
            step: 1,
            proposed: Some(Recommendation {
                index,
                decided_by: DecidedBy::Value,
                verdict,
            }),
            effects: vec![ActionEffects::default(), places_the_order()],
        };
        let events = step_events(1);
        let told = |at: usize| {
            let mut state = State::new(config(Autonomy::Guarded));
            let mut msgs: Vec<Msg> = events
                .iter()
                .map(|event| Msg::Plan {
                    step: 1,
                    event: event.clone(),
                })
                .collect();
            msgs.insert(at, question.clone());
            let effects: Vec<Effect> = msgs
                .into_iter()
                .flat_map(|msg| update(&mut state, msg))
                .collect();
            let text = screen(&state, 120, 40).to_string();
            (text, effects, state.phase, state.ui.selected)
        };
        let last = told(events.len());
        match index {
            1 => {
                assert!(last.1.is_empty(), "the person answers: {:?}", last.1);
                assert_eq!((last.2, last.3), (crate::app::Phase::Asking, 1));
                assert!(last.0.contains("needs you"), "{}", last.0);
            }
            _ => assert!(
                matches!(
                    last.1.as_slice(),
                    [Effect::Decider(Instruction::Decide { .. })]
                ),
                "the gate approves: {:?}",
                last.1
            ),
        }
        for at in 0..events.len() {
            let here = told(at);
            assert_eq!(here.1, last.1, "effects with the question at {at}");
            assert_eq!((here.2, here.3), (last.2, last.3), "question at {at}");
            assert_eq!(here.0, last.0, "the screen with the question at {at}");
        }
    }
}
