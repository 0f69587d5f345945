//! `dreamscope bench` end to end: the real binary, the sandbox, Chromium,
//! the offline models; a report per task and planner, shards that join; and
//! the library's runner (`bench::runner`) called without the binary.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use std::path::Path;
use std::process::{Command, Output};

fn dreamscope(dir: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_dreamscope"));
    cmd.env("XDG_STATE_HOME", dir.join("state"))
        .args([
            "bench",
            "--offline",
            "--max-steps",
            "4",
            "--tree-budget",
            "4",
        ])
        .arg("--session-dir")
        .arg(dir.join("sessions"));
    cmd
}

fn report(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn every_task_and_planner_is_run_evaluated_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (json, md) = (dir.path().join("r.json"), dir.path().join("r.md"));
    let out = dreamscope(dir.path())
        .args([
            "--only",
            "shop-nav-shoes",
            "--planner",
            "reactive,tree",
            "--jobs",
            "2",
        ])
        .arg("--out")
        .arg(&json)
        .arg("--markdown")
        .arg(&md)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let r = report(&json);
    let tasks = r["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 2, "{r}");
    for t in tasks {
        assert_eq!(t["task"], "shop-nav-shoes");
        assert!(t["pass"].is_boolean() && t["reason"].is_string(), "{t}");
        assert!(t["wall_ms"].as_u64().unwrap() > 0, "{t}");
    }
    // The reactive run is a session that replay opens.
    let reactive = tasks.iter().find(|t| t["planner"] == "reactive").unwrap();
    let session = reactive["session"].as_str().unwrap();
    assert!(
        Path::new(session).join("events.jsonl").is_file(),
        "{session}"
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.starts_with("planner"), "{table}");
    let md = std::fs::read_to_string(md).unwrap();
    assert!(md.starts_with("| planner | shop | overall |"), "{md}");
    assert!(
        md.contains("| tree |") && md.contains("| reactive |"),
        "{md}"
    );
}

#[test]
fn shard_reports_merge_into_the_whole_and_overlaps_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for shard in ["1/2", "2/2"] {
        let file = dir.path().join(format!("shard{}.json", &shard[..1]));
        let out = dreamscope(dir.path())
            .args([
                "--only",
                "shop-nav",
                "--planner",
                "reactive",
                "--shard",
                shard,
            ])
            .arg("--out")
            .arg(&file)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        files.push(file);
    }
    let sizes: Vec<usize> = files
        .iter()
        .map(|f| report(f)["tasks"].as_array().unwrap().len())
        .collect();
    let merged = dir.path().join("all.json");
    let out = Command::new(env!("CARGO_BIN_EXE_dreamscope"))
        .args(["bench", "merge"])
        .args(&files)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let all = report(&merged);
    let ids: std::collections::BTreeSet<&str> = all["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["task"].as_str().unwrap())
        .collect();
    assert_eq!(
        ids.len(),
        sizes.iter().sum::<usize>(),
        "no task twice, none lost"
    );
    assert_eq!(ids.len(), 5, "the five shop navigation tasks: {ids:?}");
    let out = Command::new(env!("CARGO_BIN_EXE_dreamscope"))
        .args(["bench", "merge"])
        .arg(&files[0])
        .arg(&files[0])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("more than one report"),
        "{}",
        stderr(&out)
    );
    let out = dreamscope(dir.path())
        .args(["--shard", "3/2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("not a shard"), "{}", stderr(&out));
}

/// Keeps what the runner tells, as the command line would print it.
#[derive(Default)]
struct Told(std::sync::Mutex<Vec<String>>);

impl dreamscope::bench::runner::Progress for Told {
    fn note(&self, text: &str) {
        self.0.lock().unwrap().push(format!("note: {text}"));
    }
    fn ran(&self, line: &str, done: usize, total: usize) {
        self.0
            .lock()
            .unwrap()
            .push(format!("{done}/{total} {line}"));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_library_s_runner_runs_a_sandbox_task_in_chromium_and_tells_its_caller() {
    use dreamscope::bench::runner::{self, Bench, Planner, RunSettings, Selection};
    use dreamscope::planner::PlannerKind;
    use std::sync::Arc;
    let dir = tempfile::tempdir().unwrap();
    let suite = dreamscope::bench::Suite::builtin().unwrap();
    let only = Selection {
        shard: None,
        only: Some("shop-nav-shoes".into()),
    };
    let tasks = runner::sandbox::select(&suite, &only).unwrap();
    let bench = Bench {
        roles: dreamscope::planner::offline::roles().unwrap(),
        masker: dreamscope::session::mask::Masker::new(),
        // Nothing on the sandbox needs the web.
        options: dreamscope::browser::BrowserOptions {
            local_only: true,
            ..Default::default()
        },
        settings: RunSettings {
            max_steps: 4,
            candidates: 3,
            sims: 1,
            samples: 2,
            horizon: 1,
            tree: Default::default(),
            session_dir: dir.path().join("sessions"),
        },
        planners: vec![Planner::Run(PlannerKind::Reactive)],
        jobs: 1,
    };
    let told = Arc::new(Told::default());
    let results = runner::sandbox::run(Arc::new(bench), &tasks, told.clone())
        .await
        .unwrap();
    let [result] = results.as_slice() else {
        panic!("one entry: {results:?}");
    };
    assert_eq!(
        (result.task.as_str(), result.planner.as_str()),
        ("shop-nav-shoes", "reactive")
    );
    assert_ne!(result.status, "error", "{result:?}");
    assert!(result.steps > 0 && result.wall_ms > 0, "{result:?}");
    let session = Path::new(result.session.as_deref().unwrap());
    assert!(
        session.starts_with(dir.path().join("sessions/reactive")),
        "{session:?}"
    );
    assert!(session.join("events.jsonl").is_file(), "{session:?}");
    let told = told.0.lock().unwrap();
    assert_eq!(told[0], "note: 1 tasks x 1 planners = 1 runs, 1 at a time");
    assert_eq!(told.len(), 2, "{told:?}");
    assert!(
        told[1].starts_with("1/1 [1/1] shop-nav-shoes reactive: "),
        "{told:?}"
    );
}
