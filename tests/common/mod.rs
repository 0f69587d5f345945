//! Shared by the integration tests: a fixture server on loopback and a
//! real Chromium. Nothing here is mocked.
#![allow(dead_code)] // each test binary uses its own part of this

pub mod tmux;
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
        reward: std::sync::Arc::new(LlmReward(role.clone())),
        judge: std::sync::Arc::new(dreamscope::judge::LlmJudge::new(role)),
        describe: dreamscope::planner::RoleDescriptions::default(),
        som: false,
    }
}

/// One process as /proc showed it: the start time tells it from a later
/// process that was given the same pid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Proc {
    pub pid: u32,
    pub ppid: u32,
    pub group: u32,
    pub start: u64,
    pub zombie: bool,
    pub cmdline: String,
    /// The value of [`RUN_MARK`] in its environment, if any.
    pub mark: Option<String>,
}

/// Set by [`dreamscope`] to a value unique to each command. Every process
/// the run starts inherits it, also the ones that leave its process tree
/// and group (Chromium's crash handler detaches into a session of its own),
/// so it finds them all and nothing of another test.
pub const RUN_MARK: &str = "DREAMSCOPE_TEST_RUN";

fn mark_of(pid: u32) -> Option<String> {
    let environ = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
    let prefix = format!("{RUN_MARK}=");
    environ
        .split(|b| *b == 0)
        .find_map(|v| v.strip_prefix(prefix.as_bytes()))
        .map(|v| String::from_utf8_lossy(v).into_owned())
}

/// Every process in /proc right now.
pub fn processes() -> Vec<Proc> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| {
        let pid: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // The command name is in parentheses and may hold spaces.
        let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        Some(Proc {
            pid,
            zombie: *fields.first()? == "Z",
            ppid: fields.get(1)?.parse().ok()?,
            group: fields.get(2)?.parse().ok()?,
            start: fields.get(19)?.parse().ok()?,
            cmdline: String::from_utf8_lossy(&cmdline).replace('\0', " "),
            mark: mark_of(pid),
        })
    })
    .collect()
}

/// The browser processes and profile folders of one dreamscope process,
/// recorded while it runs, to check after a `kill -9` that they went with it.
#[derive(Debug)]
pub struct RunProcesses {
    pub owner: u32,
    /// Its descendants, every process naming one of its profiles and every
    /// process carrying its [`RUN_MARK`].
    pub recorded: Vec<Proc>,
    pub mark: Option<String>,
    /// The process groups of its browsers (a Chromium leads its own).
    pub groups: Vec<u32>,
}

impl RunProcesses {
    /// The folder name prefix of `owner`'s profiles.
    pub fn profile_marker(owner: u32) -> String {
        format!("{}{owner}-", dreamscope::browser::profile::PROFILE_PREFIX)
    }

    pub fn record(owner: u32) -> RunProcesses {
        let all = processes();
        let marker = Self::profile_marker(owner);
        let mut tree = vec![owner];
        let mut i = 0;
        while i < tree.len() {
            let parent = tree[i];
            tree.extend(all.iter().filter(|p| p.ppid == parent).map(|p| p.pid));
            i += 1;
        }
        let mark = all
            .iter()
            .find(|p| p.pid == owner)
            .and_then(|p| p.mark.clone());
        let recorded: Vec<Proc> = all
            .into_iter()
            .filter(|p| {
                p.pid != owner
                    && (tree.contains(&p.pid)
                        || p.cmdline.contains(&marker)
                        || (mark.is_some() && p.mark == mark))
            })
            .collect();
        let mut groups: Vec<u32> = recorded
            .iter()
            .filter(|p| p.cmdline.contains(&marker) && p.pid == p.group)
            .map(|p| p.group)
            .collect();
        groups.dedup();
        RunProcesses {
            owner,
            recorded,
            mark,
            groups,
        }
    }

    /// Whether a browser of the run was up when recorded.
    pub fn had_a_browser(&self) -> bool {
        !self.groups.is_empty()
    }

    /// What still runs: a recorded process (same pid and start, not a
    /// zombie), or any process that names the run's profile, belongs to one
    /// of its browsers' groups or carries its mark (started after the
    /// recording).
    pub fn survivors(&self) -> Vec<Proc> {
        let marker = Self::profile_marker(self.owner);
        processes()
            .into_iter()
            .filter(|p| !p.zombie)
            .filter(|p| {
                self.recorded
                    .iter()
                    .any(|r| r.pid == p.pid && r.start == p.start)
                    || p.cmdline.contains(&marker)
                    || self.groups.contains(&p.group)
                    || (self.mark.is_some() && p.mark == self.mark)
            })
            .collect()
    }

    /// The run's profile folders still on disk.
    pub fn profiles(&self) -> Vec<PathBuf> {
        let marker = Self::profile_marker(self.owner);
        std::fs::read_dir(std::env::temp_dir())
            .map(|entries| {
                entries
                    .filter_map(|e| e.ok())
                    .filter(|e| e.file_name().to_string_lossy().starts_with(&marker))
                    .map(|e| e.path())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Polls up to `within` for every browser process and profile of the
    /// run to be gone; returns what is left.
    pub fn wait_until_gone(&self, within: Duration) -> (Vec<Proc>, Vec<PathBuf>) {
        let deadline = std::time::Instant::now() + within;
        loop {
            let left = (self.survivors(), self.profiles());
            if (left.0.is_empty() && left.1.is_empty()) || std::time::Instant::now() >= deadline {
                return left;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Ends what survived (these processes only, never another test's
    /// browser) and removes the run's profiles, so a failing check leaks
    /// nothing into later tests.
    pub fn clean_up(&self, survivors: &[Proc]) {
        for p in survivors {
            let _ = std::process::Command::new("kill")
                .args(["-9", &p.pid.to_string()])
                .status();
        }
        for dir in self.profiles() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// `kill -9` of `child` alone; its browsers must then die by themselves:
/// within 2 s no process of its browsers runs and its profile folders are
/// gone. Panics otherwise (after ending what was left).
pub fn kill_9_expecting_its_browsers_to_die(child: &mut std::process::Child) {
    let run = RunProcesses::record(child.id());
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
    let (survivors, profiles) = run.wait_until_gone(Duration::from_secs(2));
    if !survivors.is_empty() || !profiles.is_empty() {
        run.clean_up(&survivors);
        panic!(
            "2 s after kill -9 of {}: still running {survivors:#?}, profiles left {profiles:?}",
            run.owner
        );
    }
}

/// The real binary, its log and the sessions its runs record kept out of
/// the user's state folder and the checkout.
pub fn dreamscope() -> std::process::Command {
    static RUNS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_dreamscope"));
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    cmd.env(RUN_MARK, format!("{}-{n}", std::process::id()));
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

/// Every file below `dir`, depth first.
pub fn files_under(dir: &std::path::Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// The id of the first element line of a prompt that contains `needle`
/// (`[12] [combobox] [Search products]` gives "12"), "0" when none does.
pub fn id_of_line_with(prompt: &str, needle: &str) -> String {
    prompt
        .lines()
        .find(|l| l.contains(needle))
        .and_then(|l| l.strip_prefix('['))
        .and_then(|l| l.split(']').next())
        .unwrap_or("0")
        .to_string()
}

/// `dreamscope run` of the demo's task on the sandbox shop with the offline
/// models, no inspector and no approvals, recording into `session_dir`.
pub fn offline_shop_run(session_dir: &std::path::Path) -> std::process::Command {
    let mut cmd = dreamscope();
    cmd.args([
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
    .arg(session_dir);
    cmd
}
