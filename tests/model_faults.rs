//! Model faults as a user meets them, through the real binary on the
//! sandbox shop with the scripted server: a server answering `choices: []`
//! and a role that fails every attempt. Each failed call is retried within
//! `max_retries`, every HTTP attempt counts in `llm.requests` and
//! `llm_by_role`, and the failed call is a `call` event with its error.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::{dreamscope, stderr};

use std::path::Path;
use std::process::Output;

use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use serde_json::Value;

const MAX_RETRIES: u64 = 2;

fn answer(action: &str) -> String {
    format!("The search box is here. In summary, the next action I will perform is ```{action}```")
}

fn reward() -> Rule {
    Rule::role("reward").reply_with(|r| {
        vec![
            "Thoughts: fine.\nStatus: \"success\"\nOn the right track to success: \"yes\""
                .to_string();
            r.n as usize
        ]
    })
}

/// One step of `run --no-tui` on the shop against `server`; the summary
/// and the journal's events.
fn run_one_step(server: &ScriptedServer, dir: &Path) -> (Output, Value, Vec<Value>) {
    let models = dir.join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = {MAX_RETRIES}\ntimeout_secs = 30\n",
            server.base_url()
        ),
    )
    .unwrap();
    let run = dreamscope()
        .args(["run", "--no-tui", "--site", "shop", "--task", "Find socks"])
        .args(["--autonomy", "auto", "--candidates", "2", "--sims", "3"])
        .args(["--samples", "1", "--max-steps", "1", "--models"])
        .arg(&models)
        .arg("--session-dir")
        .arg(dir.join("sessions"))
        .output()
        .unwrap();
    let err = stderr(&run);
    assert!(!err.contains("panicked"), "{err}");
    let last = String::from_utf8_lossy(&run.stdout)
        .lines()
        .last()
        .map(str::to_string)
        .unwrap_or_else(|| panic!("no summary: {err}"));
    let summary: Value = serde_json::from_str(&last).unwrap();
    let session = Path::new(summary["session"].as_str().unwrap()).join("events.jsonl");
    let events = std::fs::read_to_string(session)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap()["event"].clone())
        .collect();
    (run, summary, events)
}

fn calls_of<'a>(events: &'a [Value], role: &str) -> Vec<&'a Value> {
    events
        .iter()
        .filter(|e| e["kind"] == "call" && e["call"]["role"] == role)
        .map(|e| &e["call"])
        .collect()
}

fn sent_by(server: &ScriptedServer, role: &str) -> Vec<u32> {
    server
        .requests()
        .iter()
        .filter(|r| r.role.as_deref() == Some(role))
        .map(|r| r.n)
        .collect()
}

#[tokio::test(flavor = "multi_thread")]
async fn a_policy_failing_every_attempt_is_counted_and_recorded_as_a_failed_call() {
    let server = ScriptedServer::start(
        Script::new().rule(Rule::role("policy").status(503, "the policy is overloaded")),
    )
    .await
    .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (run, summary, events) = run_one_step(&server, tmp.path());
    assert_eq!(summary["status"], "error", "{summary}\n{}", stderr(&run));
    let attempts = MAX_RETRIES + 1;
    assert_eq!(sent_by(&server, "policy").len() as u64, attempts);
    assert_eq!(summary["llm"]["requests"], attempts, "{summary}");
    assert_eq!(
        summary["llm_by_role"]["policy"]["requests"], attempts,
        "{summary}"
    );
    let calls = calls_of(&events, "policy");
    assert_eq!(calls.len(), 1, "one failed call: {calls:?}");
    assert_eq!(calls[0]["requests"], attempts);
    let error = calls[0]["error"].as_str().unwrap();
    assert!(
        error.contains("503") && error.contains("the policy is overloaded"),
        "{error}"
    );
    assert!(calls[0]["responses"].as_array().unwrap().is_empty());
    // The step line counts them too.
    let step: Value =
        serde_json::from_str(String::from_utf8_lossy(&run.stdout).lines().next().unwrap()).unwrap();
    assert_eq!(step["llm"]["requests"], attempts, "{step}");
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_policy_answering_no_choices_fails_once_after_its_retries_not_in_a_fan_out() {
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply_with(|_| Vec::new()))
            .rule(reward()),
    )
    .await
    .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    // 20 proposal samples: one request with n = 20 per attempt.
    let (run, summary, events) = run_one_step(&server, tmp.path());
    let sent = sent_by(&server, "policy");
    assert_eq!(sent.len() as u64, MAX_RETRIES + 1, "{sent:?}");
    assert!(sent.iter().all(|&n| n == 20), "{sent:?}");
    assert_eq!(summary["status"], "error", "{summary}\n{}", stderr(&run));
    let message = summary["error"].as_str().unwrap();
    assert!(message.contains("answered 0 choices"), "{message}");
    assert!(!message.contains("proposals could be read"), "{message}");
    assert_eq!(
        summary["llm_by_role"]["policy"]["requests"],
        MAX_RETRIES + 1
    );
    let calls = calls_of(&events, "policy");
    assert_eq!(calls.len(), 1);
    assert!(
        calls[0]["error"]
            .as_str()
            .unwrap()
            .contains("answered 0 choices")
    );
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_world_model_answering_no_choices_is_a_failed_call_with_its_attempts_counted() {
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply_with(|r| {
                let id = common::id_of_line_with(&r.text, "[combobox] [Search products]");
                vec![answer(&format!("type [{id}] [socks] [1]")); r.n as usize]
            }))
            .rule(Rule::role("refiner").reply(["0: fine\nSelected actions: 0"]))
            .rule(Rule::role("world_model").reply_with(|_| Vec::new()))
            .rule(reward()),
    )
    .await
    .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (run, summary, events) = run_one_step(&server, tmp.path());
    let sent = sent_by(&server, "world_model");
    let calls = calls_of(&events, "world_model");
    assert!(!calls.is_empty(), "{}", stderr(&run));
    assert_eq!(
        sent.len() as u64,
        calls.len() as u64 * (MAX_RETRIES + 1),
        "each call tried {} times, no single-sample fan out: {sent:?}",
        MAX_RETRIES + 1
    );
    assert!(
        sent.iter().all(|&n| n == 3),
        "sims = 3 in one request: {sent:?}"
    );
    for call in &calls {
        assert_eq!(call["requests"], MAX_RETRIES + 1);
        assert!(
            call["error"]
                .as_str()
                .unwrap()
                .contains("answered 0 choices"),
            "{call}"
        );
    }
    assert_eq!(
        summary["llm_by_role"]["world_model"]["requests"],
        sent.len() as u64,
        "{summary}"
    );
    // The failure is shown on the trajectories of the candidate.
    assert!(
        events.iter().any(|e| e["kind"] == "failed"
            && e["error"]
                .as_str()
                .unwrap_or("")
                .contains("answered 0 choices")),
        "a failed trajectory"
    );
    server.shutdown().await;
}
