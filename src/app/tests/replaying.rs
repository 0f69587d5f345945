//! Replaying a recorded run: stepping through its steps, checkpoints and
//! the screenshots shown for each.

use super::*;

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
