//! `dreamscope bench --suite mind2web:FILE` in real Chromium, with an Online-Mind2Web
//! file whose websites are the sandbox shop on loopback: each run goes only to its
//! website, and afterwards the `[judge]` role (a scripted model here) gives the run a
//! verdict in WebJudge's stages; the verdict and its reasons reach the report and the
//! session's journal.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::path::Path;

use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::sandbox::{SandboxServer, Site};
use serde_json::Value;

use common::{dreamscope, stderr};

fn write_tasks(dir: &Path, shop: &str) -> std::path::PathBuf {
    let path = dir.join("tasks.jsonl");
    let lines = [
        serde_json::json!({"task_id": "m2w-charger", "confirmed_task": "Find the price of the Voltra Portable Charger",
            "website": shop, "reference_length": 3, "level": "easy"}),
        serde_json::json!({"task_id": "m2w-kettle", "confirmed_task": "Add the Aurora Kettle to the cart",
            "website": shop, "reference_length": 5, "level": "medium"}),
        // Published files hold tasks a harness cannot run; they are counted, not run.
        serde_json::json!({"task_id": "m2w-nowhere", "confirmed_task": "Do something"}),
    ];
    let text: Vec<String> = lines.iter().map(Value::to_string).collect();
    std::fs::write(&path, text.join("\n") + "\n").unwrap();
    path
}

/// The judge says what it was asked about: the charger run passes, the kettle run does
/// not, each with its reasons; the policy stops at once with an answer.
fn script() -> Script {
    Script::new()
        .rule(Rule::role("policy").reply_with(|r| {
            vec![
                "Nothing to click. In summary, the next action I will perform is ```stop [$39.99]```"
                    .to_string();
                r.n.max(1) as usize
            ]
        }))
        .rule(
            Rule::role("judge")
                .and_containing("list its key points")
                .reply_with(|r| {
                    let point = if r.text.contains("Voltra") {
                        "the price of the Voltra Portable Charger is given"
                    } else {
                        "the Aurora Kettle is in the cart"
                    };
                    vec![format!("Key points:\n1. {point}")]
                }),
        )
        .rule(
            Rule::role("judge")
                .and_containing("This is screenshot")
                .reply(["Thoughts: the shop's home page, with its products\nScore: 4"]),
        )
        .rule(
            Rule::role("judge")
                .and_containing("Why each screenshot was picked")
                .reply_with(|r| {
                    vec![if r.text.contains("Voltra") {
                        "Thoughts: the answer names the charger's price.\nStatus: \"success\"".into()
                    } else {
                        "Thoughts: no kettle was ever added; the run stopped on the home page.\nStatus: \"failure\"".into()
                    }]
                }),
        )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mind2web_file_over_the_sandbox_is_judged_and_the_verdict_reaches_report_and_session() {
    let shop = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let models_server = ScriptedServer::start(script()).await.unwrap();
    let dir = tempfile::tempdir().unwrap();
    let tasks = write_tasks(dir.path(), shop.url());
    let models = dir.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\ntimeout_secs = 30\n",
            models_server.base_url()
        ),
    )
    .unwrap();

    let check = dreamscope()
        .args(["bench", "check", "--json", "--suite"])
        .arg(format!("mind2web:{}", tasks.display()))
        .output()
        .unwrap();
    let counts: Value = serde_json::from_slice(&check.stdout).unwrap();
    assert_eq!(
        (counts["tasks"].as_u64(), counts["loaded"].as_u64()),
        (Some(3), Some(2))
    );
    assert_eq!(counts["refused"][0]["id"], "m2w-nowhere");
    assert_eq!(counts["by_site"]["127.0.0.1"], 2, "{counts}");

    let out = dir.path().join("report.json");
    let (tasks2, models2, out2, sessions) = (
        tasks.clone(),
        models.clone(),
        out.clone(),
        dir.path().join("sessions"),
    );
    let run = tokio::task::spawn_blocking(move || {
        dreamscope()
            .arg("bench")
            .arg("--suite")
            .arg(format!("mind2web:{}", tasks2.display()))
            .args([
                "--planner",
                "reactive",
                "--samples",
                "1",
                "--max-steps",
                "3",
                "--models",
            ])
            .arg(&models2)
            .arg("--session-dir")
            .arg(&sessions)
            .arg("--out")
            .arg(&out2)
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    let err = stderr(&run);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("skipping m2w-nowhere: no website"), "{err}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let entries = report["tasks"].as_array().unwrap();
    assert_eq!(entries.len(), 2, "{report}");
    let entry = |id: &str| entries.iter().find(|e| e["task"] == id).unwrap();

    let charger = entry("m2w-charger");
    assert_eq!(charger["suite"], "mind2web");
    assert_eq!(charger["pass"], true, "{charger}");
    assert_eq!(charger["site"], "127.0.0.1");
    let reason = charger["reason"].as_str().unwrap();
    assert!(
        reason.contains("the answer names the charger's price"),
        "{reason}"
    );
    assert!(
        reason.contains("the price of the Voltra Portable Charger is given"),
        "{reason}"
    );
    assert!(reason.contains("screenshots looked at: 1"), "{reason}");
    // The policy's call and the judge's three (key points, one screenshot, verdict).
    assert_eq!(charger["requests"], 4, "{charger}");

    let kettle = entry("m2w-kettle");
    assert_eq!(kettle["pass"], false, "{kettle}");
    assert!(
        kettle["reason"]
            .as_str()
            .unwrap()
            .contains("no kettle was ever added"),
        "{kettle}"
    );

    // The journal ends with the verdict, reasons and key points included.
    let events = std::fs::read_to_string(
        Path::new(charger["session"].as_str().unwrap()).join("events.jsonl"),
    )
    .unwrap();
    let last: Value = serde_json::from_str(events.lines().last().unwrap()).unwrap();
    assert_eq!(last["event"]["kind"], "verdict", "{last}");
    let verdict = &last["event"]["verdict"];
    assert_eq!(verdict["pass"], true);
    assert_eq!(verdict["lexical"], false);
    assert_eq!(verdict["picked"][0]["index"], 0);
    assert_eq!(verdict["picked"][0]["score"], 4);

    // The verdict saw the picked screenshot, and the screenshot stage saw only its own.
    let seen = models_server.requests();
    let verdicts: Vec<_> = seen
        .iter()
        .filter(|r| r.text.contains("Why each screenshot was picked"))
        .collect();
    assert_eq!(verdicts.len(), 2);
    assert!(
        verdicts.iter().all(|r| r.images == 1),
        "one picked screenshot each"
    );
    assert!(
        verdicts
            .iter()
            .any(|r| r.text.contains("The agent's final answer: $39.99")),
        "the answer reaches the verdict"
    );
    models_server.shutdown().await;
    shop.shutdown().await;
}

#[test]
fn offline_the_verdict_is_lexical_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let shop = rt.block_on(SandboxServer::start(Site::Shop, 0)).unwrap();
    let tasks = write_tasks(dir.path(), shop.url());
    let out = dir.path().join("report.json");
    let run = dreamscope()
        .arg("bench")
        .arg("--suite")
        .arg(format!("mind2web:{}", tasks.display()))
        .args([
            "--offline",
            "--planner",
            "reactive",
            "--max-steps",
            "2",
            "--only",
            "charger",
        ])
        .arg("--session-dir")
        .arg(dir.path().join("sessions"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = stderr(&run);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("the judge is OFFLINE"), "{err}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let e = &report["tasks"][0];
    let reason = e["reason"].as_str().unwrap();
    assert!(reason.starts_with("judge: [offline] lexical"), "{reason}");
    rt.block_on(shop.shutdown());
}
