//! A real llama.cpp server (llama-cpp-python's `llama_cpp.server`) with a
//! small text-only model, SmolLM2-135M-Instruct, behind every role of a real
//! run on the sandbox shop. It checks the protocol, not the quality: every
//! request is answered, samples are sent one by one since the server ignores
//! `n`, unreadable answers are counted as unreadable, the run ends with a
//! status and its session replays; with `vision = true` the run ends at once
//! with the error that names the fix.
//!
//! `scripts/setup --tests` installs the server into
//! `${DREAMSCOPE_CACHE:-$HOME/.cache/dreamscope}/venv` and the model file
//! under that folder. Without them the tests say they skipped, unless
//! `DREAMSCOPE_REQUIRE_LLAMA=1` (then they fail).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

mod common;

use std::io::{Read as _, Write as _};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{dreamscope, stderr};
use dreamscope::planner::PlanEvent;
use dreamscope::session::Session;

const MODEL_FILE: &str = "SmolLM2-135M-Instruct.Q4_1.gguf";
/// The shop's element list and the role instructions fit in this many tokens.
const CONTEXT_TOKENS: &str = "8192";
const PROPOSALS: u64 = 20;

fn cache_dir() -> PathBuf {
    match std::env::var_os("DREAMSCOPE_CACHE") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/dreamscope"),
    }
}

/// The first file named `name` under `dir` (depth-first, a few levels).
fn find_file(dir: &Path, name: &str, depth: usize) -> Option<PathBuf> {
    let entries = std::fs::read_dir(dir).ok()?;
    let mut dirs = Vec::new();
    for e in entries.flatten() {
        let path = e.path();
        if path.is_file() && e.file_name() == name {
            return Some(path);
        }
        if path.is_dir() {
            dirs.push(path);
        }
    }
    if depth == 0 {
        return None;
    }
    dirs.sort();
    dirs.iter().find_map(|d| find_file(d, name, depth - 1))
}

/// The venv's python and the model, or why they are not there.
fn setup() -> Result<(PathBuf, PathBuf), String> {
    let cache = cache_dir();
    let python = cache.join("venv/bin/python");
    if !python.is_file() {
        return Err(format!(
            "no llama.cpp server: {} is missing (run scripts/setup --tests)",
            python.display()
        ));
    }
    // The model: anywhere under the cache (site-packages of the venv included).
    let model = find_file(&cache, MODEL_FILE, 7).ok_or_else(|| {
        format!(
            "no {MODEL_FILE} under {} (run scripts/setup --tests)",
            cache.display()
        )
    })?;
    Ok((python, model))
}

/// Skips (saying so) or, under `DREAMSCOPE_REQUIRE_LLAMA=1`, fails.
fn setup_or_skip(test: &str) -> Option<(PathBuf, PathBuf)> {
    match setup() {
        Ok(found) => Some(found),
        Err(why) if std::env::var("DREAMSCOPE_REQUIRE_LLAMA").as_deref() == Ok("1") => {
            panic!("{test}: DREAMSCOPE_REQUIRE_LLAMA=1 but {why}")
        }
        Err(why) => {
            eprintln!("SKIPPED {test}: {why}");
            None
        }
    }
}

/// A running `llama_cpp.server`, killed when dropped (a failing assert included).
struct LlamaServer {
    child: Child,
    port: u16,
    log: PathBuf,
}

impl Drop for LlamaServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl LlamaServer {
    fn start(python: &Path, model: &Path, dir: &Path) -> LlamaServer {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("a free loopback port");
        let log = dir.join("llama.log");
        let out = std::fs::File::create(&log).expect("the server log");
        let child = Command::new(python)
            .args(["-m", "llama_cpp.server", "--model"])
            .arg(model)
            .args(["--host", "127.0.0.1", "--port", &port.to_string()])
            .args(["--n_ctx", CONTEXT_TOKENS, "--verbose", "false"])
            .stdin(Stdio::null())
            .stdout(out.try_clone().expect("the log twice"))
            .stderr(out)
            .spawn()
            .expect("python starts");
        let mut server = LlamaServer { child, port, log };
        server.wait_until_ready(Duration::from_secs(180));
        server
    }

    fn base_url(&self) -> String {
        format!("http://127.0.0.1:{}/v1", self.port)
    }

    fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn wait_until_ready(&mut self, within: Duration) {
        let started = Instant::now();
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                panic!(
                    "the llama.cpp server exited ({status}) before answering:\n{}",
                    self.log_text()
                );
            }
            if get(self.port, "/v1/models").is_some_and(|r| r.starts_with("HTTP/1.1 200")) {
                return;
            }
            assert!(
                started.elapsed() < within,
                "the llama.cpp server did not answer /v1/models within {within:?}:\n{}",
                self.log_text()
            );
            std::thread::sleep(Duration::from_millis(250));
        }
    }

    /// The status codes of the chat requests the server answered, in order.
    fn chat_statuses(&self) -> Vec<u16> {
        self.log_text()
            .lines()
            .filter_map(|l| l.split_once("\"POST /v1/chat/completions HTTP/1.1\" "))
            .filter_map(|(_, rest)| rest.split_whitespace().next()?.parse().ok())
            .collect()
    }
}

fn get(port: u16, path: &str) -> Option<String> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n"
    )
    .ok()?;
    let mut out = String::new();
    s.read_to_string(&mut out).ok()?;
    Some(out)
}

fn models_toml(dir: &Path, server: &LlamaServer, vision: bool, max_retries: u32) -> PathBuf {
    let path = dir.join(format!("models-vision-{vision}.toml"));
    let text = format!(
        r#"[default]
provider = "openai"
base_url = "{}"
model = "smollm2"
vision = {vision}
# Short answers keep twenty proposals quick on two cores.
max_tokens = 48
timeout_secs = 300
max_retries = {max_retries}
"#,
        server.base_url()
    );
    std::fs::write(&path, text).expect("models.toml");
    path
}

fn run_shop(models: &Path, sessions: &Path) -> Output {
    dreamscope()
        .args([
            "run",
            "--site",
            "shop",
            "--no-tui",
            "--autonomy",
            "auto",
            "--max-steps",
            "2",
            "--candidates",
            "1",
            "--sims",
            "1",
            "--samples",
            "1",
            "--task",
            "Find the page of the Voltra Portable Charger",
            "--models",
        ])
        .arg(models)
        .arg("--session-dir")
        .arg(sessions)
        .output()
        .expect("dreamscope runs")
}

fn json_lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

/// The llama.cpp message for a prompt longer than the context, in words
/// that say what to change.
fn context_hint(err: &str) -> String {
    if err.contains("exceed context window") || err.contains("context length") {
        format!(
            "the prompts do not fit the server's {CONTEXT_TOKENS}-token context; start it with a larger --n_ctx: {err}"
        )
    } else {
        err.to_string()
    }
}

#[test]
fn a_text_only_run_on_llama_cpp_answers_every_request_and_replays() {
    let Some((python, model)) =
        setup_or_skip("a_text_only_run_on_llama_cpp_answers_every_request_and_replays")
    else {
        return;
    };
    let tmp = tempfile::tempdir().expect("a temp dir");
    let server = LlamaServer::start(&python, &model, tmp.path());
    let models = models_toml(tmp.path(), &server, false, 0);
    let started = Instant::now();
    let out = run_shop(&models, &tmp.path().join("sessions"));
    let took = started.elapsed();
    let err = stderr(&out);
    eprintln!("the text-only run on llama.cpp took {took:.1?}");
    assert!(
        matches!(out.status.code(), Some(0 | 1)),
        "the run ends with a status, not a setup error: {err}"
    );
    let lines = json_lines(&out);
    let (summary, steps) = lines.split_last().expect("a summary line");
    let status = summary["status"].as_str().unwrap_or_default();
    // A run may also end on what the tiny model chose (auto refuses a
    // `go_forward` with no page ahead): an error after an action was
    // chosen is the gate's or the browser's, not a failed model call.
    let ended_on_its_choice =
        status == "error" && steps.last().is_some_and(|s| !s["chosen"].is_null());
    assert!(
        ["stopped", "max_steps", "repeated", "parse_failures"].contains(&status)
            || ended_on_its_choice,
        "status {status}: {}",
        context_hint(&summary["error"].to_string())
    );
    assert!(!steps.is_empty(), "{err}");
    for step in steps {
        if let Some(e) = step["error"].as_str() {
            assert!(
                // A tiny model may name an id the page does not have, or a
                // site that does not exist (`goto [https://url/]`): the
                // browser refuses or fails that action, which is behaviour,
                // not a failed model call. A step that chose an action got
                // every answer it asked for.
                e.contains("could be read")
                    || e.starts_with("refused")
                    || e.starts_with("there is no element [")
                    || !step["chosen"].is_null(),
                "step {}: a model call failed: {}",
                step["step"],
                context_hint(e)
            );
        }
        // llama.cpp gives one choice for n = 20: the proposals went one by one.
        let policy = step["llm_by_role"]["policy"]["requests"].as_u64();
        assert_eq!(
            policy,
            Some(PROPOSALS),
            "step {}: {}",
            step["step"],
            step["llm_by_role"]
        );
    }
    // Every request the run counted, the server answered with 200.
    let statuses = server.chat_statuses();
    assert_eq!(
        statuses.len() as u64,
        summary["llm"]["requests"].as_u64().unwrap_or_default(),
        "requests counted by the run and answered by the server"
    );
    assert!(
        statuses.iter().all(|s| *s == 200),
        "{statuses:?}\n{}",
        server.log_text()
    );

    // The session holds what the run saw; unreadable proposals are counted.
    let dir = summary["session"].as_str().expect("a session");
    let session = Session::open(Path::new(dir)).unwrap_or_else(|e| panic!("{e}"));
    let mut proposed = 0;
    for entry in &session.entries() {
        if let PlanEvent::Proposed {
            samples,
            unreadable,
            ..
        } = &entry.event
        {
            proposed += 1;
            assert_eq!(*samples as u64, PROPOSALS);
            assert!(unreadable <= samples);
        }
    }
    assert_eq!(proposed, steps.len(), "one proposal round per step");
    for step in steps {
        let all_unreadable = step["candidates"].as_array().is_none_or(|c| c.is_empty());
        if all_unreadable {
            assert_eq!(
                step["error"].as_str(),
                Some(format!("none of the {PROPOSALS} proposals could be read").as_str()),
                "{step}"
            );
        }
    }
    let replay = dreamscope()
        .args(["replay", dir, "--no-tui"])
        .output()
        .expect("replay runs");
    assert_eq!(
        replay.status.code(),
        out.status.code(),
        "a replay ends as its run did: {}",
        stderr(&replay)
    );
    let replayed = json_lines(&replay);
    assert_eq!(replayed.len(), lines.len(), "every step and the summary");
}

#[test]
fn a_vision_run_on_a_text_only_llama_cpp_ends_with_the_fix_after_one_request() {
    let Some((python, model)) =
        setup_or_skip("a_vision_run_on_a_text_only_llama_cpp_ends_with_the_fix_after_one_request")
    else {
        return;
    };
    let tmp = tempfile::tempdir().expect("a temp dir");
    let server = LlamaServer::start(&python, &model, tmp.path());
    // Retries allowed: the refusal must not use them.
    let models = models_toml(tmp.path(), &server, true, 3);
    let out = run_shop(&models, &tmp.path().join("sessions"));
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let lines = json_lines(&out);
    let summary = lines.last().expect("a summary line");
    assert_eq!(summary["status"], "error", "{summary}");
    let message = summary["error"].as_str().unwrap_or_default();
    assert!(
        message.contains("policy: ")
            && message.contains("can only concatenate str")
            && message.contains("vision = false in [policy]"),
        "{message}"
    );
    assert_eq!(
        server.chat_statuses(),
        [500],
        "one refused request, no retry loop"
    );
}
