//! Secrets stay out of every output of the real binary. A run signs in on
//! the sandbox shop with a models file whose key comes from the environment
//! and whose `base_url` carries credentials, from a start URL that carries
//! credentials too, and types a password (by `type`, and in another run key
//! by key into the focused field). None of it may appear in stdout, stderr,
//! the trace log, any file of the session, or any export; and a replay
//! prints exactly what the run printed.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::{dreamscope, files_under, stderr};

use std::path::PathBuf;
use std::process::Output;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use dreamscope::llm::scripted::{Rule, Script, ScriptedRequest, ScriptedServer};
use dreamscope::sandbox::{SandboxServer, Site};

const KEY_VAR: &str = "DREAMSCOPE_TEST_SECRETS_KEY";
const KEY: &str = "dskey-Qv83kLm2Xw9Pz4Rt7Yu1";
const BASE_USER: &str = "baseuser-Hk2";
const BASE_PW: &str = "BasePw-Zz81q";
const START_USER: &str = "startuser-Jm4";
const START_PW: &str = "StartPw-Yy72w";
/// Typed with `type [pw] [...]`.
const TYPED_PW: &str = "Zq7TypedPw-419";
/// Pressed key by key into the focused password field.
const PRESSED_PW: &str = "kx9vq7w";

fn answer(action: &str) -> String {
    format!("I will sign in. In summary, the next action I will perform is ```{action}```")
}

/// The id of the first element line of the prompt that `pick` accepts.
fn element(r: &ScriptedRequest, pick: impl Fn(&str) -> bool) -> Option<(String, String)> {
    r.text
        .lines()
        .filter(|l| l.starts_with('['))
        .find(|l| pick(l))
        .and_then(|l| {
            let id = l.strip_prefix('[')?.split(']').next()?.to_string();
            Some((id, l.to_string()))
        })
}

fn password_field(r: &ScriptedRequest) -> Option<(String, String)> {
    element(r, |l| l.contains("type: password"))
}

fn user_field(r: &ScriptedRequest) -> Option<(String, String)> {
    element(r, |l| l.contains("[textbox] [User name]"))
}

/// The roles besides the policy: each answers the same, the world model
/// repeating the typed password (a model may echo what it saw).
fn script(policy: Rule) -> Script {
    Script::new()
        .rule(policy)
        .rule(Rule::role("refiner").reply(["0: fine\nSelected actions: 0"]))
        .rule(Rule::role("world_model").reply_with(|r| {
            // Echoes the password of the action it imagines, if any.
            let change = if r.text.contains(TYPED_PW) {
                format!("the password field holds {TYPED_PW} as dots")
            } else {
                "the page stays as it is".to_string()
            };
            vec![format!("State changes: {change}"); r.n as usize]
        }))
        .rule(Rule::role("reward").reply_with(|r| {
            vec![
                "Thoughts: good.\nStatus: \"success\"\nOn the right track to success: \"yes\""
                    .to_string();
                r.n as usize
            ]
        }))
}

/// `type` the user name, then `type` the password with Enter, then stop.
fn typing_policy() -> Rule {
    let typed = Arc::new(AtomicBool::new(false));
    Rule::role("policy").reply_with(move |r| {
        let action = match (password_field(r), user_field(r)) {
            _ if typed.load(Ordering::SeqCst) => "stop [done]".to_string(),
            (Some(_), Some((user, line))) if !line.contains("value: \"emma\"") => {
                format!("type [{user}] [emma] [0]")
            }
            (Some((pw, _)), _) => {
                typed.store(true, Ordering::SeqCst);
                format!("type [{pw}] [{TYPED_PW}] [1]")
            }
            (None, _) => "stop [done]".to_string(),
        };
        vec![answer(&action); r.n as usize]
    })
}

/// `type` the user name, `click` the password field, press its keys one
/// by one while it has focus, then Enter, then stop.
fn pressing_policy() -> Rule {
    let pressed = Arc::new(AtomicUsize::new(0));
    let keys: Vec<char> = PRESSED_PW.chars().collect();
    Rule::role("policy").reply_with(move |r| {
        let done = pressed.load(Ordering::SeqCst);
        let action = match (password_field(r), user_field(r)) {
            _ if done > keys.len() => "stop [done]".to_string(),
            (Some(_), Some((user, line))) if !line.contains("value: \"liam\"") => {
                format!("type [{user}] [liam] [0]")
            }
            (Some((pw, line)), _) if !line.contains("focused") => format!("click [{pw}]"),
            (Some(_), _) => {
                let k = pressed.fetch_add(1, Ordering::SeqCst);
                match keys.get(k) {
                    Some(c) => format!("press [{c}]"),
                    None => "press [Enter]".to_string(),
                }
            }
            (None, _) => "stop [done]".to_string(),
        };
        vec![answer(&action); r.n as usize]
    })
}

fn with_userinfo(url: &str, user: &str, password: &str) -> String {
    url.replacen("http://", &format!("http://{user}:{password}@"), 1)
}

fn count(hay: &[u8], needle: &str) -> usize {
    hay.windows(needle.len())
        .filter(|w| *w == needle.as_bytes())
        .count()
}

/// Everything one run wrote, by name.
struct Outputs {
    /// Holds the session and the log until the checks are done.
    _dir: tempfile::TempDir,
    run: Output,
    session: PathBuf,
    texts: Vec<(String, Vec<u8>)>,
}

/// Runs the binary on the sign-in page with `policy`, then replays and
/// exports its session; gathers every output.
async fn run_signing_in(policy: Rule) -> (Outputs, ScriptedServer) {
    let site = SandboxServer::start(Site::Shop, 0).await.unwrap();
    let server = ScriptedServer::start(script(policy)).await.unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let models = tmp.path().join("models.toml");
    std::fs::write(
        &models,
        format!(
            "[default]\nprovider = \"openai\"\nbase_url = \"{}\"\nmodel = \"scripted\"\napi_key_env = \"{KEY_VAR}\"\nmax_retries = 0\ntimeout_secs = 30\n",
            with_userinfo(server.base_url(), BASE_USER, BASE_PW)
        ),
    )
    .unwrap();
    let log = tmp.path().join("trace.log");
    let sessions = tmp.path().join("sessions");
    let start = with_userinfo(&format!("{}signin", site.url()), START_USER, START_PW);
    let run = dreamscope()
        .env(KEY_VAR, KEY)
        .env("DREAMSCOPE_LOG", "trace")
        .arg("--log")
        .arg(&log)
        .args([
            "run",
            "--no-tui",
            "--task",
            "Sign in to the shop",
            "--url",
            &start,
        ])
        .args([
            "--autonomy",
            "auto",
            "--planner",
            "dreamer",
            "--candidates",
            "1",
        ])
        .args([
            "--sims",
            "1",
            "--samples",
            "1",
            "--horizon",
            "1",
            "--max-steps",
            "14",
        ])
        .arg("--models")
        .arg(&models)
        .arg("--session-dir")
        .arg(&sessions)
        .output()
        .unwrap();
    let summary: serde_json::Value = serde_json::from_slice(
        run.stdout
            .split(|&b| b == b'\n')
            .rfind(|l| !l.is_empty())
            .expect("a summary line"),
    )
    .unwrap_or_else(|e| panic!("{e}: {}", stderr(&run)));
    let policy_asked: Vec<String> = server
        .requests()
        .iter()
        .filter(|r| r.role.as_deref() == Some("policy"))
        .map(|r| r.text.clone())
        .collect();
    assert_eq!(
        summary["status"],
        "stopped",
        "{summary}\n{}\nthe policy saw: {policy_asked:#?}",
        stderr(&run)
    );
    let session = PathBuf::from(summary["session"].as_str().unwrap());

    let replay = dreamscope()
        .arg("replay")
        .arg(&session)
        .arg("--no-tui")
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&replay.stdout),
        String::from_utf8_lossy(&run.stdout),
        "a replay prints what the run printed ({})",
        stderr(&replay)
    );

    let mut texts = vec![
        ("stdout".to_string(), run.stdout.clone()),
        ("stderr".to_string(), run.stderr.clone()),
        ("log".to_string(), std::fs::read(&log).unwrap()),
        ("replay stderr".to_string(), replay.stderr.clone()),
    ];
    for file in files_under(&session) {
        texts.push((file.display().to_string(), std::fs::read(&file).unwrap()));
    }
    for format in ["html", "training", "intrinsic"] {
        let out = tmp.path().join(format!("export.{format}"));
        let export = dreamscope()
            .arg("export")
            .arg(&session)
            .args(["--format", format, "-o"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(export.status.success(), "{format}: {}", stderr(&export));
        texts.push((format!("export {format}"), std::fs::read(&out).unwrap()));
        texts.push((format!("export {format} stderr"), export.stderr));
    }
    site.shutdown().await;
    (
        Outputs {
            _dir: tmp,
            run,
            session,
            texts,
        },
        server,
    )
}

/// Each secret appears in no output at all.
fn assert_nowhere(outputs: &Outputs, secrets: &[&str]) {
    for secret in secrets {
        for (name, bytes) in &outputs.texts {
            let at = bytes
                .windows(secret.len())
                .position(|w| w == secret.as_bytes());
            let context = at.map(|i| {
                String::from_utf8_lossy(&bytes[i.saturating_sub(300)..(i + 100).min(bytes.len())])
                    .into_owned()
            });
            assert_eq!(
                count(bytes, secret),
                0,
                "{secret:?} appears in {name}: {context:?}"
            );
        }
    }
}

/// What the run used for real: the key went over the wire, and the log
/// really holds a trace.
fn assert_secrets_were_used(outputs: &Outputs, server: &ScriptedServer) {
    let requests = server.requests();
    assert!(
        !requests.is_empty(),
        "the base_url with credentials answered"
    );
    assert!(
        requests
            .iter()
            .all(|r| r.header("authorization") == Some(&format!("Bearer {KEY}"))),
        "every request carried the key"
    );
    let log = &outputs.texts[2].1;
    assert!(count(log, "TRACE") > 0, "the log is at trace level");
    assert!(outputs.session.join("events.jsonl").exists());
}

const URL_SECRETS: [&str; 3] = [KEY, BASE_PW, START_PW];

#[tokio::test(flavor = "multi_thread")]
async fn a_typed_password_the_key_and_url_credentials_reach_no_output() {
    let (outputs, server) = run_signing_in(typing_policy()).await;
    assert_secrets_were_used(&outputs, &server);
    // The run typed the password for real: the next prompt's history has it.
    assert!(
        server.requests().iter().any(|r| r.text.contains(TYPED_PW)),
        "the password was typed"
    );
    let stdout = String::from_utf8_lossy(&outputs.run.stdout);
    let typing_shown_masked = stdout
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|step| step["chosen"].as_str().map(str::to_owned))
        .any(|chosen| chosen.starts_with("type [") && chosen.ends_with("] [********] [1]"));
    assert!(
        typing_shown_masked,
        "the typing step is shown, masked: {stdout}"
    );
    let mut secrets = URL_SECRETS.to_vec();
    secrets.extend([TYPED_PW, BASE_USER, START_USER]);
    assert_nowhere(&outputs, &secrets);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn keys_pressed_into_a_focused_password_field_reach_no_output() {
    let (outputs, server) = run_signing_in(pressing_policy()).await;
    assert_secrets_were_used(&outputs, &server);
    let stdout = String::from_utf8_lossy(&outputs.run.stdout);
    let executed_presses = stdout
        .lines()
        .filter(|l| {
            l.contains("\"chosen\":\"press [********]\"") && l.contains("\"executed\":true")
        })
        .count();
    assert_eq!(
        executed_presses,
        PRESSED_PW.len(),
        "every key was pressed, and shown masked: {stdout}"
    );
    assert!(stdout.contains("press [Enter]"), "named keys stay readable");
    let mut secrets = URL_SECRETS.to_vec();
    let presses: Vec<String> = PRESSED_PW.chars().map(|c| format!("press [{c}]")).collect();
    secrets.extend(presses.iter().map(String::as_str));
    secrets.extend([PRESSED_PW, BASE_USER, START_USER]);
    assert_nowhere(&outputs, &secrets);
    server.shutdown().await;
}
