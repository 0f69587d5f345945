//! The real binary: what a person sees on stdout and stderr, and exit codes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::{dreamscope, stderr};

use std::io::{BufRead, BufReader};
use std::process::{Command, Output, Stdio};

use common::fixture_server;

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("the binary runs")
}

/// A failure is one line naming the cause, exit code 2, and no panic.
fn assert_clean_failure(out: &Output, needle: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains(needle), "expected {needle:?} in {err:?}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err:?}");
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
}

#[tokio::test(flavor = "multi_thread")] // the fixture server answers while the binary runs
async fn observe_prints_url_title_tabs_then_one_line_per_element() {
    let server = fixture_server().await;
    let out = run(dreamscope().args(["observe", &server.url("/fixtures/form.html")]));
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("URL: http://127.0.0.1:"), "{text}");
    assert_eq!(lines[1], "Title: Form fixture");
    assert_eq!(lines[2], "Tabs: [0] Form fixture (current)");
    assert!(lines[3].starts_with("Scroll: "));
    assert!(
        lines[4..]
            .iter()
            .all(|l| l.starts_with("[] [") || l.starts_with('[')),
        "{text}"
    );
    assert!(
        // An input without a type attribute is a text field, and says so.
        text.contains("] [textbox] [Query] type: text value: \"old text\""),
        "{text}"
    );
    assert!(text.contains(
        "] [combobox] [Size] value: \"Medium\" options: \"Small\" | \"Medium\" | \"Large\""
    ));
    assert!(text.contains("[] [StaticText] [Search the store]"));
    assert!(
        !text.contains("hunter2"),
        "a password never reaches the output"
    );
}

#[tokio::test(flavor = "multi_thread")] // the fixture server answers while the binary runs
async fn observe_json_has_the_fields_and_timing() {
    let server = fixture_server().await;
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("shot.png");
    let out = run(dreamscope().args([
        "observe",
        &server.url("/fixtures/form.html"),
        "--json",
        "--som",
        "--screenshot",
        shot.to_str().unwrap(),
    ]));
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["title"], "Form fixture");
    assert_eq!(json["tabs"][0]["active"], true);
    assert!(json["scroll"]["viewport_height"].as_f64().unwrap() > 0.0);
    let elements = json["elements"].as_array().unwrap();
    assert!(
        elements
            .iter()
            .any(|e| e["role"] == "checkbox" && e["checked"] == false)
    );
    assert!(elements.iter().any(|e| e["id"] == 0));
    for key in ["extract", "screenshot", "total"] {
        assert!(
            json["timing_ms"][key].is_u64(),
            "timing_ms.{key} in {}",
            json["timing_ms"]
        );
    }
    let png = std::fs::read(&shot).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
}

#[test]
fn a_bad_url_exits_2_with_one_line() {
    let out = run(dreamscope().args(["observe", "http://"]));
    assert_clean_failure(&out, "not a URL the browser can open");
}

#[test]
fn an_unreachable_host_exits_2_and_says_why() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let out = run(dreamscope().args(["observe", &format!("http://127.0.0.1:{port}/")]));
    assert_clean_failure(&out, "ERR_CONNECTION_REFUSED");
}

#[test]
fn observe_of_a_404_says_its_status_in_text_and_json() {
    let out = run(dreamscope().args(["observe", "--site", "shop", "/no-such-page"]));
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].ends_with("/no-such-page"), "{text}");
    assert_eq!(lines[2], "Status: 404", "{text}");

    let out = run(dreamscope().args(["observe", "--site", "shop", "/no-such-page", "--json"]));
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["status"], 404, "{json}");

    // A page that is there: its status in JSON, no status line in the text.
    let out = run(dreamscope().args(["observe", "--site", "shop", "--json"]));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["status"], 200, "{json}");
    let out = run(dreamscope().args(["observe", "--site", "shop"]));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(!text.contains("Status:"), "{text}");
}

#[test]
fn observe_of_a_missing_file_exits_2_and_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.html");
    let out = run(dreamscope().arg("observe").arg(&missing));
    assert_clean_failure(&out, &format!("no such file: {}", missing.display()));
    // Read as a path, never as a host to look up.
    assert!(!stderr(&out).contains("ERR_NAME"), "{}", stderr(&out));

    // A file that exists, named relative to the working folder, still opens.
    std::fs::write(
        dir.path().join("here.html"),
        "<title>Here</title><button>Go</button>",
    )
    .unwrap();
    let out = run(dreamscope()
        .args(["observe", "here.html"])
        .current_dir(dir.path()));
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("URL: file:///"), "{text}");
    assert!(
        text.contains("Title: Here") && text.contains("[button] [Go]"),
        "{text}"
    );
    let out = run(dreamscope()
        .args(["observe", "missing.html"])
        .current_dir(dir.path()));
    assert_clean_failure(&out, "no such file: missing.html");
}

#[test]
fn missing_chromium_exits_2_and_says_how_to_install_it() {
    let empty = tempfile::tempdir().unwrap();
    let out = run(dreamscope()
        .args(["observe", "about:blank"])
        .env_remove("CHROME")
        .env("PATH", empty.path()));
    assert_clean_failure(&out, "apt-get install -y chromium");

    let out = run(dreamscope()
        .args(["observe", "about:blank"])
        .env("CHROME", "/nonexistent/chrome"));
    assert_clean_failure(&out, "$CHROME names no executable file");
}

#[test]
fn an_unwritable_screenshot_path_is_refused_before_launching() {
    let out = run(dreamscope().args([
        "observe",
        "about:blank",
        "--screenshot",
        "/nonexistent/dir/a.png",
    ]));
    assert_clean_failure(&out, "does not exist");
}

#[test]
fn bad_flags_exit_2() {
    let out = run(dreamscope().args(["observe"]));
    assert_eq!(out.status.code(), Some(2));
    let out = run(dreamscope().args(["observe", "about:blank", "--page-timeout", "-1"]));
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let out = run(dreamscope().args(["sandbox", "--site", "bank"]));
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("possible values: shop, classifieds, forum, all"));
}

#[test]
fn sandbox_prints_one_url_per_site_and_serves_them() {
    let mut child = dreamscope()
        .args(["sandbox", "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let lines: Vec<String> = BufReader::new(stdout)
        .lines()
        .take(3)
        .map(|l| l.unwrap())
        .collect();
    let urls: Vec<(String, String)> = lines
        .iter()
        .map(|l| {
            let mut parts = l.split_whitespace();
            (
                parts.next().unwrap().to_string(),
                parts.next().unwrap().to_string(),
            )
        })
        .collect();
    assert_eq!(
        urls.iter().map(|(s, _)| s.as_str()).collect::<Vec<_>>(),
        ["shop", "classifieds", "forum"]
    );
    for (_, url) in &urls {
        assert!(url.starts_with("http://127.0.0.1:"), "{url}");
        let addr = url.trim_start_matches("http://").trim_end_matches('/');
        let mut stream = std::net::TcpStream::connect(addr).unwrap();
        use std::io::{Read, Write};
        write!(
            stream,
            "GET / HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
        )
        .unwrap();
        let mut reply = String::new();
        stream.read_to_string(&mut reply).unwrap();
        assert!(
            reply.starts_with("HTTP/1.1 200"),
            "{}",
            &reply[..reply.len().min(200)]
        );
    }

    // A second sandbox on a taken port says which and how to fix it.
    let port = urls[0]
        .1
        .trim_end_matches('/')
        .rsplit(':')
        .next()
        .unwrap()
        .to_string();
    let out = run(dreamscope().args(["sandbox", "--site", "shop", "--port", &port]));
    assert_clean_failure(&out, &format!("port {port}"));
    child.kill().unwrap();
    let _ = child.wait();
}

fn json_lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

#[test]
fn the_offline_models_finish_a_sandbox_task_end_to_end() {
    let out = run(dreamscope().args([
        "run",
        "--site",
        "shop",
        "--task",
        "Find the page of the Voltra Portable Charger",
        "--offline",
        "--no-tui",
        "--autonomy",
        "auto",
    ]));
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("OFFLINE"),
        "the offline models say so"
    );
    let lines = json_lines(&out);
    let (summary, steps) = lines.split_last().unwrap();
    assert_eq!(summary["status"], "stopped");
    assert_eq!(summary["steps"], steps.len());
    assert!(
        summary["answer"]
            .as_str()
            .unwrap()
            .contains("Voltra Portable Charger")
    );
    for key in ["requests", "input_tokens", "output_tokens", "cost_usd"] {
        assert!(summary["llm"][key].is_number(), "llm.{key}");
    }
    for (i, step) in steps.iter().enumerate() {
        assert_eq!(step["step"], i + 1);
        for key in [
            "url",
            "candidates",
            "chosen",
            "decided_by",
            "executed",
            "error",
            "timing_ms",
        ] {
            assert!(step.get(key).is_some(), "step {} has {key}: {step}", i + 1);
        }
        for key in ["observe", "plan", "execute"] {
            assert!(step["timing_ms"][key].is_u64());
        }
        let c = &step["candidates"][0];
        assert!(c["action"].is_string() && c["prior"].is_number());
        assert!(
            c["trajectories"][0]["steps"][0]["change"]
                .as_str()
                .unwrap()
                .starts_with("[offline]")
        );
        assert!(c["trajectories"][0]["samples"].is_array());
    }
    // The last step stopped on the product page, found through the search.
    assert!(steps[0]["chosen"].as_str().unwrap().starts_with("type ["));
    assert!(
        steps.last().unwrap()["url"]
            .as_str()
            .unwrap()
            .contains("/product/")
    );
}

#[test]
fn run_refuses_bad_settings_with_exit_2() {
    let out = run(dreamscope().args([
        "run",
        "--site",
        "shop",
        "--task",
        "x",
        "--no-tui",
        "--offline",
        "--sims",
        "0",
    ]));
    assert_eq!(out.status.code(), Some(2));
    let out = run(dreamscope().args(["run", "--task", "x", "--no-tui", "--offline"]));
    assert_eq!(out.status.code(), Some(2), "a start is needed");
    let out = run(dreamscope().args([
        "run",
        "--site",
        "all",
        "--task",
        "x",
        "--no-tui",
        "--offline",
    ]));
    assert_clean_failure(&out, "--site takes one site");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let out = run(dreamscope().args([
        "run",
        "--url",
        &format!("http://127.0.0.1:{port}/"),
        "--task",
        "x",
        "--no-tui",
        "--offline",
    ]));
    let lines = json_lines(&out);
    assert_eq!(lines.last().unwrap()["status"], "error");
    assert_eq!(
        out.status.code(),
        Some(2),
        "an unreachable start is a setup error"
    );
    assert!(
        stderr(&out).contains("ERR_CONNECTION_REFUSED"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn prompts_dump_writes_every_template_and_a_bad_override_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(dreamscope().args(["prompts", "--dump"]).arg(dir.path()));
    assert!(out.status.success(), "{}", stderr(&out));
    let written = std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(written, dreamscope::planner::prompts::NAMES.len());
    let policy = std::fs::read_to_string(dir.path().join("policy_system.txt")).unwrap();
    assert!(!policy.trim().is_empty());

    // A placeholder the template is not given: refused before any browser starts.
    std::fs::write(dir.path().join("reward_user.txt"), "Judge {{trajectroy}}").unwrap();
    let out = run(dreamscope()
        .args([
            "run",
            "--no-tui",
            "--offline",
            "--site",
            "shop",
            "--task",
            "x",
        ])
        .arg("--prompts")
        .arg(dir.path()));
    assert_clean_failure(&out, "{{trajectroy}}");

    // A file that is not a template is a typo, not silently ignored.
    std::fs::remove_file(dir.path().join("reward_user.txt")).unwrap();
    std::fs::write(dir.path().join("rewrad_user.txt"), "x").unwrap();
    let out = run(dreamscope()
        .args([
            "run",
            "--no-tui",
            "--offline",
            "--site",
            "shop",
            "--task",
            "x",
        ])
        .arg("--prompts")
        .arg(dir.path()));
    assert_clean_failure(&out, "rewrad_user");
}
