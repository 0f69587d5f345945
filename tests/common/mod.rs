//! Shared by the integration tests: a fixture server on loopback and a
//! real Chromium. Nothing here is mocked.
#![allow(dead_code)] // each test binary uses its own part of this

pub mod visit;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::extract::{Path, Query};
use axum::http::{StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;

use dreamscope::browser::{Browser, BrowserOptions, CdpBrowser, ObserveOptions};
use dreamscope::domain::{ElementId, Observation};

pub fn fixtures_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

async fn fixture(Path(name): Path<String>) -> Response {
    // Only plain file names: no way out of the fixtures folder.
    if name.contains('/') || name.contains("..") {
        return StatusCode::BAD_REQUEST.into_response();
    }
    match tokio::fs::read_to_string(fixtures_dir().join(&name)).await {
        Ok(body) => Html(body).into_response(),
        Err(_) => StatusCode::NOT_FOUND.into_response(),
    }
}

async fn echo(Query(q): Query<HashMap<String, String>>) -> Html<String> {
    let mut keys: Vec<_> = q.iter().collect();
    keys.sort();
    let items: String = keys
        .iter()
        .map(|(k, v)| format!("<li>{k} = {v}</li>"))
        .collect();
    let query = q.get("q").cloned().unwrap_or_default();
    Html(format!(
        "<!doctype html><title>Results</title><h1>Results for {query}</h1><ul>{items}</ul>"
    ))
}

async fn slow(Query(q): Query<HashMap<String, String>>) -> &'static str {
    let ms = q.get("ms").and_then(|v| v.parse().ok()).unwrap_or(500);
    tokio::time::sleep(Duration::from_millis(ms)).await;
    "done"
}

/// A page whose body starts but never ends.
async fn never() -> Response {
    let head = "<!doctype html><html><head><title>Never</title></head><body><p>Partial content</p><a href=\"/fixtures/next.html\">Still a link</a>";
    let stream = futures::stream::once(async move { Ok::<_, std::io::Error>(head.to_string()) })
        .chain(futures::stream::pending());
    Response::builder()
        .header(header::CONTENT_TYPE, "text/html")
        .body(Body::from_stream(stream))
        .unwrap_or_else(|_| StatusCode::INTERNAL_SERVER_ERROR.into_response())
}

/// A server that accepts the request and never answers.
async fn hang() -> &'static str {
    futures::future::pending::<()>().await;
    "unreachable"
}

use futures::StreamExt as _;

pub struct FixtureServer {
    pub addr: SocketAddr,
}

impl FixtureServer {
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{}", self.addr, path)
    }
}

/// Serves tests/fixtures and a few behaviours on a free loopback port.
pub async fn fixture_server() -> FixtureServer {
    let app = Router::new()
        .route("/fixtures/{name}", get(fixture))
        .route("/echo", get(echo))
        .route("/slow", get(slow))
        .route("/never", get(never))
        .route("/hang", get(hang));
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move {
        let _ = axum::serve(listener, app).await;
    });
    FixtureServer { addr }
}

pub fn test_options() -> BrowserOptions {
    BrowserOptions {
        navigation_timeout: Duration::from_secs(10),
        ..BrowserOptions::default()
    }
}

/// For saved pages: nothing leaves the machine, and a page still busy with
/// its (failing) trackers after a few seconds is observed as it stands.
pub fn saved_page_options() -> BrowserOptions {
    BrowserOptions {
        local_only: true,
        navigation_timeout: Duration::from_secs(5),
        ..BrowserOptions::default()
    }
}

pub async fn launch() -> CdpBrowser {
    CdpBrowser::launch(&test_options())
        .await
        .expect("Chromium starts (install it with apt-get install -y chromium)")
}

pub async fn observe(browser: &CdpBrowser) -> Observation {
    browser
        .observe(ObserveOptions::default())
        .await
        .expect("observation")
        .0
}

/// The id of the interactive element with this role whose name contains `name`.
pub fn find(obs: &Observation, role: &str, name: &str) -> ElementId {
    obs.elements
        .iter()
        .find(|e| e.id.is_some() && e.role == role && e.name.contains(name))
        .and_then(|e| e.id)
        .unwrap_or_else(|| panic!("no [{role}] named {name:?} in\n{obs}"))
}

pub fn has_text(obs: &Observation, text: &str) -> bool {
    obs.elements.iter().any(|e| e.name.contains(text))
}

/// The saved real-world pages: `$DREAMSCOPE_PAGES`, else `../shared/pages`
/// beside the checkout. `None` (with a note on stderr) when the folder is
/// absent, as in a user's clone; CI sets `DREAMSCOPE_REQUIRE_PAGES=1` so that
/// absence fails instead.
pub fn shared_pages() -> Option<Vec<PathBuf>> {
    let dir = std::env::var_os("DREAMSCOPE_PAGES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/pages"));
    let mut pages: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "html"))
            .collect(),
        Err(_) => Vec::new(),
    };
    if pages.is_empty() {
        assert!(
            std::env::var_os("DREAMSCOPE_REQUIRE_PAGES").is_none(),
            "DREAMSCOPE_REQUIRE_PAGES is set but {} holds no saved pages",
            dir.display()
        );
        eprintln!(
            "SKIPPED: no saved pages in {} (set DREAMSCOPE_PAGES to a folder of .html files)",
            dir.display()
        );
        return None;
    }
    pages.sort();
    Some(pages)
}

pub fn file_url(path: &std::path::Path) -> String {
    let abs = path.canonicalize().expect("page path");
    url::Url::from_file_path(abs)
        .expect("absolute path")
        .to_string()
}

/// The four roles backed by one scripted OpenAI-compatible server on
/// loopback (no retries, so a scripted failure shows as one).
pub fn scripted_roles(
    server: &dreamscope::llm::scripted::ScriptedServer,
    timeout: Duration,
) -> dreamscope::planner::Roles {
    use dreamscope::llm::{OpenAiCompatible, OpenAiConfig};
    use dreamscope::planner::llm_roles::{
        LlmPolicy, LlmRefiner, LlmReward, LlmRole, LlmWorldModel,
    };
    let mut config = OpenAiConfig::new(server.base_url(), "scripted");
    config.timeout = timeout;
    config.max_retries = 0;
    let model = std::sync::Arc::new(OpenAiCompatible::new(config).expect("a client"));
    let role = LlmRole::new(
        model,
        std::sync::Arc::new(dreamscope::planner::prompts::Prompts::default()),
    );
    dreamscope::planner::Roles {
        policy: std::sync::Arc::new(LlmPolicy(role.clone())),
        refiner: std::sync::Arc::new(LlmRefiner(role.clone())),
        world_model: std::sync::Arc::new(LlmWorldModel(role.clone())),
        reward: std::sync::Arc::new(LlmReward(role)),
        describe: dreamscope::planner::RoleNames::default(),
        som: false,
    }
}

/// The processes whose parent is `pid` (Linux: /proc/*/stat, field 4).
pub fn children_of(pid: u32) -> Vec<u32> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| {
        let child: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(format!("/proc/{child}/stat")).ok()?;
        // The command name is in parentheses and may hold spaces.
        let after = stat.rsplit_once(')')?.1;
        let ppid: u32 = after.split_whitespace().nth(1)?.parse().ok()?;
        (ppid == pid).then_some(child)
    })
    .collect()
}

/// `kill -9` of `child` and of the browsers it started: Chromium outlives
/// a SIGKILL of its parent, and leaked browsers slow every later test.
pub fn kill_9_with_its_browsers(child: &mut std::process::Child) {
    let browsers = children_of(child.id());
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
    for pid in browsers {
        let _ = std::process::Command::new("kill")
            .args(["-9", &pid.to_string()])
            .status();
    }
}

/// The real binary, its log and the sessions its runs record kept out of
/// the user's state folder and the checkout.
pub fn dreamscope() -> std::process::Command {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_dreamscope"));
    cmd.env(
        "XDG_STATE_HOME",
        std::env::temp_dir().join("dreamscope-test-state"),
    );
    cmd.env(
        "DREAMSCOPE_SESSION_DIR",
        std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-sessions"),
    );
    cmd
}

pub fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}
