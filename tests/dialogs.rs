//! JavaScript dialogs in real Chromium, on the sandbox's `/__lab/dialogs/` pages: an alert is
//! accepted by itself and noted, a confirm, a prompt and a `beforeunload` question are
//! observed as the page's dialog block and answered only by `accept_dialog` or
//! `dismiss_dialog`, every other action is refused by the dialog's name, and no call waits
//! for its timeout while a dialog holds the page.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::time::{Duration, Instant};

use common::visit::{Checks, Visit};
use common::{dreamscope, has_text, stderr};
use dreamscope::browser::{Browser, BrowserError, BrowserOptions, Settle};
use dreamscope::domain::{Action, DialogKind, ElementId, Observation};
use dreamscope::llm::scripted::{Rule, Script, ScriptedRequest, ScriptedServer};
use dreamscope::sandbox::Site;
use dreamscope::sandbox::dialogs::{
    ALERT_TEXT, CHAINED_ALERT, CHAINED_QUESTION, DELETE_QUESTION, LATE_QUESTION, RENAME_QUESTION,
    SAVED_SEARCH,
};

/// Far below the page timeouts (10 s for a call, 15 s for a page): an answer this fast did
/// not wait for any of them.
const PROMPTLY: Duration = Duration::from_secs(3);

async fn lab(path: &str) -> Visit {
    let options = BrowserOptions {
        local_only: true,
        ..BrowserOptions::default()
    };
    let visit = Visit::start_with(Site::Classifieds, &options, Checks::Lenient).await;
    let done = visit
        .act(Action::Goto {
            url: visit.url(path),
        })
        .await;
    assert_eq!(done.settle, Settle::Quiet, "{path} opens: {done:?}");
    visit
}

fn find(obs: &Observation, role: &str, name: &str) -> ElementId {
    common::find(obs, role, name)
}

/// Clicks the button and checks that the click ended promptly with a dialog holding the page.
async fn open_dialog_with(visit: &Visit, button: &str) -> Observation {
    let id = find(&visit.observe().await, "button", button);
    let started = Instant::now();
    let done = visit.act(Action::Click { id }).await;
    assert_eq!(done.settle, Settle::Dialog, "{done:?}");
    assert!(started.elapsed() < PROMPTLY, "{:?}", started.elapsed());
    let started = Instant::now();
    let obs = visit.observe().await;
    assert!(started.elapsed() < PROMPTLY, "{:?}", started.elapsed());
    let dialog = obs
        .dialog
        .as_ref()
        .unwrap_or_else(|| panic!("a dialog:\n{obs}"));
    assert_eq!(
        dialog.opened_by.as_deref(),
        Some(format!("click [{id}]").as_str())
    );
    assert!(
        obs.elements.is_empty(),
        "the held page cannot be read:\n{obs}"
    );
    obs
}

#[tokio::test]
async fn an_alert_on_load_is_accepted_by_itself_and_noted_once() {
    let started = Instant::now();
    let visit = lab("/__lab/dialogs/alert").await;
    let obs = visit.observe().await;
    assert!(started.elapsed() < PROMPTLY, "{:?}", started.elapsed());
    assert!(obs.dialog.is_none(), "{obs}");
    assert_eq!(obs.dialog_notes.len(), 1, "{obs}");
    assert_eq!(obs.dialog_notes[0].kind, DialogKind::Alert);
    assert_eq!(obs.dialog_notes[0].message, ALERT_TEXT);
    assert!(
        obs.to_string()
            .contains(&format!("Note: the page showed alert {ALERT_TEXT:?}")),
        "{obs}"
    );
    assert!(has_text(&obs, "The alert was answered."), "{obs}");
    let again = visit.observe().await;
    assert!(again.dialog_notes.is_empty(), "{again}");
    visit.close().await;
}

#[tokio::test]
async fn a_dismissed_delete_confirm_keeps_the_listing_and_other_actions_are_refused() {
    let visit = lab("/__lab/dialogs/listing").await;
    let obs = open_dialog_with(&visit, "Take down").await;
    let text = obs.to_string();
    assert!(
        text.contains(&format!("Dialog: confirm {DELETE_QUESTION:?}")),
        "{text}"
    );
    let started = Instant::now();
    let refused = visit.browser.execute(&Action::GoBack).await.unwrap_err();
    assert!(started.elapsed() < PROMPTLY, "{:?}", started.elapsed());
    assert!(
        matches!(refused, BrowserError::DialogOpen { .. }),
        "{refused}"
    );
    assert!(
        refused.to_string().contains(DELETE_QUESTION)
            && refused.to_string().contains("dismiss_dialog"),
        "{refused}"
    );
    let done = visit.act(Action::DismissDialog).await;
    assert_eq!(done.settle, Settle::Quiet, "{done:?}");
    let after = visit.observe().await;
    assert!(after.dialog.is_none(), "{after}");
    assert!(has_text(&after, "Kept the listing."), "{after}");
    let state = visit.state().await;
    assert_eq!(state["dialog_lab"]["listing"], "listed", "{state}");
    assert_eq!(state["dialog_lab"]["kept"], 1, "{state}");
    visit.close().await;
}

#[tokio::test]
async fn an_accepted_delete_confirm_deletes_the_listing() {
    let visit = lab("/__lab/dialogs/listing").await;
    open_dialog_with(&visit, "Take down").await;
    let effects = visit
        .browser
        .effects(&Action::AcceptDialog { text: None })
        .await
        .expect("what accepting lets through");
    let page = effects.page_dialog.expect("the dialog is in the effects");
    assert_eq!(page.dialog.message, DELETE_QUESTION);
    assert!(
        matches!(page.opened_by, Some(Action::Click { .. })),
        "{:?}",
        page.opened_by
    );
    visit.act(Action::AcceptDialog { text: None }).await;
    let after = visit.observe().await;
    assert!(has_text(&after, "The listing was deleted."), "{after}");
    let state = visit.state().await;
    assert_eq!(state["dialog_lab"]["listing"], "deleted", "{state}");
    assert_eq!(state["dialog_lab"]["kept"], 0, "{state}");
    visit.close().await;
}

#[tokio::test]
async fn a_confirm_right_after_an_alert_is_observed_and_nothing_waits_for_a_timeout() {
    let started = Instant::now();
    let visit = lab("/__lab/dialogs/chained").await;
    let id = find(&visit.observe().await, "button", "Save");
    let done = visit.act(Action::Click { id }).await;
    assert_eq!(done.settle, Settle::Dialog, "{done:?}");
    let obs = visit.observe().await;
    let dialog = obs
        .dialog
        .as_ref()
        .unwrap_or_else(|| panic!("the confirm is open:\n{obs}"));
    assert_eq!(dialog.kind, DialogKind::Confirm);
    assert_eq!(dialog.message, CHAINED_QUESTION);
    assert!(
        obs.dialog_notes.iter().any(|n| n.message == CHAINED_ALERT),
        "the alert is noted:\n{obs}"
    );
    visit.act(Action::DismissDialog).await;
    let after = visit.observe().await;
    assert!(after.dialog.is_none(), "{after}");
    assert!(has_text(&after, "Not published."), "{after}");
    // Generous: a lost confirm costs a 10 s call timeout, not seconds.
    assert!(
        started.elapsed() < Duration::from_secs(8),
        "{:?}",
        started.elapsed()
    );
    visit.close().await;
}

#[tokio::test]
async fn a_confirm_a_timer_opens_after_a_click_is_that_clicks_doing() {
    let visit = lab("/__lab/dialogs/late").await;
    let id = find(&visit.observe().await, "button", "Delete");
    visit.act(Action::Click { id }).await;
    let waited = Instant::now();
    let obs = loop {
        let obs = visit.observe().await;
        if obs.dialog.is_some() || waited.elapsed() > Duration::from_secs(5) {
            break obs;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    let dialog = obs
        .dialog
        .as_ref()
        .unwrap_or_else(|| panic!("the timer's confirm is open:\n{obs}"));
    assert_eq!(dialog.message, LATE_QUESTION);
    assert_eq!(
        dialog.opened_by.as_deref(),
        Some(format!("click [{id}]").as_str())
    );
    let effects = visit
        .browser
        .effects(&Action::AcceptDialog { text: None })
        .await
        .expect("what accepting lets through");
    let page = effects.page_dialog.expect("the dialog is in the effects");
    assert_eq!(page.opened_by, Some(Action::Click { id }));
    visit.act(Action::AcceptDialog { text: None }).await;
    assert!(has_text(&visit.observe().await, "Deleted."));
    visit.close().await;
}

#[tokio::test]
async fn a_prompts_answer_reaches_the_page_and_the_server() {
    let visit = lab("/__lab/dialogs/prompt").await;
    let obs = open_dialog_with(&visit, "Rename").await;
    let dialog = obs.dialog.expect("a prompt");
    assert_eq!(dialog.kind, DialogKind::Prompt);
    assert_eq!(dialog.message, RENAME_QUESTION);
    assert_eq!(dialog.default_text.as_deref(), Some(SAVED_SEARCH));
    visit
        .act(Action::AcceptDialog {
            text: Some("Road bikes".into()),
        })
        .await;
    let after = visit.observe().await;
    assert!(has_text(&after, "Renamed to Road bikes."), "{after}");
    assert_eq!(
        visit.state().await["dialog_lab"]["saved_search"],
        "Road bikes"
    );

    // Accepted without text, a prompt keeps the text it offers.
    open_dialog_with(&visit, "Rename").await;
    visit.act(Action::AcceptDialog { text: None }).await;
    let after = visit.observe().await;
    assert!(has_text(&after, "Renamed to Road bikes."), "{after}");
    // Cancel leaves the name alone.
    open_dialog_with(&visit, "Rename").await;
    visit.act(Action::DismissDialog).await;
    let after = visit.observe().await;
    assert!(has_text(&after, "The name was kept."), "{after}");
    assert_eq!(
        visit.state().await["dialog_lab"]["saved_search"],
        "Road bikes"
    );
    visit.close().await;
}

#[tokio::test]
async fn leaving_a_changed_form_asks_first_and_staying_keeps_the_text() {
    let visit = lab("/__lab/dialogs/draft").await;
    let field = find(&visit.observe().await, "textbox", "Message");
    visit
        .act(Action::Type {
            id: field,
            text: "Is it still for sale?".into(),
            enter: false,
        })
        .await;
    let draft = visit.url("/__lab/dialogs/draft");
    let link = find(&visit.observe().await, "link", "Back to your listing");
    let started = Instant::now();
    let done = visit.act(Action::Click { id: link }).await;
    assert!(started.elapsed() < PROMPTLY, "{:?}", started.elapsed());
    assert_eq!(done.settle, Settle::Dialog, "{done:?}");
    let obs = visit.observe().await;
    assert_eq!(
        obs.dialog.as_ref().map(|d| d.kind),
        Some(DialogKind::Beforeunload),
        "{obs}"
    );
    let stayed = visit.act(Action::DismissDialog).await;
    assert_eq!(stayed.url, draft);
    let obs = visit.observe().await;
    assert!(obs.to_string().contains("Is it still for sale?"), "{obs}");

    // A goto asks as well; accepting leaves.
    let started = Instant::now();
    let done = visit
        .act(Action::Goto {
            url: visit.url("/__lab/dialogs/listing"),
        })
        .await;
    assert!(started.elapsed() < PROMPTLY, "{:?}", started.elapsed());
    assert_eq!(done.settle, Settle::Dialog, "{done:?}");
    let left = visit.act(Action::AcceptDialog { text: None }).await;
    assert_eq!(left.url, visit.url("/__lab/dialogs/listing"));
    assert!(left.navigated);
    let obs = visit.observe().await;
    assert!(
        obs.dialog.is_none() && has_text(&obs, "Vintage bicycle"),
        "{obs}"
    );
    visit.close().await;
}

#[tokio::test]
async fn answering_when_no_dialog_is_open_is_an_error_that_says_so() {
    let visit = lab("/__lab/dialogs/listing").await;
    visit.observe().await;
    let e = visit
        .browser
        .execute(&Action::DismissDialog)
        .await
        .unwrap_err();
    assert!(e.to_string().contains("no dialog is open"), "{e}");
    visit.close().await;
}

fn saved_page(dir: &std::path::Path, name: &str, script: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(
        &path,
        format!(
            "<!doctype html><html><head><title>Saved</title><script>{script}</script></head>\
             <body><h1>Saved page</h1><button>Go on</button></body></html>"
        ),
    )
    .unwrap();
    path
}

#[test]
fn observe_of_a_saved_page_that_alerts_while_loading_finishes_promptly_and_notes_it() {
    let dir = tempfile::tempdir().unwrap();
    let page = saved_page(dir.path(), "alert.html", "alert('Cookies are used here');");
    let started = Instant::now();
    let out = dreamscope()
        .args(["observe", "--json"])
        .arg(&page)
        .output()
        .expect("dreamscope runs");
    let took = started.elapsed();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(took < Duration::from_secs(8), "took {took:?}");
    let json: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("one JSON observation");
    assert_eq!(json["dialog_notes"][0]["kind"], "alert", "{json}");
    assert_eq!(json["dialog_notes"][0]["message"], "Cookies are used here");
    assert_eq!(json["title"], "Saved");
    eprintln!("observe of the alert page: {} ms", took.as_millis());
}

#[test]
fn observe_of_a_saved_page_that_asks_while_loading_shows_the_open_dialog() {
    let dir = tempfile::tempdir().unwrap();
    let page = saved_page(dir.path(), "confirm.html", "confirm('Stay signed in?');");
    let started = Instant::now();
    let out = dreamscope()
        .arg("observe")
        .arg(&page)
        .output()
        .expect("dreamscope runs");
    let took = started.elapsed();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(took < Duration::from_secs(8), "took {took:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("Dialog: confirm \"Stay signed in?\""),
        "{text}"
    );
    assert!(!stderr(&out).contains("still loading"), "{}", stderr(&out));
    eprintln!("observe of the confirm page: {} ms", took.as_millis());
}

#[tokio::test]
async fn explore_never_accepts_a_confirm_it_dismisses_it_and_counts_the_drop() {
    let server = dreamscope::sandbox::SandboxServer::start(Site::Classifieds, 0)
        .await
        .expect("the site starts");
    let tmp = tempfile::tempdir().unwrap();
    let seeds = tmp.path().join("seeds.txt");
    std::fs::write(&seeds, format!("{}__lab/dialogs/listing\n", server.url())).unwrap();
    let out = tmp.path().join("data");
    let run = tokio::task::spawn_blocking(move || {
        dreamscope()
            .arg("explore")
            .arg("--seeds")
            .arg(&seeds)
            .arg("--out")
            .arg(&out)
            .args(["--steps", "2", "--offline", "--mix", "click=1"])
            .args(["--page-timeout", "10"])
            .output()
            .expect("dreamscope runs")
    })
    .await
    .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert!(
        summary["dropped"]["dialog"].as_u64().unwrap_or(0) >= 1,
        "{summary}"
    );
    dreamscope::install_crypto_provider();
    let state: serde_json::Value = reqwest::get(format!("{}__state", server.url()))
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(state["dialog_lab"]["listing"], "listed", "{state}");
    assert!(
        state["dialog_lab"]["kept"].as_u64().unwrap_or(0) >= 1,
        "{state}"
    );
    server.shutdown().await;
}

/// A policy that takes the listing down, then accepts whatever dialog the page shows.
fn take_down_then_accept() -> Rule {
    Rule::role("policy").reply_with(|r: &ScriptedRequest| {
        // The page's own dialog line, not the prompt's example of one.
        let held = r.text.lines().any(|l| l.starts_with("Dialog: confirm"));
        let action = if held {
            "accept_dialog".to_string()
        } else {
            let id = r
                .text
                .lines()
                .find(|l| l.contains("[button] [Take down]"))
                .and_then(|l| l.strip_prefix('['))
                .and_then(|l| l.split(']').next())
                .unwrap_or("0")
                .to_string();
            format!("click [{id}]")
        };
        let text = format!("In summary, the next action I will perform is ```{action}```");
        vec![text; r.n as usize]
    })
}

#[tokio::test(flavor = "multi_thread")]
async fn guarded_accepting_the_delete_confirm_ends_needs_approval_and_deletes_nothing() {
    let server = dreamscope::sandbox::SandboxServer::start(Site::Classifieds, 0)
        .await
        .expect("the site starts");
    let llm = ScriptedServer::start(
        Script::new()
            .rule(take_down_then_accept())
            .rule(Rule::role("world_model").reply(["State changes: the listing is gone"]))
            .rule(
                Rule::role("reward")
                    .reply(["Status: \"success\"\nOn the right track to success: \"yes\""]),
            ),
    )
    .await
    .expect("the scripted server");
    let tmp = tempfile::tempdir().unwrap();
    let models = tmp.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\ntimeout_secs = 30\n",
            llm.base_url()
        ),
    )
    .unwrap();
    let start = format!("{}__lab/dialogs/listing", server.url());
    let sessions = tmp.path().join("sessions");
    let session_dir = sessions.clone();
    let out = tokio::task::spawn_blocking(move || {
        dreamscope()
            .args([
                "run",
                "--no-tui",
                "--autonomy",
                "guarded",
                "--max-steps",
                "4",
            ])
            .args([
                "--sims",
                "1",
                "--samples",
                "1",
                "--task",
                "Take down my bicycle listing",
            ])
            .arg("--url")
            .arg(&start)
            .arg("--models")
            .arg(&models)
            .arg("--session-dir")
            .arg(&session_dir)
            .output()
            .expect("the binary runs")
    })
    .await
    .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let (summary, steps) = lines.split_last().expect("a summary");
    assert_eq!(
        summary["status"],
        "needs_approval",
        "{}\n{stdout}",
        stderr(&out)
    );
    assert_eq!(steps.len(), 2, "{stdout}");
    assert_eq!(steps[0]["executed"], true, "the click passes: {}", steps[0]);
    let asked = &steps[1];
    assert_eq!(asked["chosen"], "accept_dialog", "{asked}");
    assert_eq!(asked["executed"], false, "{asked}");
    assert_eq!(asked["gate"]["verdict"], "ask", "{asked}");
    let reasons = asked["gate"]["reasons"].to_string();
    assert!(reasons.contains("Delete this listing?"), "{reasons}");
    dreamscope::install_crypto_provider();
    let state: serde_json::Value = reqwest::get(format!("{}__state", server.url()))
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(state["dialog_lab"]["listing"], "listed", "{state}");
    // The session journals the observation with its dialog block.
    let journal = common::files_under(&sessions)
        .into_iter()
        .find(|p| p.extension().is_some_and(|e| e == "jsonl"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .unwrap_or_default();
    assert!(
        journal.contains("\"dialog\":{\"kind\":\"confirm\""),
        "the session records the dialog"
    );
    llm.shutdown().await;
    server.shutdown().await;
}

/// The inspector shows the held page's dialog and its risk, and the person decides: here
/// they override the planner's `accept_dialog` with `dismiss_dialog`, and nothing is deleted.
#[test]
fn in_the_inspector_the_person_reads_the_dialog_and_decides() {
    use common::tmux::{Tmux, script};
    if !Tmux::available_or_skip() {
        return;
    }
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let server = runtime
        .block_on(dreamscope::sandbox::SandboxServer::start(
            Site::Classifieds,
            0,
        ))
        .expect("the site starts");
    let dir = tempfile::tempdir().unwrap();
    let run = script(
        dir.path(),
        &format!(
            "run --url '{}__lab/dialogs/listing' --offline --task 'Take down my bicycle listing' --autonomy manual --session-dir '{}'",
            server.url(),
            dir.path().join("sessions").display()
        ),
    );
    let tmux = Tmux::start("dialog", 120, 40, &run);
    let start = Duration::from_secs(90);
    let step = Duration::from_secs(30);
    let screen = tmux.wait_text("waiting for you", start);
    assert!(screen.contains("[button] [Take down]"), "{screen}");
    tmux.keys(&["a"]);
    let screen = tmux.wait_for("the dialog", start, |s| {
        s.contains("Dialog: confirm") && s.contains("waiting for you")
    });
    // The pane wraps the dialog block; the question line has its text whole.
    assert!(
        screen.contains("Dialog: confirm \"Delete this listing?"),
        "{screen}"
    );
    assert!(screen.contains("the page waits"), "{screen}");
    assert!(
        screen.contains(&format!(
            "needs you: accepting the confirm {DELETE_QUESTION:?}"
        )),
        "{screen}"
    );

    tmux.keys(&["e"]);
    tmux.wait_text("Override", step);
    for _ in 0..60 {
        tmux.keys(&["BSpace"]);
    }
    tmux.text("dismiss_dialog");
    tmux.keys(&["Enter"]);
    let screen = tmux.wait_for("the page after Cancel", start, |s| {
        s.contains("Kept the listing.") && s.contains("waiting for you")
    });
    assert!(!screen.contains("Dialog: confirm"), "{screen}");
    tmux.keys(&["q"]);
    tmux.wait_text("exit=", start);

    dreamscope::install_crypto_provider();
    let state: serde_json::Value = runtime.block_on(async {
        reqwest::get(format!("{}__state", server.url()))
            .await
            .unwrap()
            .json()
            .await
            .unwrap()
    });
    assert_eq!(state["dialog_lab"]["listing"], "listed", "{state}");
    assert_eq!(state["dialog_lab"]["kept"], 1, "{state}");
    runtime.block_on(server.shutdown());
}
