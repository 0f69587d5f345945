//! The inspector end to end: the real binary in a real terminal (tmux), on
//! the sandbox shop with the offline models, driven by keys and read from
//! the screen. Skips with a message when tmux is missing, unless
//! `DREAMSCOPE_REQUIRE_TMUX=1` (CI sets it: then a missing tmux fails).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::tmux::{Tmux, script};

use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The status bar names step `n` (not an imagined step in the detail pane).
fn at_step(screen: &str, n: u32) -> bool {
    screen.contains(&format!(" step {n}  │"))
}

const START: Duration = Duration::from_secs(90);
const STEP: Duration = Duration::from_secs(30);

#[test]
fn approve_override_expand_and_quit_in_a_real_terminal() {
    if !Tmux::available_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let run = script(
        dir.path(),
        &format!(
            "run --site shop --offline --task 'Find the page of the Voltra Portable Charger' --autonomy manual --session-dir '{}'",
            dir.path().join("sessions").display()
        ),
    );
    let tmux = Tmux::start("inspect", 120, 40, &run);

    let screen = tmux.wait_text("waiting for you", START);
    assert!(screen.contains("OFFLINE models"), "{screen}");
    assert!(at_step(&screen, 1), "{screen}");
    assert!(screen.contains("Candidates"), "{screen}");
    assert!(
        screen.contains("[2] [combobox] [Search products]"),
        "{screen}"
    );

    // Expand: one imagined step deeper, then the question is back.
    tmux.keys(&["x"]);
    let screen = tmux.wait_for("the deeper trajectory", STEP, |s| {
        s.contains("imagined step 2") && s.contains("waiting for you")
    });
    assert!(screen.contains("trajectory 1"), "{screen}");

    // Override with a bad action: the error in place, nothing executed.
    tmux.keys(&["e"]);
    tmux.wait_text("Override", STEP);
    for _ in 0..60 {
        tmux.keys(&["BSpace"]);
    }
    tmux.text("clik [2]");
    tmux.keys(&["Enter"]);
    let screen = tmux.wait_text("unknown action `clik`", STEP);
    assert!(at_step(&screen, 1), "{screen}");

    // A good override executes: the search runs and step 2 asks.
    for _ in 0..20 {
        tmux.keys(&["BSpace"]);
    }
    tmux.text("type [2] [Voltra Portable Charger] [1]");
    tmux.keys(&["Enter"]);
    let screen = tmux.wait_for("step 2", START, |s| {
        at_step(s, 2) && s.contains("waiting for you")
    });
    assert!(screen.contains("Results for"), "{screen}");

    // Predicted versus actual of the executed action.
    tmux.keys(&["3"]);
    tmux.wait_text("Predicted (step 1)", STEP);

    // Approve the planner's choice at step 2.
    tmux.keys(&["a"]);
    tmux.wait_for("step 3", START, |s| {
        at_step(s, 3) && (s.contains("waiting for you") || s.contains("ended"))
    });

    // Help, then quit: the terminal is given back with a summary line.
    tmux.keys(&["?"]);
    tmux.wait_text("any key closes", STEP);
    tmux.keys(&["Escape"]);
    // Read together, Escape and `q` are one key: Alt+q, which only closes help.
    tmux.wait_for("help closed", STEP, |s| !s.contains("any key closes"));
    tmux.keys(&["q"]);
    let screen = tmux.wait_text("exit=", START);
    assert!(screen.contains("dreamscope: Quit after"), "{screen}");
    assert!(
        !screen.contains("Candidates"),
        "the alternate screen is gone"
    );
    drop(tmux);

    // The inspected run was recorded: replay it, read-only, step by step.
    let sessions: Vec<PathBuf> = std::fs::read_dir(dir.path().join("sessions"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(sessions.len(), 1, "one session per run: {sessions:?}");
    let replay = script(dir.path(), &format!("replay '{}'", sessions[0].display()));
    let tmux = Tmux::start("replay-own", 120, 40, &replay);
    let screen = tmux.wait_text("REPLAY", START);
    assert!(screen.contains("step 1/"), "{screen}");
    assert!(
        screen.contains("[2] [combobox] [Search products]"),
        "{screen}"
    );
    tmux.keys(&["Right"]);
    let screen = tmux.wait_text("step 2/", STEP);
    assert!(screen.contains("Results for"), "step 2's page: {screen}");
    // Recorded decisions cannot be changed.
    tmux.keys(&["a"]);
    tmux.wait_text("read-only", STEP);
    tmux.keys(&["q"]);
    let screen = tmux.wait_text("exit=", START);
    assert!(screen.contains("exit=0"), "{screen}");
}

#[test]
fn the_committed_example_session_replays_step_by_step() {
    if !Tmux::available_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let example = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sessions")
        .join("example-offline-shop");
    let script = script(dir.path(), &format!("replay '{}'", example.display()));
    let tmux = Tmux::start("replay-example", 120, 40, &script);
    let screen = tmux.wait_text("REPLAY", START);
    let last = screen
        .split("step 1/")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse::<u32>().ok())
        .unwrap_or_else(|| panic!("the status names the step of how many: {screen}"));
    assert!(last >= 2, "{screen}");
    assert!(screen.contains("OFFLINE models"), "{screen}");
    // Jump to the last step, then a bad number is refused in place.
    tmux.keys(&["g"]);
    tmux.wait_text("Go to step", STEP);
    tmux.keys(&["BSpace", "BSpace", "BSpace"]);
    tmux.text(&last.to_string());
    tmux.keys(&["Enter"]);
    tmux.wait_text(&format!("step {last}/{last}"), STEP);
    tmux.keys(&["g"]);
    tmux.wait_text("Go to step", STEP);
    tmux.keys(&["BSpace", "BSpace", "BSpace"]);
    tmux.text("999");
    tmux.keys(&["Enter"]);
    tmux.wait_text(&format!("a step from 1 to {last}"), STEP);
    tmux.keys(&["Escape"]);
    // A key sent before the Escape is read would join it in one read, and
    // the terminal parser takes ESC + ESC [ D as Escape and three letters.
    tmux.wait_for("the editor closed", STEP, |s| !s.contains("Go to step"));
    // Back one step, and predicted versus actual of what it executed.
    tmux.keys(&["Left", "3"]);
    let screen = tmux.wait_text(&format!("step {}/{last}", last - 1), STEP);
    assert!(screen.contains("Predicted"), "{screen}");
    tmux.keys(&["q"]);
    let screen = tmux.wait_text("exit=", START);
    assert!(screen.contains("exit=0"), "{screen}");
}

#[test]
fn the_inspector_fits_80_by_24() {
    if !Tmux::available_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Plain `dreamscope` is the demo: the shop, the sample task, manual.
    let script = script(dir.path(), "");
    let tmux = Tmux::start("small", 80, 24, &script);
    let screen = tmux.wait_text("waiting for you", START);
    assert_eq!(screen.lines().count(), 24, "{screen}");
    assert!(
        screen.contains("Voltra Portable Charger"),
        "the demo's task: {screen}"
    );
    assert!(screen.contains("manual"), "{screen}");
    assert!(screen.contains("OFFLINE models"), "{screen}");
    // Growing the window redraws at the new size.
    tmux.cmd()
        .args(["resize-window", "-t", "small", "-x", "120", "-y", "40"])
        .status()
        .unwrap();
    tmux.wait_for("the wider screen", STEP, |s| s.contains("prior"));
    tmux.keys(&["q"]);
    tmux.wait_text("exit=", START);
    let recorded = std::fs::read_dir(dir.path().join("sessions")).map_or(0, |d| d.count());
    assert_eq!(recorded, 1, "the demo records its session in ./sessions");
}

/// The agent runs in its own task beside the interface, so keys are answered
/// while many model calls are open, and quitting cancels them (asked once).
#[test]
fn keys_are_answered_while_fifty_calls_are_in_flight() {
    use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
    if !Tmux::available_or_skip() {
        return;
    }
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let answer = |a: &str| format!("In summary, the next action I will perform is ```{a}```");
    // Five distinct proposals, then every imagined page hangs: 5 x 10
    // world-model calls (one request per sample: the endpoint has no `n`).
    // Each proposal request is one sample, so the rules take turns.
    let mut proposals = Script::new();
    for a in [
        "click [1]",
        "click [3]",
        "click [4]",
        "click [5]",
        "click [6]",
    ] {
        proposals = proposals.rule(Rule::role("policy").reply([answer(a)]).times(4));
    }
    let server = runtime
        .block_on(ScriptedServer::start(proposals.rule(Rule::any().hang())))
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_concurrency = 64\nn_supported = false\nmax_retries = 0\ntimeout_secs = 600\n",
            server.base_url()
        ),
    )
    .unwrap();
    let script = script(
        dir.path(),
        &format!(
            "run --site shop --task 'Find the page of the Voltra Portable Charger' --autonomy manual --planner no-refine --candidates 5 --sims 10 --models '{}' --session-dir '{}'",
            models.display(),
            dir.path().join("sessions").display()
        ),
    );
    let tmux = Tmux::start("busy", 120, 40, &script);
    let deadline = Instant::now() + START;
    while server.in_flight() < 50 {
        assert!(
            Instant::now() < deadline,
            "50 calls never got in flight ({} did); the screen:\n{}",
            server.in_flight(),
            tmux.screen()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // The screen catches up with the plan at its next frame.
    tmux.wait_text("simulating 0/50", STEP);
    // Help opens and closes, the selection moves: none of it waits for a call.
    tmux.keys(&["?"]);
    tmux.wait_text("any key closes", STEP);
    tmux.keys(&["Escape", "j"]);
    tmux.wait_for("the help closed", STEP, |s| !s.contains("any key closes"));
    assert_eq!(server.in_flight(), 50, "still planning");
    // Quitting asks once while calls run, then cancels every one of them.
    tmux.keys(&["q"]);
    tmux.wait_text("still running", STEP);
    tmux.keys(&["y"]);
    let screen = tmux.wait_text("exit=", START);
    assert!(
        screen.contains("quit before the run ended") || screen.contains("Quit"),
        "{screen}"
    );
    let deadline = Instant::now() + STEP;
    while server.in_flight() > 0 {
        assert!(
            Instant::now() < deadline,
            "{} calls still open after quitting",
            server.in_flight()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(tmux);
    runtime.block_on(server.shutdown());
}

/// Issue 12: a person's edit is judged by what it triggers on the page, as
/// the gate judges the planner's. Enter in a postcode field places the order
/// its form holds; the inspector asks for a yes, and a no leaves the person
/// in the question (the run used to execute the edit, or end on a refusal).
#[test]
fn an_edit_to_a_risky_action_is_asked_again_not_executed() {
    if !Tmux::available_or_skip() {
        return;
    }
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let server = runtime.block_on(common::fixture_server());
    let dir = tempfile::tempdir().unwrap();
    let run = script(
        dir.path(),
        &format!(
            "run --url '{}' --offline --task 'Deliver to 12345' --autonomy manual --session-dir '{}'",
            server.url("/fixtures/delivery.html"),
            dir.path().join("sessions").display()
        ),
    );
    let tmux = Tmux::start("risky-edit", 120, 40, &run);
    let screen = tmux.wait_text("waiting for you", START);
    let field = screen
        .lines()
        .find_map(|l| {
            let at = l.find("] [textbox] [Postcode]")?;
            let open = l[..at].rfind('[')?;
            l[open + 1..at].parse::<u32>().ok()
        })
        .unwrap_or_else(|| panic!("the postcode field is listed: {screen}"));

    tmux.keys(&["e"]);
    tmux.wait_text("Override", STEP);
    for _ in 0..60 {
        tmux.keys(&["BSpace"]);
    }
    tmux.text(&format!("type [{field}] [12345] [1]"));
    tmux.keys(&["Enter"]);
    let screen = tmux.wait_text("Risky action: confirm", STEP);
    assert!(
        screen.contains("Place order"),
        "the reason is shown: {screen}"
    );
    assert!(at_step(&screen, 1), "{screen}");

    // No: nothing executed, the same question is open again.
    tmux.keys(&["n"]);
    // The confirmation itself says "choose again": wait for the notice.
    let screen = tmux.wait_text("not executed", STEP);
    assert!(screen.contains("waiting for you"), "{screen}");
    assert!(at_step(&screen, 1), "{screen}");
    assert!(!screen.contains("Risky action"), "{screen}");

    tmux.keys(&["q"]);
    let screen = tmux.wait_text("exit=", START);
    assert!(screen.contains("dreamscope: Quit after"), "{screen}");
}
