//! Tree search beside the dreamer at a fixed model latency: the real binary's
//! `bench` on built-in sandbox tasks, every model call answered by the
//! scripted server after 300 ms with answers read off the prompt (links and
//! buttons that share words with the objective; pages judged by how much of
//! the objective their title and URL name). It measures wall time and
//! requests per task, not success: the answers are no model's.
//!
//! Ignored by default (minutes of wall time):
//! `cargo test --test chromium tree_bench -- --ignored --nocapture`; `TREE_BENCH_TASKS`
//! (comma-separated ids) picks the tasks, `TREE_BENCH_OUT` keeps the report.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use std::collections::BTreeSet;
use std::time::Duration;

use dreamscope::llm::scripted::{Rule, Script, ScriptedRequest, ScriptedServer};

const LATENCY: Duration = Duration::from_millis(300);

fn words(text: &str) -> BTreeSet<String> {
    text.split(|c: char| !c.is_alphanumeric())
        .filter(|w| w.len() > 2)
        .map(str::to_lowercase)
        .collect()
}

fn objective(r: &ScriptedRequest) -> String {
    r.text
        .lines()
        .find_map(|l| l.strip_prefix("OBJECTIVE: "))
        .unwrap_or_default()
        .to_string()
}

fn page_line(r: &ScriptedRequest, label: &str) -> String {
    r.text
        .lines()
        .find_map(|l| l.strip_prefix(label))
        .unwrap_or_default()
        .to_string()
}

/// How much of the objective the page's title and URL name (0..1).
fn coverage(r: &ScriptedRequest) -> f64 {
    let goal = words(&objective(r));
    let page = words(&format!(
        "{} {}",
        page_line(r, "Title: "),
        page_line(r, "URL: ")
    ));
    if goal.is_empty() {
        return 0.0;
    }
    goal.intersection(&page).count() as f64 / goal.len() as f64
}

/// `[12] [link] [Shoes]` lines: (id, role, name).
fn elements(r: &ScriptedRequest) -> Vec<(u32, String, String)> {
    r.text
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix('[')?;
            let (id, rest) = rest.split_once("] [")?;
            let (role, rest) = rest.split_once("] [")?;
            let name = rest.split(']').next()?;
            Some((id.parse().ok()?, role.to_string(), name.to_string()))
        })
        .collect()
}

/// Links and buttons by how many of the objective's words they name.
fn ranked(r: &ScriptedRequest) -> Vec<(u32, String)> {
    let goal = words(&objective(r));
    let mut scored: Vec<(usize, u32, String)> = elements(r)
        .into_iter()
        .filter(|(_, role, _)| role == "link" || role == "button")
        .map(|(id, _, name)| (words(&name).intersection(&goal).count(), id, name))
        .filter(|(score, _, _)| *score > 0)
        .collect();
    scored.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    scored
        .into_iter()
        .take(6)
        .map(|(_, id, name)| (id, name))
        .collect()
}

fn answer(action: &str) -> String {
    format!("Thinking it over.\nIn summary, the next action I will perform is ```{action}```")
}

fn policy(r: &ScriptedRequest) -> Vec<String> {
    let n = r.n.max(1) as usize;
    let options = ranked(r);
    let asks = objective(r)
        .split_whitespace()
        .next()
        .is_some_and(|w| ["What", "How", "Which", "Who"].contains(&w));
    if r.text.contains("IMAGINED SO FAR") {
        let said = match options.first() {
            Some((_, name)) => format!("click the '{name}' link"),
            None => "scroll down the page".to_string(),
        };
        return vec![answer(&said); n];
    }
    let mut actions: Vec<String> = options
        .iter()
        .map(|(id, _)| format!("click [{id}]"))
        .collect();
    if asks && coverage(r) >= 0.5 {
        actions.insert(0, format!("stop [{}]", page_line(r, "Title: ")));
    }
    if actions.is_empty() {
        actions.push("scroll [down]".into());
    }
    // The first option most often, the others less: a spread of samples.
    let weights: Vec<usize> = (0..actions.len()).map(|i| actions.len() - i).collect();
    let pool: Vec<&String> = actions
        .iter()
        .zip(&weights)
        .flat_map(|(a, &w)| std::iter::repeat_n(a, w))
        .collect();
    (0..n).map(|i| answer(pool[i % pool.len()])).collect()
}

fn judgement(r: &ScriptedRequest) -> Vec<String> {
    let c = coverage(r);
    (0..r.n.max(1))
        .map(|i| {
            let (status, track) = if c >= 0.6 && i % 2 == 0 {
                ("success", "yes")
            } else if c >= 0.3 || i % 3 == 0 {
                ("failure", "yes")
            } else {
                ("failure", "no")
            };
            format!(
                "Thoughts: the page names {:.0}% of the objective.\nStatus: \"{status}\"\nOn the right track to success: \"{track}\"",
                c * 100.0
            )
        })
        .collect()
}

fn script() -> Script {
    Script::new()
        .rule(Rule::role("policy").reply_with(policy).latency(LATENCY))
        .rule(
            Rule::role("refiner")
                .reply(["Every candidate could help.\nSelected actions: 0;1;2;3;4"])
                .latency(LATENCY),
        )
        .rule(
            Rule::role("world_model")
                .reply_with(|r| {
                    vec![
                        "State changes: the page shows what the element leads to.".to_string();
                        r.n.max(1) as usize
                    ]
                })
                .latency(LATENCY),
        )
        .rule(Rule::role("reward").reply_with(judgement).latency(LATENCY))
}

#[test]
#[ignore = "minutes of wall time; run it for the benchmark numbers"]
fn tree_search_beside_the_dreamer_at_300_ms_per_call() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let server = runtime.block_on(ScriptedServer::start(script())).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\nmax_retries = 0\nmax_concurrency = 64\ntimeout_secs = 120\n",
            server.base_url()
        ),
    )
    .unwrap();
    let tasks = std::env::var("TREE_BENCH_TASKS").unwrap_or_else(|_| {
        "shop-nav-shoes,shop-info-charger-price,forum-nav-programming,classifieds-nav-bikes".into()
    });
    let out = std::env::var("TREE_BENCH_OUT")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| dir.path().join("report.json"));
    let mut rows = Vec::new();
    for task in tasks.split(',') {
        let json = dir.path().join(format!("{task}.json"));
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_dreamscope"))
            .env("XDG_STATE_HOME", dir.path().join("state"))
            .args(["bench", "--planner", "tree,dreamer", "--only", task])
            .arg("--models")
            .arg(&models)
            .arg("--session-dir")
            .arg(dir.path().join("sessions"))
            .arg("--out")
            .arg(&json)
            .status()
            .unwrap();
        assert!(status.success(), "bench on {task}");
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        rows.extend(
            report["tasks"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|t| t["task"] == task)
                .cloned(),
        );
    }
    let merged = serde_json::json!({
        "format": 1,
        "models": "scripted, every call answered after 300 ms",
        "tasks": rows,
    });
    std::fs::write(&out, serde_json::to_string_pretty(&merged).unwrap()).unwrap();
    let report: dreamscope::bench::report::BenchReport = serde_json::from_value(merged).unwrap();
    println!("{}", report.table());
    for t in &report.tasks {
        println!(
            "{} {}: {} steps, {:.1} s, {} requests, search {:?}",
            t.task,
            t.planner,
            t.steps,
            t.wall_ms as f64 / 1000.0,
            t.requests,
            t.search
        );
    }
    let pairs = report
        .tree_beside_dreamer()
        .expect("tree and dreamer on every task");
    assert_eq!(pairs.len(), 2 + tasks.split(',').count());
    for t in report.tasks.iter().filter(|t| t.planner == "tree") {
        let s = t.search.expect("a tree run reports its searches");
        assert!(s.max_nodes_per_search <= s.budget, "{t:?}");
    }
    runtime.block_on(server.shutdown());
}
