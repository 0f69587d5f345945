//! MiniWoB++ as published, run by `dreamscope bench --suite miniwob:DIR` in real Chromium
//! on loopback: the task pages load (`bench check`), each episode starts from a recorded
//! seed under a raised time limit, and the reward is the one the page's core gave.
//!
//! The pages come from the `miniwob` wheel that `.ci/run` unpacks under
//! `$DREAMSCOPE_CACHE/data/miniwob` (default `~/.cache/dreamscope`); without it these tests
//! say they skipped, unless DREAMSCOPE_REQUIRE_BENCH_DATA=1 makes that a failure.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::path::{Path, PathBuf};

use dreamscope::llm::scripted::{Rule, Script, ScriptedRequest, ScriptedServer};
use serde_json::Value;

use common::{dreamscope, stderr};

/// The folder that holds `miniwob/` and `core/`, or None (after saying so) when absent.
fn miniwob_html() -> Option<PathBuf> {
    let cache = std::env::var_os("DREAMSCOPE_CACHE")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/dreamscope")))
        .unwrap_or_default();
    let dir = cache.join("data/miniwob/miniwob/html");
    if dir.join("core/core.js").is_file() {
        return Some(dir);
    }
    let why = format!(
        "no MiniWoB++ pages at {} (scripts/setup or .ci/run fetches them)",
        dir.display()
    );
    assert!(
        std::env::var("DREAMSCOPE_REQUIRE_BENCH_DATA").as_deref() != Ok("1"),
        "{why}, and DREAMSCOPE_REQUIRE_BENCH_DATA=1"
    );
    eprintln!("SKIPPED: {why}");
    None
}

/// A MiniWoB++ folder with only `tasks` and the files they load, copied from `html`.
fn folder_of(html: &Path, tasks: &[&str], into: &Path) -> PathBuf {
    let root = into.join("html");
    for rel in [
        "core/core.js",
        "core/core.css",
        "core/d3.v3.min.js",
        "common/ui_utils.js",
    ]
    .into_iter()
    .map(String::from)
    .chain(tasks.iter().map(|t| format!("miniwob/{t}.html")))
    {
        let to = root.join(&rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(html.join(&rel), &to).unwrap();
    }
    root
}

fn objective(prompt: &str) -> String {
    prompt
        .lines()
        .find_map(|l| l.strip_prefix("OBJECTIVE: "))
        .unwrap_or_default()
        .trim()
        .to_string()
}

fn quoted(text: &str) -> Option<String> {
    let start = text.find('"')? + 1;
    let len = text[start..].find('"')?;
    Some(text[start..start + len].to_string())
}

/// The id of the element line `[ID] [ROLE] [NAME...` with that role and name.
fn element(prompt: &str, role: &str, name: &str) -> Option<String> {
    let tail = format!("] [{role}] [{name}");
    prompt
        .lines()
        .find(|l| l.starts_with('[') && l.contains(&tail))
        .and_then(|l| l.strip_prefix('['))
        .and_then(|l| l.split(']').next())
        .map(String::from)
}

/// A policy that does what the page's instruction says, as a person reading it would:
/// the button or link it names, or the text it quotes typed in and submitted.
fn follow_the_instruction(r: &ScriptedRequest) -> Vec<String> {
    let task = objective(&r.text);
    let target = quoted(&task).unwrap_or_default();
    let action = if task.starts_with("Click on the link") {
        // MiniWoB++'s links are spans with a click handler: clickable, not link.
        element(&r.text, "link", &target)
            .or_else(|| element(&r.text, "clickable", &target))
            .map(|id| format!("click [{id}]"))
    } else if task.starts_with("Click on the") {
        element(&r.text, "button", &target).map(|id| format!("click [{id}]"))
    } else if task.starts_with("Enter") {
        let field = r
            .text
            .lines()
            .find(|l| l.starts_with('[') && l.contains("] [textbox]"));
        match field {
            Some(line) if line.contains(&target) => {
                element(&r.text, "button", "Submit").map(|id| format!("click [{id}]"))
            }
            Some(line) => {
                let id = line[1..].split(']').next().unwrap_or("0");
                Some(format!("type [{id}] [{target}] [0]"))
            }
            None => None,
        }
    } else {
        None
    };
    let action = action.unwrap_or_else(|| format!("stop [I cannot follow: {task}]"));
    vec![
        format!(
            "The page asks for it. In summary, the next action I will perform is ```{action}```"
        );
        r.n.max(1) as usize
    ]
}

fn models_toml(server: &ScriptedServer, dir: &Path) -> PathBuf {
    let path = dir.join("models.toml");
    std::fs::write(
        &path,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\ntimeout_secs = 30\n",
            server.base_url()
        ),
    )
    .unwrap();
    path
}

/// Runs `bench` on `root` with `extra` arguments; the JSON report's entries.
fn bench(root: &Path, dir: &Path, name: &str, extra: &[String]) -> Vec<Value> {
    let out = dir.join(format!("{name}.json"));
    let run = dreamscope()
        .arg("bench")
        .arg("--suite")
        .arg(format!("miniwob:{}", root.display()))
        .args(extra)
        .arg("--session-dir")
        .arg(dir.join(format!("sessions-{name}")))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = stderr(&run);
    assert!(run.status.success(), "{err}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let table = String::from_utf8_lossy(&run.stdout);
    // The table has MiniWoB++'s own measure: the mean of the pages' rewards per planner.
    let rewards: Vec<f64> = report["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["reward"].as_f64())
        .collect();
    let mean = rewards.iter().sum::<f64>() / rewards.len() as f64;
    let row = format!("{:>8} {mean:>11.3}", rewards.len());
    assert!(
        table.contains("mean reward") && table.contains(&row),
        "no `{row}` in\n{table}"
    );
    report["tasks"].as_array().unwrap().clone()
}

/// The instruction an entry's run was given, as its session recorded it.
fn instruction(entry: &Value) -> String {
    let session = Path::new(entry["session"].as_str().expect("a session"));
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap())
            .unwrap();
    meta["task"].as_str().unwrap_or_default().to_string()
}

/// The texts of the first page the run observed: the episode's problem.
fn first_page(entry: &Value) -> Vec<String> {
    let session = Path::new(entry["session"].as_str().expect("a session"));
    let events = std::fs::read_to_string(session.join("events.jsonl")).unwrap();
    let observed = events
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .find(|e| e["event"]["kind"] == "observed")
        .expect("an observation");
    observed["event"]["observation"]["elements"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["name"].as_str())
        // The timer's text moves on by itself.
        .filter(|n| !n.starts_with("Time left"))
        .map(String::from)
        .collect()
}

#[test]
fn bench_check_loads_every_published_task_page() {
    let Some(html) = miniwob_html() else { return };
    let out = dreamscope()
        .args(["bench", "check", "--json", "--suite"])
        .arg(format!("miniwob:{}", html.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let check: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(check["tasks"], 130, "{check}");
    assert_eq!(check["loaded"], 130, "{check}");
    assert_eq!(check["refused"], serde_json::json!([]));
    assert_eq!(check["by_site"]["miniwob"], 130);
}

#[test]
fn a_page_that_lost_its_core_is_refused_by_name() {
    let Some(html) = miniwob_html() else { return };
    let dir = tempfile::tempdir().unwrap();
    let root = folder_of(&html, &["click-button", "click-link"], dir.path());
    std::fs::remove_file(root.join("core/core.js")).unwrap();
    let out = dreamscope()
        .args(["bench", "check", "--suite"])
        .arg(format!("miniwob:{}", root.display()))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("2 tasks, 0 loaded, 2 refused"), "{text}");
    assert!(
        text.contains("click-link: core/core.js is missing"),
        "{text}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_policy_that_follows_the_instruction_earns_the_pages_reward_and_seeds_repeat() {
    let Some(html) = miniwob_html() else { return };
    let dir = tempfile::tempdir().unwrap();
    let root = folder_of(
        &html,
        &["click-button", "click-link", "enter-text"],
        dir.path(),
    );
    let server = ScriptedServer::start(
        Script::new().rule(Rule::role("policy").reply_with(follow_the_instruction)),
    )
    .await
    .unwrap();
    let models = models_toml(&server, dir.path());
    let with = |more: &[&str]| -> Vec<String> {
        [
            "--planner",
            "reactive",
            "--samples",
            "1",
            "--max-steps",
            "4",
            "--models",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([models.display().to_string()])
        .chain(more.iter().map(|s| s.to_string()))
        .collect()
    };
    let (root2, dir2) = (root.clone(), dir.path().to_path_buf());
    let args = with(&["--episodes", "2", "--seed", "5", "--episode-time", "123"]);
    let first = tokio::task::spawn_blocking(move || bench(&root2, &dir2, "first", &args))
        .await
        .unwrap();
    let ids: Vec<&str> = first.iter().map(|e| e["task"].as_str().unwrap()).collect();
    assert_eq!(
        ids,
        [
            "click-button#1",
            "click-button#2",
            "click-link#1",
            "click-link#2",
            "enter-text#1",
            "enter-text#2"
        ]
    );
    for e in &first {
        let task = e["task"].as_str().unwrap();
        assert_eq!(e["suite"], "miniwob");
        assert_eq!(e["pass"], true, "{e}");
        assert_eq!(e["status"], "episode_ended", "the page ended it: {e}");
        let reward = e["reward"].as_f64().unwrap();
        // Every one of these pages discounts by time: a reward under 1, but barely,
        // since the limit was raised to 123 s.
        assert!(reward > 0.9 && reward < 1.0, "{task}: {reward}");
        assert_eq!(
            e["steps"],
            if task.starts_with("enter") { 2 } else { 1 },
            "{e}"
        );
        let episode = e["episode"].as_u64().unwrap();
        assert_eq!(e["seed"].as_u64().unwrap(), 5 + episode - 1);
        let instruction = instruction(e);
        assert!(!instruction.is_empty(), "{e}");
        // The page's timer shows the raised limit from the first observation on.
        let events =
            std::fs::read_to_string(Path::new(e["session"].as_str().unwrap()).join("events.jsonl"))
                .unwrap();
        assert!(events.contains("/ 123sec"), "{task}: no raised limit");
    }

    // The same seeds again: the same problems, so the same instructions.
    let (root2, dir2) = (root.clone(), dir.path().to_path_buf());
    let args = with(&["--episodes", "2", "--seed", "5", "--only", "click-button"]);
    let again = tokio::task::spawn_blocking(move || bench(&root2, &dir2, "again", &args))
        .await
        .unwrap();
    assert_eq!(again.len(), 2);
    for e in &again {
        let before = first.iter().find(|f| f["task"] == e["task"]).unwrap();
        assert_eq!(instruction(e), instruction(before), "{}", e["task"]);
        assert_eq!(first_page(e), first_page(before), "{}", e["task"]);
        assert_eq!(e["seed"], before["seed"]);
    }
    // Another seed of the same task is another problem (the instruction alone may
    // coincide: click-link under seeds 5 and 6 both ask for the link "at").
    for pair in first.chunks(2) {
        assert_ne!(
            first_page(&pair[0]),
            first_page(&pair[1]),
            "{}",
            pair[0]["task"]
        );
    }
    server.shutdown().await;
}

#[test]
fn the_offline_models_run_episodes_and_the_report_has_the_pages_rewards() {
    let Some(html) = miniwob_html() else { return };
    let dir = tempfile::tempdir().unwrap();
    let root = folder_of(
        &html,
        &["click-button", "click-link", "enter-text"],
        dir.path(),
    );
    let entries = bench(
        &root,
        dir.path(),
        "offline",
        &[
            "--offline",
            "--planner",
            "reactive",
            "--max-steps",
            "3",
            "--seed",
            "11",
        ]
        .map(String::from),
    );
    assert_eq!(entries.len(), 3);
    for e in &entries {
        let reward = e["reward"].as_f64().expect("every episode has a reward");
        assert!((-1.0..=1.0).contains(&reward), "{e}");
        assert_eq!(e["pass"], reward > 0.0, "success is a positive reward: {e}");
        assert_eq!(e["seed"], 11);
        let reason = e["reason"].as_str().unwrap();
        assert!(
            reason.starts_with("the page gave reward") || reason.contains("did not end"),
            "{e}"
        );
    }
    // The lexical policy matches the instruction's quoted label to the button's name.
    let button = entries
        .iter()
        .find(|e| e["task"] == "click-button#1")
        .unwrap();
    assert_eq!(button["pass"], true, "{button}");
}

#[test]
fn shards_split_episodes_and_their_reports_merge_without_overlap() {
    let Some(html) = miniwob_html() else { return };
    let dir = tempfile::tempdir().unwrap();
    let root = folder_of(&html, &["click-button"], dir.path());
    let run = |shard: &str, name: &str| {
        bench(
            &root,
            dir.path(),
            name,
            &[
                "--offline",
                "--planner",
                "reactive",
                "--max-steps",
                "2",
                "--episodes",
                "2",
                "--seed",
                "3",
                "--shard",
                shard,
            ]
            .map(String::from),
        )
    };
    let (a, b) = (run("1/2", "shard1"), run("2/2", "shard2"));
    assert_eq!((a.len(), b.len()), (1, 1), "one episode in each shard");
    let merged = dreamscope()
        .args(["bench", "merge"])
        .arg(dir.path().join("shard1.json"))
        .arg(dir.path().join("shard2.json"))
        .arg("--out")
        .arg(dir.path().join("merged.json"))
        .output()
        .unwrap();
    assert!(merged.status.success(), "{}", stderr(&merged));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("merged.json")).unwrap())
            .unwrap();
    let got: Vec<(String, u64)> = report["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["task"].as_str().unwrap().to_string(),
                e["seed"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            ("click-button#1".to_string(), 3),
            ("click-button#2".to_string(), 4)
        ]
    );
}
