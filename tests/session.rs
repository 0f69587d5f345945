//! Sessions: the journal's round trip and kill-safety, secrecy,
//! bad input, replay, exports, re-simulation and intrinsic evaluation.
//! Real Chromium, real HTTP on loopback, the real sandbox; models only
//! through the scripted server or the offline ones.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::{dreamscope, files_under, stderr};

use std::io::{BufRead, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::sync::Arc;
use std::time::Duration;

use base64::Engine as _;

use dreamscope::browser::{Browser, BrowserOptions, CdpBrowser, ObserveOptions};
use dreamscope::domain::diff::ObservationDiff;
use dreamscope::domain::{
    Action, Candidate, DecidedBy, Element, ElementId, ImaginedStep, Observation, ScoreSample,
    Screenshot, TrajectoryState, Verdict,
};
use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
use dreamscope::llm::{ApiKey, OpenAiCompatible, OpenAiConfig};
use dreamscope::planner::Emitter;
use dreamscope::planner::decide::{Decision, GateDecider};
use dreamscope::planner::gate::{Autonomy, GateRules, GateVerdict};
use dreamscope::planner::llm_roles::{LlmPolicy, LlmRefiner, LlmReward, LlmRole, LlmWorldModel};
use dreamscope::planner::prompts::Prompts;
use dreamscope::planner::report::{
    CandidateReport, Comparison, LlmTotals, RunStatus, RunSummary, StepReport, StepTiming,
    TrajectoryReport,
};
use dreamscope::planner::run::{RunConfig, run_with};
use dreamscope::planner::{PlanEvent, PlannerKind, RoleDescriptions, Roles, Settings};
use dreamscope::sandbox::{SandboxServer, Site};
use dreamscope::session::intrinsic::{EvalSettings, IntrinsicState, evaluate};
use dreamscope::session::mask::Masker;
use dreamscope::session::resimulate::resimulate;
use dreamscope::session::{
    FORMAT_VERSION, ModelIds, Recorder, Session, SessionMeta, SessionSettings, session_folder_name,
    spawn_recorder,
};

const TINY_PNG: &str = "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg==";

fn tiny_png() -> Vec<u8> {
    base64::engine::general_purpose::STANDARD
        .decode(TINY_PNG)
        .unwrap()
}

fn meta(task: &str) -> SessionMeta {
    SessionMeta {
        format: FORMAT_VERSION,
        dreamscope: "test".into(),
        created: "2025-01-01T00:00:00Z".into(),
        task: task.into(),
        start_url: "http://127.0.0.1:9/".into(),
        settings: SessionSettings::from(Settings::default()),
        max_steps: 5,
        autonomy: "manual".into(),
        models: ModelIds::default(),
        offline: false,
        browser: None,
        note: None,
    }
}

fn link(id: u32, name: &str) -> Element {
    Element {
        id: Some(ElementId(id)),
        role: "link".into(),
        name: name.into(),
        ..Element::default()
    }
}

fn page(title: &str) -> Observation {
    Observation {
        url: format!("http://127.0.0.1:9/{title}"),
        title: title.into(),
        elements: vec![link(1, "Shoes"), link(2, "Hats"), link(3, "Sign in")],
        screenshot: Some(Screenshot { png: tiny_png() }),
        ..Observation::default()
    }
}

fn click(id: u32) -> Action {
    Action::Click { id: ElementId(id) }
}

fn candidate(action: Action, value: f64, change: &str) -> CandidateReport {
    let verdict = if value >= 1.0 {
        Verdict::Success
    } else {
        Verdict::Failure
    };
    CandidateReport {
        action: action.clone(),
        prior: 0.5,
        count: 2,
        value: Some(value),
        refined_out: false,
        trajectories: vec![TrajectoryReport {
            steps: vec![ImaginedStep {
                action: Some(action),
                said: None,
                change: change.into(),
            }],
            score: Some(value),
            samples: vec![ScoreSample {
                verdict: Some(verdict),
                on_track: Some(false),
                reasoning: "because".into(),
                counts_zero: false,
            }],
            state: TrajectoryState::Scored,
            error: None,
        }],
        direct_samples: Vec::new(),
    }
}

/// A one-step session: click [1] chosen by `decided_by`, click [2] the other
/// candidate, a prediction with one unsupported claim.
fn craft_session(parent: &Path, task: &str, decided_by: DecidedBy) -> PathBuf {
    let dir = parent.join("crafted");
    let mut r = Recorder::create(&dir, &meta(task)).unwrap();
    let before = page("home");
    let after = page("shoes");
    let comparison = Comparison {
        predicted: vec!["State changes: the \"Shoes\" page and a \"Checkout\" button".into()],
        actual: ObservationDiff {
            url: Some((before.url.clone(), after.url.clone())),
            title: Some(("home".into(), "shoes".into())),
            added: vec!["[heading] [Shoes]".into()],
            removed: Vec::new(),
            changed: Vec::new(),
        },
        unsupported: vec!["Checkout".into()],
    };
    let report = StepReport {
        step: 1,
        url: before.url.clone(),
        candidates: vec![
            candidate(click(1), 1.0, "State changes: the Shoes page <b>opens</b>"),
            candidate(click(2), 0.0, "State changes: the Hats page opens"),
        ],
        chosen: Some(click(1)),
        target: None,
        decided_by: Some(decided_by),
        gate: Some(GateVerdict::Execute),
        executed: true,
        error: None,
        timing_ms: StepTiming {
            observe: 1,
            plan: 2,
            execute: 3,
        },
        comparison: Some(comparison.clone()),
        llm: LlmTotals::default(),
        llm_by_role: Default::default(),
    };
    let events = vec![
        PlanEvent::Observed {
            step: 1,
            observation: Box::new(before),
        },
        PlanEvent::Proposed {
            candidates: vec![Candidate {
                action: click(1),
                count: 2,
                prior: 0.5,
                first_seen: 0,
                refined_out: false,
                trajectories: Vec::new(),
                direct_samples: Vec::new(),
            }],
            samples: 4,
            unreadable: 0,
        },
        PlanEvent::Decision {
            step: 1,
            decision: Decision::Execute {
                action: click(1),
                decided_by,
                reason: "test".into(),
            },
        },
        PlanEvent::Executed {
            action: click(1),
            error: None,
        },
        PlanEvent::Observed {
            step: 2,
            observation: Box::new(after),
        },
        PlanEvent::Compared { comparison },
        PlanEvent::StepEnded {
            report: Box::new(report),
        },
        PlanEvent::RunEnded {
            summary: RunSummary {
                blind_steps: 0,
                status: RunStatus::MaxSteps,
                steps: 1,
                answer: None,
                session: None,
                llm: LlmTotals::default(),
                llm_by_role: Default::default(),
                error: None,
            },
        },
    ];
    // One step: the page after its action belongs to the next.
    for e in &events {
        let step = match e {
            PlanEvent::Observed { step, .. } => *step,
            _ => 1,
        };
        r.record_at(step, e).unwrap();
    }
    dir
}

#[test]
fn the_journal_round_trips_every_event_and_screenshot() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = craft_session(tmp.path(), "Open the Shoes page", DecidedBy::Value);
    let s = Session::open(&dir).unwrap();
    assert_eq!(s.meta, meta("Open the Shoes page"));
    assert!(s.truncated.is_none());
    let kinds: Vec<String> = s
        .entries()
        .iter()
        .map(|e| {
            serde_json::to_value(&e.event).unwrap()["kind"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_eq!(
        kinds,
        [
            "observed",
            "proposed",
            "decision",
            "executed",
            "observed",
            "compared",
            "step_ended",
            "run_ended"
        ]
    );
    assert_eq!(
        s.entries().iter().map(|e| e.n).collect::<Vec<_>>(),
        (1..=8).collect::<Vec<_>>()
    );
    let steps: Vec<_> = s.steps().collect();
    assert_eq!(steps.len(), 1);
    let v = &steps[0];
    assert_eq!(v.observation().unwrap().title, "home");
    assert_eq!(v.after().unwrap().0.title, "shoes");
    assert_eq!(std::fs::read(v.shot().unwrap()).unwrap(), tiny_png());
    assert_eq!(v.report().unwrap().chosen, Some(click(1)));
    assert!(v.comparison().is_some() && v.decision().is_some());
    assert_eq!(s.summary().unwrap().status, RunStatus::MaxSteps);
    // The events re-serialize to what was recorded.
    let line = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(line.lines().next().unwrap()).unwrap();
    assert_eq!(
        first["event"],
        serde_json::to_value(&s.entries()[0].event).unwrap()
    );
}

#[test]
fn a_cut_short_last_line_is_reported_and_the_rest_is_read() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = craft_session(tmp.path(), "t", DecidedBy::Value);
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(dir.join("events.jsonl"))
        .unwrap();
    f.write_all(br#"{"n":9,"t_ms":5,"event":{"kind":"exe"#)
        .unwrap();
    let s = Session::open(&dir).unwrap();
    assert_eq!(s.entries().len(), 8);
    let t = s.truncated.clone().expect("truncation reported");
    assert_eq!(t.line, 9);
    assert!(t.to_string().contains("cut short"));
}

/// `kill -9` of a real run at several moments: every session opens.
#[test]
fn kill_9_mid_run_leaves_a_readable_session() {
    let tmp = tempfile::tempdir().unwrap();
    for (k, delay_ms) in [(0, 0u64), (1, 150)].into_iter() {
        let dir = tmp.path().join(format!("k{k}"));
        let mut child = common::offline_shop_run(&dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Wait for the first step to end, then kill in the middle of the next.
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let first = lines.next().unwrap().unwrap();
        assert!(first.contains("\"step\":1"), "{first}");
        std::thread::sleep(Duration::from_millis(delay_ms));
        common::kill_9_expecting_its_browsers_to_die(&mut child);
        let session_dir = std::fs::read_dir(&dir)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let s = Session::open(&session_dir).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.reports().count() >= 1, "the finished step is there");
        assert_eq!(s.reports().next().unwrap().step, 1);
        assert!(s.steps().next().unwrap().shot().is_some());
        // The replay reads it too, and says the run did not finish.
        let out = dreamscope()
            .args(["replay", "--no-tui"])
            .arg(&session_dir)
            .output()
            .unwrap();
        if s.summary().is_none() {
            assert!(stderr(&out).contains("did not finish"), "{}", stderr(&out));
        }
        assert!(String::from_utf8_lossy(&out.stdout).starts_with(&first));
    }
}

fn scripted_roles(server: &ScriptedServer, key: Option<&str>) -> Roles {
    let mut config = OpenAiConfig::new(server.base_url(), "scripted");
    config.timeout = Duration::from_secs(5);
    config.max_retries = 0;
    config.api_key = key.map(ApiKey::new);
    let model = Arc::new(OpenAiCompatible::new(config).unwrap());
    let role = LlmRole::new(model, Arc::new(Prompts::default()));
    Roles {
        policy: Arc::new(LlmPolicy(role.clone())),
        refiner: Arc::new(LlmRefiner(role.clone())),
        world_model: Arc::new(LlmWorldModel(role.clone())),
        reward: Arc::new(LlmReward(role.clone())),
        judge: Arc::new(dreamscope::judge::LlmJudge::new(role)),
        describe: RoleDescriptions::default(),
        som: false,
    }
}

fn answer(action: &str) -> String {
    format!("I will sign in. In summary, the next action I will perform is ```{action}```")
}

const PASSWORD: &str = "s3cr3t-Pw9";
const KEY: &str = "sk-test-abcdefghijklmnopqrstuvwxyz0123";

/// The policy types a password into the sandbox's sign-in form (the task
/// does not spell it out); the world model repeats it. No file of the
/// session holds it, nor the API key.
#[tokio::test(flavor = "multi_thread")]
async fn a_typed_password_never_reaches_the_session() {
    let site = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply_with(|r| {
                // The id of the password field, from the element list.
                let id = common::id_of_line_with(&r.text, "type: password");
                vec![answer(&format!("type [{id}] [{PASSWORD}] [0]")); r.n as usize]
            }))
            .rule(Rule::role("refiner").reply(["0: fine\nSelected actions: 0"]))
            .rule(Rule::role("world_model").reply_with(|r| {
                vec![
                    format!("State changes: the password field holds {PASSWORD} as dots");
                    r.n as usize
                ]
            }))
            .rule(Rule::role("reward").reply_with(|r| {
                vec![
                    "Thoughts: good.\nStatus: \"success\"\nOn the right track to success: \"yes\""
                        .to_string();
                    r.n as usize
                ]
            })),
    )
    .await
    .unwrap();
    let browser = CdpBrowser::launch(&BrowserOptions {
        local_only: true,
        ..common::test_options()
    })
    .await
    .unwrap();
    let start = format!("{}signin", site.url());
    let config = RunConfig {
        task: "Sign in as emma".into(),
        start_url: start.clone(),
        settings: Settings {
            planner: PlannerKind::Dreamer,
            candidates: 2,
            sims: 1,
            samples: 1,
            horizon: 1,
            ..Settings::default()
        },
        gate: GateRules::for_start(Autonomy::Auto, &start, &[]),
        max_steps: 1,
        task_images: Default::default(),
    };
    let tmp = tempfile::tempdir().unwrap();
    let masker = Masker::new();
    masker.add_secret(KEY);
    let recorder =
        Recorder::create_with(&tmp.path().join("s"), &meta(&config.task), masker).unwrap();
    let dir = recorder.dir().to_path_buf();
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    let recording = spawn_recorder(recorder, rx);
    let mut reports = Vec::new();
    let summary = run_with(
        &browser,
        &scripted_roles(&server, Some(KEY)),
        &config,
        &mut GateDecider,
        Emitter::new(tx),
        |r| reports.push(r.clone()),
    )
    .await;
    recording.await.unwrap().unwrap();
    let _ = browser.close().await;
    site.shutdown().await;
    // The password was really typed (the step executed it).
    assert_eq!(reports.len(), 1, "{summary:?}");
    assert!(reports[0].executed, "{:?}", reports[0]);
    assert!(
        reports[0]
            .chosen
            .as_ref()
            .unwrap()
            .to_string()
            .contains(PASSWORD),
        "the run itself saw the password"
    );
    // The key went over the wire as a header, never into the session.
    assert!(
        server
            .requests()
            .iter()
            .any(|r| r.header("authorization").is_some())
    );
    let mut masked_seen = false;
    for file in files_under(&dir) {
        let bytes = std::fs::read(&file).unwrap();
        for secret in [PASSWORD, KEY, "Bearer", "authorization"] {
            assert!(
                !bytes
                    .windows(secret.len())
                    .any(|w| w.eq_ignore_ascii_case(secret.as_bytes())),
                "{secret} in {}",
                file.display()
            );
        }
        masked_seen |= String::from_utf8_lossy(&bytes).contains("] [********] [0]");
    }
    assert!(masked_seen, "the typed action is stored masked");
    let s = Session::open(&dir).unwrap();
    assert!(s.reports().next().unwrap().executed);
}

fn assert_exit_2(out: &Output, needle: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(needle), "expected {needle:?} in {err:?}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err:?}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_sessions_exit_2_with_a_message_and_nothing_is_overwritten() {
    let tmp = tempfile::tempdir().unwrap();
    let replay = |dir: &Path| {
        dreamscope()
            .args(["replay", "--no-tui"])
            .arg(dir)
            .output()
            .unwrap()
    };
    assert_exit_2(&replay(&tmp.path().join("missing")), "does not exist");
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert_exit_2(&replay(&empty), "no session.json");

    let dir = craft_session(tmp.path(), "t", DecidedBy::Value);
    let meta_path = dir.join("session.json");
    let good_meta = std::fs::read_to_string(&meta_path).unwrap();
    std::fs::write(
        &meta_path,
        good_meta.replace("\"format\": 2", "\"format\": 99"),
    )
    .unwrap();
    assert_exit_2(&replay(&dir), "format 99");
    std::fs::write(&meta_path, "{ not json").unwrap();
    assert_exit_2(&replay(&dir), "corrupt");
    std::fs::write(&meta_path, &good_meta).unwrap();

    // A damaged line in the middle is corruption, not truncation.
    let events = dir.join("events.jsonl");
    let text = std::fs::read_to_string(&events).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = "{\"n\":3,garbage";
    std::fs::write(&events, lines.join("\n") + "\n").unwrap();
    assert_exit_2(&replay(&dir), "line 3");
    // A screenshot path outside shots/ is refused.
    std::fs::write(&events, text.replacen("shots/1.png", "../../etc/passwd", 1)).unwrap();
    assert_exit_2(&replay(&dir), "not shots/<n>.png");
    std::fs::write(&events, &text).unwrap();

    // export keeps an existing output file unless --force.
    let out_file = tmp.path().join("report.html");
    std::fs::write(&out_file, "keep me").unwrap();
    let export = |extra: &[&str]| {
        dreamscope()
            .arg("export")
            .arg(&dir)
            .args(["--format", "html", "-o"])
            .arg(&out_file)
            .args(extra)
            .output()
            .unwrap()
    };
    assert_exit_2(&export(&[]), "already exists");
    assert_eq!(std::fs::read_to_string(&out_file).unwrap(), "keep me");
    let out = export(&["--force"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(
        std::fs::read_to_string(&out_file)
            .unwrap()
            .starts_with("<!doctype html>")
    );
}

#[test]
fn replay_prints_the_same_step_lines_as_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let run = dreamscope()
        .args([
            "run",
            "--site",
            "shop",
            "--offline",
            "--no-tui",
            "--autonomy",
            "auto",
            "--task",
            "Find the page of the Voltra Portable Charger",
            "--session-dir",
        ])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(0), "{}", stderr(&run));
    let run_out = String::from_utf8(run.stdout).unwrap();
    let run_lines: Vec<&str> = run_out.lines().collect();
    let summary: serde_json::Value = serde_json::from_str(run_lines.last().unwrap()).unwrap();
    let session = summary["session"].as_str().unwrap().to_string();
    assert!(session.starts_with(&tmp.path().display().to_string()));
    let replay = dreamscope()
        .args(["replay", &session, "--no-tui"])
        .output()
        .unwrap();
    assert_eq!(replay.status.code(), Some(0), "{}", stderr(&replay));
    let replay_out = String::from_utf8(replay.stdout).unwrap();
    let replay_lines: Vec<&str> = replay_out.lines().collect();
    assert_eq!(replay_lines.len(), run_lines.len());
    let n = run_lines.len() - 1;
    assert_eq!(
        replay_lines[..n],
        run_lines[..n],
        "the step lines are identical"
    );
    let replayed: serde_json::Value = serde_json::from_str(replay_lines[n]).unwrap();
    assert_eq!(replayed, summary);
}

#[tokio::test(flavor = "multi_thread")]
async fn the_html_export_renders_in_chromium_with_everything_escaped() {
    let tmp = tempfile::tempdir().unwrap();
    let task = "Open <script>document.title='pwned'</script> & the Shoes page";
    let dir = craft_session(tmp.path(), task, DecidedBy::Value);
    let out_file = tmp.path().join("report.html");
    let out = dreamscope()
        .arg("export")
        .arg(&dir)
        .args(["--format", "html", "-o"])
        .arg(&out_file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let html = std::fs::read_to_string(&out_file).unwrap();
    assert!(!html.contains("<script>"), "the task is escaped");
    assert!(!html.contains("<b>opens"), "predictions are escaped");
    assert!(html.contains(&format!("data:image/png;base64,{TINY_PNG}")));
    assert!(!html.contains("src=\"http"), "nothing is fetched");

    let browser = CdpBrowser::launch(&BrowserOptions {
        local_only: true,
        ..common::test_options()
    })
    .await
    .unwrap();
    browser
        .goto(&format!("file://{}", out_file.display()))
        .await
        .unwrap();
    let (obs, _) = browser.observe(ObserveOptions::default()).await.unwrap();
    let _ = browser.close().await;
    assert!(
        obs.title.starts_with("dreamscope session: Open <script>"),
        "{}",
        obs.title
    );
    assert!(!obs.title.contains("pwned") || obs.title.contains("<script>"));
    let text: Vec<&str> = obs.elements.iter().map(|e| e.name.as_str()).collect();
    let all = text.join("\n");
    for needle in [
        "Step 1: http://127.0.0.1:9/home",
        "click [1]",
        "click [2]",
        "Likely hallucinations",
        "Checkout",
        "State changes: the Shoes page <b>opens</b>",
        "+ [heading] [Shoes]",
    ] {
        assert!(all.contains(needle), "{needle:?} not in the page:\n{all}");
    }
    assert!(
        obs.elements.iter().any(|e| e.role == "img"),
        "the screenshot shows"
    );
}

#[test]
fn the_training_export_has_the_dreamer_data_fields() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = craft_session(tmp.path(), "t", DecidedBy::Value);
    let out = dreamscope()
        .arg("export")
        .arg(&dir)
        .args(["--format", "training", "--embed-images"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 1);
    let item = lines[0].as_object().unwrap();
    let mut keys: Vec<&str> = item.keys().map(String::as_str).collect();
    keys.sort();
    assert_eq!(keys, ["action", "image", "prompt", "response"]);
    assert!(item["prompt"].as_str().unwrap().contains("<image>"));
    assert!(
        item["prompt"]
            .as_str()
            .unwrap()
            .contains("the link \"Shoes\"")
    );
    assert_eq!(item["image"], TINY_PNG);
    assert_eq!(item["action"], "CLICK");
    assert!(
        item["response"]
            .as_str()
            .unwrap()
            .contains("[heading] [Shoes]")
    );
}

#[test]
fn the_training_export_names_screenshot_files_unless_asked_to_embed_them() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = craft_session(tmp.path(), "t", DecidedBy::Value);
    let file = dir.join("train.jsonl");
    let out = dreamscope()
        .arg("export")
        .arg(&dir)
        .args(["--format", "training", "-o"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let line: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(&file).unwrap().trim()).unwrap();
    let image = line["image"].as_str().unwrap();
    assert!(
        std::path::Path::new(image).is_relative(),
        "inside the folder written to: {image}"
    );
    let png = base64::engine::general_purpose::STANDARD
        .decode(TINY_PNG)
        .unwrap();
    assert_eq!(std::fs::read(dir.join(image)).unwrap(), png);
}

fn reward_likes(marker: &'static str) -> Rule {
    Rule::role("reward").reply_with(move |r| {
        let text = if r.text.contains(marker) {
            "Thoughts: yes.\nStatus: \"success\"\nOn the right track to success: \"yes\""
        } else {
            "Thoughts: no.\nStatus: \"failure\"\nOn the right track to success: \"no\""
        };
        vec![text.to_string(); r.n as usize]
    })
}

fn world_model_names_the_click() -> Rule {
    Rule::role("world_model").reply_with(|r| {
        let page = ["1", "2", "3", "4"]
            .into_iter()
            .find(|i| r.text.contains(&format!("ACTION: click [{i}]")))
            .unwrap_or("?");
        vec![format!("State changes: page P{page} opens."); r.n as usize]
    })
}

#[tokio::test]
async fn resimulation_with_other_models_marks_where_the_choice_differs() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = craft_session(tmp.path(), "Open the Hats category", DecidedBy::Value);
    let session = Session::open(&dir).unwrap();
    let server = ScriptedServer::start(
        Script::new()
            .rule(Rule::role("policy").reply([answer("click [2]"), answer("click [1]")]))
            .rule(Rule::role("refiner").reply(["Selected actions: 0;1"]))
            .rule(world_model_names_the_click())
            .rule(reward_likes("page P2 opens")),
    )
    .await
    .unwrap();
    let settings = Settings {
        sims: 1,
        samples: 2,
        ..Settings::default()
    };
    let (results, summary) =
        resimulate(&session, &scripted_roles(&server, None), &settings, |_| {}).await;
    assert_eq!(results.len(), 1);
    assert_eq!(results[0].recorded, Some(click(1)));
    assert_eq!(results[0].resimulated, Some(click(2)));
    assert!(results[0].differs);
    assert_eq!((summary.steps, summary.differ, summary.same), (1, 1, 0));
    // No browser was needed, and the recorded screenshot was sent.
    assert!(server.requests().iter().any(|r| r.images > 0));

    // The command line with the offline models: same format, one summary.
    let out = dreamscope()
        .arg("replay")
        .arg(&dir)
        .args(["--resimulate", "--offline"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(last["steps"], 1);
}

fn state(task_id: &str, gt: u32, deviations: &[u32]) -> IntrinsicState {
    let mut obs = page("home");
    obs.elements.push(link(4, "Bags"));
    IntrinsicState {
        task_id: task_id.into(),
        task: "Open the right page".into(),
        history: Vec::new(),
        observation: obs,
        image: Some(TINY_PNG.into()),
        ground_truth: click(gt),
        deviations: deviations.iter().map(|&d| click(d)).collect(),
        judged: None,
    }
}

/// The reward model likes only page P1: ground truth click [1] wins its
/// pairs, ground truth click [2] loses to click [1].
#[tokio::test]
async fn intrinsic_accuracy_follows_the_paper_s_definitions() {
    let server = ScriptedServer::start(
        Script::new()
            .rule(world_model_names_the_click())
            .rule(reward_likes("page P1 opens")),
    )
    .await
    .unwrap();
    let states = [
        state("t1", 1, &[2, 3]),
        state("t2", 2, &[1]),
        state("t2", 1, &[4]),
    ];
    let report = evaluate(
        &states,
        &scripted_roles(&server, None),
        EvalSettings {
            sims: 2,
            samples: 2,
        },
    )
    .await;
    assert_eq!((report.correct_pairs, report.pairs), (3, 4));
    assert_eq!(report.pairwise_accuracy, 0.75);
    assert_eq!((report.correct_states, report.states), (2, 3));
    assert_eq!((report.correct_tasks, report.tasks), (1, 2));
    assert_eq!(report.task_accuracy, 0.5);
    assert_eq!(report.results[1].ground_truth.score, Some(0.0));
    assert_eq!(report.results[1].deviations[0].score, Some(1.0));
    assert!(report.table().contains("pair-wise"));
}

/// A person's choice becomes a state; the gate's do not. The command line
/// exports it and evaluates it.
#[test]
fn the_intrinsic_export_takes_the_steps_a_person_decided() {
    let tmp = tempfile::tempdir().unwrap();
    let gate = craft_session(&tmp.path().join("gate"), "t", DecidedBy::Value);
    let out = dreamscope()
        .arg("export")
        .arg(&gate)
        .args(["--format", "intrinsic"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(out.stdout.is_empty());
    assert!(stderr(&out).contains("decided by a person"));

    let human = craft_session(
        &tmp.path().join("human"),
        "Open the Shoes page",
        DecidedBy::Human,
    );
    let dataset = tmp.path().join("set.jsonl");
    let out = dreamscope()
        .arg("export")
        .arg(&human)
        .args(["--format", "intrinsic", "-o"])
        .arg(&dataset)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let states =
        dreamscope::session::intrinsic::read_dataset(&std::fs::read_to_string(&dataset).unwrap())
            .unwrap();
    assert_eq!(states.len(), 1);
    assert_eq!(states[0].ground_truth, click(1));
    assert_eq!(states[0].deviations, [click(2)]);
    assert_eq!(states[0].image.as_deref(), Some(TINY_PNG));

    let out = dreamscope()
        .args(["eval", "intrinsic"])
        .arg(&dataset)
        .args(["--offline", "--sims", "1", "--samples", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(stderr(&out).contains("state "), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["pairs"], 1);
    assert_eq!(report["states"], 1);
    for key in ["pairwise_accuracy", "state_accuracy", "task_accuracy"] {
        assert!(report[key].is_number());
    }
}

/// Records `sessions/example-offline-shop/`, the committed example: the
/// offline models on the sandbox shop, a small viewport so the screenshots
/// stay small. Run it by hand: `cargo test --test chromium -- --ignored
/// record_the_example_session`.
#[tokio::test(flavor = "multi_thread")]
#[ignore = "rewrites the committed example session"]
async fn record_the_example_session() {
    let site = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let browser = CdpBrowser::launch(&BrowserOptions {
        local_only: true,
        viewport: (480, 360),
        ..common::test_options()
    })
    .await
    .unwrap();
    let roles = dreamscope::planner::offline::roles().unwrap();
    let start = site.url().to_string();
    let config = RunConfig {
        task: "Find the page of the Voltra Portable Charger".into(),
        start_url: start.clone(),
        settings: Settings {
            planner: PlannerKind::Dreamer,
            candidates: 3,
            sims: 1,
            samples: 2,
            horizon: 1,
            ..Settings::default()
        },
        gate: GateRules::for_start(Autonomy::Auto, &start, &[]),
        max_steps: 5,
        task_images: Default::default(),
    };
    let mut m = meta(&config.task);
    m.dreamscope = env!("CARGO_PKG_VERSION").into();
    m.created = dreamscope::session::meta::utc_stamps(std::time::SystemTime::now()).0;
    m.start_url = start.clone();
    m.settings = config.settings.into();
    m.max_steps = config.max_steps;
    m.autonomy = "auto".into();
    m.models = (&roles.describe).into();
    m.offline = true;
    m.browser = browser.version().await.ok();
    m.note = Some(
        "Example: recorded with the OFFLINE models (lexical, no language model) on the built-in \
         sandbox shop, viewport 480x360, by `cargo test --test chromium -- --ignored \
         record_the_example_session`."
            .into(),
    );
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sessions/example-offline-shop");
    let _ = std::fs::remove_dir_all(&dir);
    let recorder = Recorder::create(&dir, &m).unwrap();
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    let recording = spawn_recorder(recorder, rx);
    let summary = run_with(
        &browser,
        &roles,
        &config,
        &mut GateDecider,
        Emitter::new(tx),
        |_| {},
    )
    .await;
    recording.await.unwrap().unwrap();
    let _ = browser.close().await;
    site.shutdown().await;
    assert_eq!(summary.status, RunStatus::Stopped, "{summary:?}");
}

/// The committed example opens on a fresh checkout.
#[test]
fn the_committed_example_session_replays() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sessions/example-offline-shop");
    let s = Session::open(&dir).unwrap();
    assert!(s.meta.offline && s.truncated.is_none());
    assert!(s.meta.note.as_deref().unwrap().contains("OFFLINE"));
    let out = dreamscope()
        .args(["replay", "--no-tui"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let total: u64 = files_under(&dir)
        .iter()
        .map(|f| std::fs::metadata(f).unwrap().len())
        .sum();
    assert!(total < 500_000, "the example stays small: {total} bytes");
}

/// Two runs that start in the same second get `<name>` and `<name>-2`; the
/// second still masks the run's key (the retry used to get a fresh masker
/// that knew no key).
#[test]
fn a_session_folder_taken_in_the_same_second_keeps_the_runs_masker() {
    let tmp = tempfile::tempdir().unwrap();
    let meta = meta(&format!("Use the key {KEY} here"));
    // Take the name the next create_in will want (retried if a second
    // boundary passes in between).
    let second = (0..5)
        .find_map(|_| {
            let name = session_folder_name(std::time::SystemTime::now(), &meta.task);
            let _ = std::fs::create_dir(tmp.path().join(&name));
            let masker = Masker::new();
            masker.add_secret(KEY);
            let recorder = Recorder::create_in(tmp.path(), &meta, masker).unwrap();
            let dir = recorder.dir().to_path_buf();
            (dir.file_name()? == std::ffi::OsStr::new(&format!("{name}-2"))).then_some(recorder)
        })
        .expect("a folder name taken in the same second");
    // The journal of that folder is scrubbed by the same masker.
    let mut recorder = second;
    recorder
        .record_at(
            1,
            &PlanEvent::Error {
                stage: "policy".into(),
                message: format!("the server refused the key {KEY}"),
            },
        )
        .unwrap();
    let second = recorder.dir().to_path_buf();
    drop(recorder);
    let written = std::fs::read_to_string(second.join("session.json")).unwrap();
    assert!(!written.contains(KEY), "{written}");
    assert!(written.contains("Use the key ******** here"), "{written}");
    let journal = std::fs::read_to_string(second.join("events.jsonl")).unwrap();
    assert!(!journal.contains(KEY), "{journal}");
    assert!(journal.contains("refused the key ********"), "{journal}");
}
