//! Sessions read through the journal index: the committed format-1 example
//! and a format-1 fixture open and replay as the build before stamped events
//! printed them, format 2 reads each event's step from its line whatever the
//! order of the lines, the inspector's lazily decoded steps match a replay of
//! every event, and lines this build cannot decode (a cut short last line, a
//! kind from a newer build) are left out.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::path::{Path, PathBuf};

use common::{dreamscope, stderr};
use dreamscope::app::replay::ReplayIndex;
use dreamscope::app::{Config, State};
use dreamscope::planner::gate::{Autonomy, GateRules};
use dreamscope::planner::report::{RunSummary, StepReport};
use dreamscope::planner::{PlanEvent, StepEvent};
use dreamscope::session::Session;

fn example() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sessions/example-offline-shop")
}

/// A copy of the example whose journal `edit` rewrites.
fn edited_example(edit: impl FnOnce(String) -> String) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    let from = example();
    for name in ["session.json", "events.jsonl"] {
        std::fs::copy(from.join(name), tmp.path().join(name)).unwrap();
    }
    std::fs::create_dir(tmp.path().join("shots")).unwrap();
    for shot in std::fs::read_dir(from.join("shots")).unwrap() {
        let shot = shot.unwrap().path();
        std::fs::copy(
            &shot,
            tmp.path().join("shots").join(shot.file_name().unwrap()),
        )
        .unwrap();
    }
    let journal = tmp.path().join("events.jsonl");
    let text = std::fs::read_to_string(&journal).unwrap();
    std::fs::write(&journal, edit(text)).unwrap();
    tmp
}

/// The journal's lines as JSON, read without the session reader.
fn lines(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("events.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// A recorded value as this build reads and writes it back (fields added
/// since the example was recorded take their defaults).
fn as_read<T: serde::de::DeserializeOwned + serde::Serialize>(
    v: &serde_json::Value,
) -> serde_json::Value {
    serde_json::to_value(serde_json::from_value::<T>(v.clone()).unwrap()).unwrap()
}

fn kind(line: &serde_json::Value) -> &str {
    line["event"]["kind"].as_str().unwrap_or_default()
}

fn config() -> Config {
    Config {
        task: "t".into(),
        gate: GateRules::for_start(Autonomy::Auto, "http://127.0.0.1:9/", &[]),
        settings: dreamscope::planner::Settings::default(),
        models: Default::default(),
        keymap: Default::default(),
        read_only: true,
    }
}

fn same_state(a: &State, b: &State, step: u32) {
    assert_eq!(a.step, b.step, "step {step}");
    assert_eq!(a.history, b.history, "step {step}");
    assert_eq!(a.messages, b.messages, "step {step}");
    assert_eq!(a.totals, b.totals, "step {step}");
    assert_eq!(a.candidates, b.candidates, "step {step}");
    assert_eq!(a.chosen, b.chosen, "step {step}");
    assert_eq!(a.phase, b.phase, "step {step}");
    assert_eq!(a.observation, b.observation, "step {step}");
    assert_eq!(a.calls.len(), b.calls.len(), "step {step}");
    assert_eq!(
        format!("{:?}", a.summary),
        format!("{:?}", b.summary),
        "step {step}"
    );
}

#[test]
fn the_format_1_example_replays_what_its_lines_record() {
    let dir = example();
    let s = Session::open(&dir).unwrap();
    let recorded = lines(&dir);
    assert_eq!(s.len(), recorded.len());
    let entries = s.entries();
    assert_eq!(
        entries.iter().map(|e| e.n).collect::<Vec<_>>(),
        recorded
            .iter()
            .map(|l| l["n"].as_u64().unwrap())
            .collect::<Vec<_>>()
    );
    for (entry, line) in entries.iter().zip(&recorded) {
        assert_eq!(
            serde_json::to_value(&entry.event).unwrap(),
            as_read::<PlanEvent>(&line["event"])
        );
    }
    // `replay --no-tui` prints every recorded report, then the summary.
    let out = dreamscope()
        .args(["replay", "--no-tui"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let printed: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let mut expected: Vec<serde_json::Value> = recorded
        .iter()
        .filter(|l| kind(l) == "step_ended")
        .map(|l| as_read::<StepReport>(&l["event"]["report"]))
        .collect();
    let mut summary = recorded
        .iter()
        .rev()
        .find(|l| kind(l) == "run_ended")
        .map(|l| as_read::<RunSummary>(&l["event"]["summary"]))
        .unwrap();
    summary["session"] = serde_json::json!(dir.display().to_string());
    expected.push(summary);
    assert_eq!(printed, expected);
    assert_eq!(s.step_count(), s.reports().count());
}

#[test]
fn the_inspector_shows_each_step_of_the_example_as_a_replay_of_every_event_does() {
    let s = Session::open(&example()).unwrap();
    let events: Vec<StepEvent> = s.entries().into_iter().map(StepEvent::from).collect();
    let mut whole = ReplayIndex::new(events);
    let mut lazy = ReplayIndex::new(s);
    assert_eq!(lazy.last(), whole.last());
    assert!(lazy.last() >= 3, "the example has steps");
    for step in (1..=lazy.last()).rev().chain(1..=lazy.last()) {
        let a = lazy.state_at(config(), step, None, None);
        let b = whole.state_at(config(), step, None, None);
        same_state(&a, &b, step);
    }
}

#[test]
fn a_cut_short_last_line_is_still_left_out() {
    let tmp =
        edited_example(|text| format!("{text}{{\"n\":39,\"t_ms\":5,\"event\":{{\"kind\":\"obs"));
    let s = Session::open(tmp.path()).unwrap();
    let t = s.truncated.clone().expect("the partial line is reported");
    assert_eq!(t.line, 39);
    let whole = Session::open(&example()).unwrap();
    assert_eq!(s.len(), whole.len());
    assert_eq!(
        s.reports().map(|r| r.step).collect::<Vec<_>>(),
        whole.reports().map(|r| r.step).collect::<Vec<_>>()
    );
    assert!(s.summary().is_some());
}

#[test]
fn an_event_of_a_kind_this_build_does_not_know_is_skipped_not_fatal() {
    let tmp = edited_example(|text| {
        let mut out: Vec<String> = text.lines().map(str::to_string).collect();
        // As a newer build might write it: a step-like object and a text report.
        out.insert(
            4,
            r#"{"n":4,"t_ms":1,"event":{"kind":"from_a_newer_build","step":{"depth":2},"report":"text"}}"#
                .into(),
        );
        out.join("\n") + "\n"
    });
    let s = Session::open(tmp.path()).unwrap();
    let whole = Session::open(&example()).unwrap();
    assert_eq!(s.len(), whole.len() + 1, "indexed like any line");
    assert_eq!(s.entries().len(), whole.len(), "and left out when decoded");
    assert_eq!(s.step_count(), whole.step_count());
    let mut lazy = ReplayIndex::new(s);
    let mut known = ReplayIndex::new(whole);
    for step in 1..=known.last() {
        same_state(
            &lazy.state_at(config(), step, None, None),
            &known.state_at(config(), step, None, None),
            step,
        );
    }
    // A line that is not JSON at all is still corruption.
    let bad = edited_example(|text| text.replacen("{\"n\":3,", "{\"n\":3 oops,", 1));
    let err = Session::open(bad.path()).unwrap_err().to_string();
    assert!(err.contains("corrupt") && err.contains("line 3"), "{err}");
}

#[test]
fn each_step_knows_the_actions_executed_before_it() {
    let s = Session::open(&example()).unwrap();
    let histories: Vec<usize> = s.steps().map(|v| v.history().len()).collect();
    let executed: Vec<bool> = s.reports().map(|r| r.executed).collect();
    let mut before = 0;
    for (h, e) in histories.iter().zip(&executed) {
        assert_eq!(*h, before);
        if *e {
            before += 1;
        }
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A format-1 session written by the build before events were stamped:
/// three steps, judged as they ended (one judgement recorded in the middle
/// of the next step's events).
fn fixture_v1() -> PathBuf {
    root().join("tests/fixtures/session-v1-live-judged")
}

#[test]
fn format_1_sessions_replay_as_the_build_before_stamped_events_printed() {
    for (session, printed) in [
        ("sessions/example-offline-shop", "example-offline-shop.txt"),
        (
            "tests/fixtures/session-v1-live-judged",
            "session-v1-live-judged.txt",
        ),
    ] {
        assert_eq!(Session::open(&root().join(session)).unwrap().meta.format, 1);
        let out = dreamscope()
            .current_dir(root())
            .args(["replay", session, "--no-tui"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        let expected =
            std::fs::read_to_string(root().join("tests/fixtures/replay-v1").join(printed)).unwrap();
        assert_eq!(
            String::from_utf8(out.stdout).unwrap(),
            expected,
            "{session}"
        );
    }
}

/// The step a format-1 line is read into is the one the run loop stamps
/// today: what the line names (a page, a report, a judgement, the run's
/// summary), else the step whose report comes next.
#[test]
fn a_format_1_journal_is_read_into_the_steps_the_run_loop_stamps_now() {
    let dir = fixture_v1();
    let s = Session::open(&dir).unwrap();
    let recorded = lines(&dir);
    let expected: Vec<u32> = (0..recorded.len())
        .map(|i| {
            let e = &recorded[i]["event"];
            let named = match kind(&recorded[i]) {
                "observed" => e["step"].as_u64(),
                "step_ended" => e["report"]["step"].as_u64(),
                "judged" => e["judgement"]["step"].as_u64(),
                "run_ended" => e["summary"]["steps"].as_u64(),
                _ => None,
            };
            let next_report = || {
                recorded[i..]
                    .iter()
                    .find(|l| kind(l) == "step_ended")
                    .and_then(|l| l["event"]["report"]["step"].as_u64())
            };
            named.or_else(next_report).unwrap() as u32
        })
        .collect();
    assert_eq!(
        s.entries().iter().map(|e| e.step).collect::<Vec<_>>(),
        expected
    );
    // The fixture has the case: step 2's judgement among step 3's events.
    let third_proposal = recorded
        .iter()
        .enumerate()
        .filter(|(_, l)| kind(l) == "proposed")
        .nth(2)
        .unwrap()
        .0;
    let judged_2 = recorded
        .iter()
        .position(|l| kind(l) == "judged" && l["event"]["judgement"]["step"] == 2)
        .unwrap();
    assert!(judged_2 > third_proposal);
    let views: Vec<_> = s.steps().collect();
    assert_eq!(views.iter().map(|v| v.step).collect::<Vec<_>>(), [1, 2, 3]);
    for v in &views {
        assert_eq!(v.report().unwrap().step, v.step);
        assert!(v.entries().all(|e| e.step == v.step), "step {}", v.step);
        assert!(v.decision().is_some(), "step {}", v.step);
    }
    for step in [1, 2] {
        assert!(
            views[step - 1]
                .entries()
                .any(|e| matches!(&e.event, PlanEvent::Judged { judgement } if judgement.step as usize == step)),
            "step {step} has its judgement"
        );
    }
    // The inspector shows each judgement beside the comparison it judges.
    let mut book = ReplayIndex::new(dreamscope::session::judged_replay::JudgedBeside::new(s));
    for step in [1, 2] {
        let state = book.state_at(config(), step + 1, None, None);
        assert_eq!(state.comparison.as_ref().map(|c| c.0), Some(step));
        assert_eq!(
            state.judged.iter().map(|j| j.step).collect::<Vec<_>>(),
            [step]
        );
    }
}

#[test]
fn the_inspector_shows_each_step_of_the_format_1_fixture_as_a_replay_of_every_event_does() {
    let s = Session::open(&fixture_v1()).unwrap();
    let events: Vec<StepEvent> = s.entries().into_iter().map(StepEvent::from).collect();
    let mut whole = ReplayIndex::new(events);
    let mut lazy = ReplayIndex::new(s);
    assert_eq!((lazy.last(), whole.last()), (3, 3));
    for step in (1..=3).rev().chain(1..=3) {
        let a = lazy.state_at(config(), step, None, None);
        let b = whole.state_at(config(), step, None, None);
        same_state(&a, &b, step);
        assert_eq!(
            a.comparison.as_ref().map(|c| c.0),
            (step > 1).then(|| step - 1),
            "step {step} shows the comparison of the step before, as the run did"
        );
    }
}

/// Every kind of event: the fixture's, and those a short offline run does
/// not write (a failure, a model call, an error, a verdict, a tree search's).
fn every_kind() -> Vec<StepEvent> {
    let mut events: Vec<StepEvent> = Session::open(&fixture_v1())
        .unwrap()
        .entries()
        .into_iter()
        .map(StepEvent::from)
        .collect();
    let extra = |step: u32, event: serde_json::Value| StepEvent {
        step,
        event: serde_json::from_value(event).unwrap(),
    };
    let at = events
        .iter()
        .position(|e| matches!(e.event, PlanEvent::Proposed { .. }))
        .unwrap()
        + 1;
    events.splice(
        at..at,
        [
            extra(
                1,
                serde_json::json!({"kind": "failed", "candidate": 0, "trajectory": 0, "error": "no answer"}),
            ),
            extra(
                1,
                serde_json::json!({"kind": "call", "call": {"role": "policy", "model": "m",
                    "prompt": "p", "responses": ["r"], "input_tokens": 3, "output_tokens": 1,
                    "cost_usd": null, "requests": 1, "images": 0, "prompt_chars": 1, "latency_ms": 2}}),
            ),
            extra(
                1,
                serde_json::json!({"kind": "error", "stage": "refine", "message": "unreadable"}),
            ),
            extra(
                1,
                serde_json::json!({"kind": "tree", "event": {"what": "search_began", "search": 1,
                    "root": 0, "committed": 0, "url": "http://127.0.0.1:9/", "title": "t"}}),
            ),
        ],
    );
    events.push(extra(
        3,
        serde_json::json!({"kind": "verdict", "verdict": {"pass": true, "reason": "found",
            "lexical": true, "key_points": [], "picked": []}}),
    ));
    let kinds: std::collections::BTreeSet<String> = events
        .iter()
        .map(|e| dreamscope::app::replay::kind_of(&e.event))
        .collect();
    assert_eq!(
        kinds.into_iter().collect::<Vec<_>>(),
        [
            "call",
            "compared",
            "decided",
            "decision",
            "error",
            "executed",
            "failed",
            "imagined",
            "judged",
            "observed",
            "proposed",
            "refined",
            "run_ended",
            "scored",
            "step_ended",
            "tree",
            "verdict"
        ],
        "every kind of event"
    );
    events
}

/// A format-2 session of `events`, recorded in that order.
fn record_v2(events: &[StepEvent]) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    let mut meta = Session::open(&fixture_v1()).unwrap().meta;
    meta.format = dreamscope::session::FORMAT_VERSION;
    let dir = tmp.path().join("s");
    let mut r = dreamscope::session::Recorder::create(&dir, &meta).unwrap();
    for e in events {
        r.record(e).unwrap();
    }
    tmp
}

fn stamps(events: impl IntoIterator<Item = StepEvent>) -> Vec<(u32, serde_json::Value)> {
    events
        .into_iter()
        .map(|e| (e.step, serde_json::to_value(&e.event).unwrap()))
        .collect()
}

#[test]
fn format_2_round_trips_every_event_kind_with_its_step() {
    let events = every_kind();
    let tmp = record_v2(&events);
    let dir = tmp.path().join("s");
    let s = Session::open(&dir).unwrap();
    assert_eq!(s.meta.format, 2);
    assert!(s.truncated.is_none());
    // Every line carries its step.
    assert!(lines(&dir).iter().all(|l| l["step"].is_u64()));
    assert_eq!(
        stamps(s.entries().into_iter().map(StepEvent::from)),
        stamps(events.iter().cloned())
    );
    assert_eq!(s.steps().map(|v| v.step).collect::<Vec<_>>(), [1, 2, 3]);
}

#[test]
fn a_cut_short_last_line_is_still_left_out_in_format_2() {
    let events = every_kind();
    let tmp = record_v2(&events);
    let dir = tmp.path().join("s");
    let journal = dir.join("events.jsonl");
    let mut text = std::fs::read_to_string(&journal).unwrap();
    text.push_str(r#"{"n":99,"t_ms":5,"step":3,"event":{"kind":"obs"#);
    std::fs::write(&journal, text).unwrap();
    let s = Session::open(&dir).unwrap();
    assert_eq!(s.truncated.as_ref().map(|t| t.line), Some(events.len() + 1));
    assert_eq!(s.len(), events.len());
    assert_eq!(s.reports().map(|r| r.step).collect::<Vec<_>>(), [1, 2, 3]);
    assert!(s.summary().is_some());
    // A whole line without its step is no format-2 line.
    let text = std::fs::read_to_string(&journal).unwrap();
    let cut = text.rfind('\n').unwrap() + 1;
    std::fs::write(
        &journal,
        format!(
            "{}{}\n",
            &text[..cut],
            r#"{"n":99,"t_ms":5,"event":{"kind":"error","stage":"s","message":"m"}}"#
        ),
    )
    .unwrap();
    let err = Session::open(&dir).unwrap_err().to_string();
    assert!(err.contains("no step"), "{err}");
}

/// Lines of a format-2 journal in an order the format-1 rules misread: a
/// step's comparison and record after the next step's decision, a
/// judgement among a later step's events, another after the run's end.
#[test]
fn a_format_2_journal_puts_each_event_in_its_step_whatever_the_order() {
    let events = every_kind();
    let is = |e: &StepEvent, step: u32, kind: &str| {
        e.step == step && dreamscope::app::replay::kind_of(&e.event) == kind
    };
    let mut shuffled = events.clone();
    let take = |v: &mut Vec<StepEvent>, step: u32, kind: &str| {
        let i = v.iter().position(|e| is(e, step, kind)).unwrap();
        v.remove(i)
    };
    let put_after = |v: &mut Vec<StepEvent>, step: u32, kind: &str, e: StepEvent| {
        let i = v.iter().position(|x| is(x, step, kind)).unwrap();
        v.insert(i + 1, e);
    };
    let ended_1 = take(&mut shuffled, 1, "step_ended");
    let compared_1 = take(&mut shuffled, 1, "compared");
    put_after(&mut shuffled, 2, "decision", ended_1);
    put_after(&mut shuffled, 2, "decision", compared_1);
    let judged_1 = take(&mut shuffled, 1, "judged");
    put_after(&mut shuffled, 2, "executed", judged_1);
    let judged_2 = take(&mut shuffled, 2, "judged");
    shuffled.push(judged_2);
    let tmp = record_v2(&shuffled);
    let dir = tmp.path().join("s");
    let s = Session::open(&dir).unwrap();
    let views: Vec<_> = s.steps().collect();
    assert_eq!(views.iter().map(|v| v.step).collect::<Vec<_>>(), [1, 2, 3]);
    for v in &views {
        let k = v.step;
        assert_eq!(v.report().unwrap().step, k);
        assert!(v.entries().all(|e| e.step == k), "step {k}");
        let own = |kind: &str| {
            events
                .iter()
                .find(|e| is(e, k, kind))
                .map(|e| serde_json::to_value(&e.event).unwrap())
        };
        let compared = v.comparison().map(|c| {
            serde_json::to_value(PlanEvent::Compared {
                comparison: c.clone(),
            })
            .unwrap()
        });
        assert_eq!(compared, own("compared"), "step {k}'s comparison");
        let observed = v.observation().map(|o| o.url.clone());
        let page = |step: u32| {
            events.iter().find_map(|e| match &e.event {
                PlanEvent::Observed {
                    step: s,
                    observation,
                } if *s == step => Some(observation.url.clone()),
                _ => None,
            })
        };
        assert_eq!(observed, page(k), "step {k}'s page");
        assert_eq!(v.after().map(|(o, _)| o.url.clone()), page(k + 1));
        let judged: Vec<u32> = v
            .entries()
            .filter_map(|e| match &e.event {
                PlanEvent::Judged { judgement } => Some(judgement.step),
                _ => None,
            })
            .collect();
        assert_eq!(judged, if k < 3 { vec![k] } else { vec![] }, "step {k}");
    }
    // The inspector: each comparison carries its step, each judgement is
    // shown beside it.
    let mut book = ReplayIndex::new(dreamscope::session::judged_replay::JudgedBeside::new(
        Session::open(&dir).unwrap(),
    ));
    for step in [2, 3] {
        let state = book.state_at(config(), step, None, None);
        assert_eq!(state.comparison.as_ref().map(|c| c.0), Some(step - 1));
        assert_eq!(
            state.judged.iter().map(|j| j.step).collect::<Vec<_>>(),
            [step - 1]
        );
    }
    // Read by the format-1 rules, the same lines land in other steps.
    let meta = dir.join("session.json");
    let text = std::fs::read_to_string(&meta).unwrap();
    std::fs::write(&meta, text.replace("\"format\": 2", "\"format\": 1")).unwrap();
    let v1 = Session::open(&dir).unwrap();
    assert_eq!(v1.meta.format, 1);
    assert_ne!(
        v1.entries().iter().map(|e| e.step).collect::<Vec<_>>(),
        s.entries().iter().map(|e| e.step).collect::<Vec<_>>()
    );
}
