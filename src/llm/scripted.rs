//! A scripted model server for tests and benchmarks (test infrastructure, kept in the
//! library so benchmarks can use it too).
//!
//! It speaks the OpenAI Chat Completions API on `POST /v1/chat/completions` and
//! Anthropic's Messages API on `POST /v1/messages`, over real HTTP on 127.0.0.1, so the
//! adapters are tested the way they run: encoding, headers, retries, timeouts and
//! concurrency included. What it answers is a [`Script`]: rules tried in order, the
//! first match answers. A request no rule matches gets a 500 that says so.
//!
//! ```no_run
//! # async fn demo() -> std::io::Result<()> {
//! use std::time::Duration;
//! use dreamscope::llm::scripted::{Rule, Script, ScriptedServer};
//!
//! let server = ScriptedServer::start(
//!     Script::new()
//!         .rule(Rule::any().rate_limited(1).times(1)) // 429 once, then fall through
//!         .rule(Rule::role("world_model").reply(["State changes: the cart shows 1 item"]))
//!         .rule(Rule::containing("Selected actions").reply_with(|r| vec![format!("{} samples", r.n)]))
//!         .rule(Rule::any().reply(["click [3]", "click [4]"]).latency(Duration::from_millis(50))),
//! )
//! .await?;
//! let base = server.base_url().to_string(); // "http://127.0.0.1:PORT/v1"
//! // ... point an OpenAiCompatible at `base`, run the code under test ...
//! assert!(server.max_in_flight() <= 2);
//! let seen = server.requests();
//! server.shutdown().await;
//! # let _ = (base, seen); Ok(()) }
//! ```

use std::collections::BTreeMap;
use std::net::{Ipv4Addr, SocketAddr};
use std::sync::atomic::{AtomicU32, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::lock::lock;

use axum::Router;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use bytes::Bytes;
use serde_json::{Value, json};
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;

use super::http::ROLE_HEADER;

/// Input tokens the server counts for each image in its usage estimate.
pub const TOKENS_PER_IMAGE: u64 = 85;

/// Which API a request came in on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Api {
    OpenAi,
    Anthropic,
}

/// A request as the server saw it.
#[derive(Debug, Clone)]
pub struct ScriptedRequest {
    pub api: Api,
    /// From the `X-Dreamscope-Role` header.
    pub role: Option<String>,
    /// Choices asked for (`n`; 1 when absent, and always 1 on the Messages API).
    pub n: u32,
    /// The text of every message (system prompt included), joined by newlines.
    pub text: String,
    pub images: usize,
    /// The request body; `Null` if it was not JSON.
    pub body: Value,
    /// Every request header, names in lower case.
    pub headers: BTreeMap<String, String>,
    /// The index of the rule that answered, if one matched.
    pub rule: Option<usize>,
    pub arrived: Instant,
    /// When the answer was ready; `None` while in flight, for a hang, or if the client
    /// went away first.
    pub completed: Option<Instant>,
}

impl ScriptedRequest {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .get(&name.to_ascii_lowercase())
            .map(String::as_str)
    }
}

type ReplyFn = dyn Fn(&ScriptedRequest) -> Vec<String> + Send + Sync;

#[derive(Clone)]
enum Behaviour {
    Texts(Vec<String>),
    With(Arc<ReplyFn>),
    Status { status: u16, body: String },
    RateLimited { retry_after_secs: u64 },
    Hang,
    Malformed,
}

/// When a rule applies and what it answers. Build with [`Rule::any`], [`Rule::role`]
/// or [`Rule::containing`], then one behaviour, then modifiers. A rule given no
/// behaviour answers one empty text per choice.
pub struct Rule {
    role: Option<String>,
    contains: Vec<String>,
    behaviour: Behaviour,
    latency: Duration,
    /// Matches left; `None` for no limit.
    times: Option<AtomicU32>,
}

impl Rule {
    /// Matches every request.
    pub fn any() -> Rule {
        Rule {
            role: None,
            contains: Vec::new(),
            behaviour: Behaviour::Texts(Vec::new()),
            latency: Duration::ZERO,
            times: None,
        }
    }

    /// Matches requests whose `X-Dreamscope-Role` is `role`.
    pub fn role(role: impl Into<String>) -> Rule {
        Rule::any().and_role(role)
    }

    /// Matches requests whose messages' text contains `text`.
    pub fn containing(text: impl Into<String>) -> Rule {
        Rule::any().and_containing(text)
    }

    pub fn and_role(mut self, role: impl Into<String>) -> Rule {
        self.role = Some(role.into());
        self
    }

    /// Adds a substring the text must contain (all of them must).
    pub fn and_containing(mut self, text: impl Into<String>) -> Rule {
        self.contains.push(text.into());
        self
    }

    /// Answers `n` choices, cycling through `texts` from the first for each request.
    pub fn reply<I, S>(mut self, texts: I) -> Rule
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.behaviour = Behaviour::Texts(texts.into_iter().map(Into::into).collect());
        self
    }

    /// Answers exactly the choices `f` returns (fewer than `n` imitates a server that
    /// ignores `n`); only the first when the server or API gives one choice.
    pub fn reply_with(
        mut self,
        f: impl Fn(&ScriptedRequest) -> Vec<String> + Send + Sync + 'static,
    ) -> Rule {
        self.behaviour = Behaviour::With(Arc::new(f));
        self
    }

    /// Answers with HTTP `status` and `body` as it is.
    pub fn status(mut self, status: u16, body: impl Into<String>) -> Rule {
        self.behaviour = Behaviour::Status {
            status,
            body: body.into(),
        };
        self
    }

    /// Answers 429 with `Retry-After: secs`.
    pub fn rate_limited(mut self, retry_after_secs: u64) -> Rule {
        self.behaviour = Behaviour::RateLimited { retry_after_secs };
        self
    }

    /// Never answers (until the server shuts down).
    pub fn hang(mut self) -> Rule {
        self.behaviour = Behaviour::Hang;
        self
    }

    /// Answers 200 with a body that is not valid JSON.
    pub fn malformed(mut self) -> Rule {
        self.behaviour = Behaviour::Malformed;
        self
    }

    /// Waits this long before answering.
    pub fn latency(mut self, latency: Duration) -> Rule {
        self.latency = latency;
        self
    }

    /// Applies to the next `k` matching requests only, then lets later rules answer.
    pub fn times(mut self, k: u32) -> Rule {
        self.times = Some(AtomicU32::new(k));
        self
    }

    fn matches(&self, req: &ScriptedRequest) -> bool {
        self.role
            .as_ref()
            .is_none_or(|r| req.role.as_ref() == Some(r))
            && self.contains.iter().all(|c| req.text.contains(c.as_str()))
    }

    /// Uses up one of the rule's `times`, if it has a limit; false when none are left.
    fn take(&self) -> bool {
        match &self.times {
            None => true,
            Some(left) => left
                .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |k| k.checked_sub(1))
                .is_ok(),
        }
    }
}

/// The rules a [`ScriptedServer`] answers by, tried in order.
pub struct Script {
    rules: Vec<Rule>,
    n_supported: bool,
}

impl Default for Script {
    fn default() -> Script {
        Script::new()
    }
}

impl Script {
    pub fn new() -> Script {
        Script {
            rules: Vec::new(),
            n_supported: true,
        }
    }

    pub fn rule(mut self, rule: Rule) -> Script {
        self.rules.push(rule);
        self
    }

    /// With `false` the server ignores `n` and answers one choice, as Ollama and some
    /// other servers do.
    pub fn n_supported(mut self, yes: bool) -> Script {
        self.n_supported = yes;
        self
    }
}

struct Shared {
    script: Script,
    log: Mutex<Vec<ScriptedRequest>>,
    in_flight: AtomicUsize,
    max_in_flight: AtomicUsize,
    answered: AtomicUsize,
    stop: watch::Receiver<bool>,
}

/// Counts a request as in flight for as long as its handler runs (a handler dropped
/// because the client went away counts out too).
struct InFlight<'a>(&'a Shared);

impl<'a> InFlight<'a> {
    fn enter(shared: &'a Shared) -> InFlight<'a> {
        let now = shared.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
        shared.max_in_flight.fetch_max(now, Ordering::SeqCst);
        InFlight(shared)
    }
}

impl Drop for InFlight<'_> {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Shared {
    fn lock_log(&self) -> std::sync::MutexGuard<'_, Vec<ScriptedRequest>> {
        // A poisoned lock means a reply closure panicked; the log itself is intact.
        lock(&self.log)
    }

    fn pick(&self, req: &ScriptedRequest) -> Option<usize> {
        self.script
            .rules
            .iter()
            .position(|rule| rule.matches(req) && rule.take())
    }

    async fn stopped(&self) {
        let mut stop = self.stop.clone();
        // An error means the server handle is gone, which also means stop.
        let _ = stop.wait_for(|s| *s).await;
    }

    async fn serve(&self, api: Api, headers: HeaderMap, body: Bytes) -> Response {
        let _in_flight = InFlight::enter(self);
        let mut req = read_request(api, &headers, &body);
        req.rule = self.pick(&req);
        let slot = {
            let mut log = self.lock_log();
            log.push(req.clone());
            log.len() - 1
        };
        let Some(index) = req.rule else {
            self.complete(slot);
            return no_rule_matched(&req);
        };
        let rule = &self.script.rules[index];
        if !rule.latency.is_zero() {
            tokio::select! {
                () = tokio::time::sleep(rule.latency) => {}
                () = self.stopped() => return shutting_down(),
            }
        }
        let response = match &rule.behaviour {
            Behaviour::Hang => {
                self.stopped().await;
                return shutting_down();
            }
            Behaviour::Status { status, body } => (
                StatusCode::from_u16(*status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR),
                body.clone(),
            )
                .into_response(),
            Behaviour::RateLimited { retry_after_secs } => (
                StatusCode::TOO_MANY_REQUESTS,
                [(header::RETRY_AFTER, retry_after_secs.to_string())],
                r#"{"error":{"message":"rate limited (scripted)","type":"rate_limit_error"}}"#,
            )
                .into_response(),
            Behaviour::Malformed => (
                StatusCode::OK,
                [(header::CONTENT_TYPE, "application/json")],
                r#"{"choices": [{"message": {"content": "cut off"#,
            )
                .into_response(),
            Behaviour::Texts(texts) => {
                let k = self.choice_count(&req);
                let choices = (0..k)
                    .map(|i| {
                        texts
                            .get(i % texts.len().max(1))
                            .cloned()
                            .unwrap_or_default()
                    })
                    .collect();
                self.answer(&req, choices)
            }
            Behaviour::With(f) => {
                let mut choices = f(&req);
                if self.choice_count(&req) == 1 {
                    choices.truncate(1);
                }
                self.answer(&req, choices)
            }
        };
        self.complete(slot);
        response
    }

    /// How many choices an answer to `req` carries when the script does not decide.
    fn choice_count(&self, req: &ScriptedRequest) -> usize {
        if req.api == Api::Anthropic || !self.script.n_supported {
            1
        } else {
            req.n.max(1) as usize
        }
    }

    fn complete(&self, slot: usize) {
        if let Some(r) = self.lock_log().get_mut(slot) {
            r.completed = Some(Instant::now());
        }
    }

    fn answer(&self, req: &ScriptedRequest, choices: Vec<String>) -> Response {
        let id = self.answered.fetch_add(1, Ordering::SeqCst);
        let model = req
            .body
            .get("model")
            .and_then(Value::as_str)
            .unwrap_or("scripted")
            .to_string();
        let input = estimate_tokens(&req.text) + TOKENS_PER_IMAGE * req.images as u64;
        let output: u64 = choices.iter().map(|c| estimate_tokens(c)).sum();
        let body = match req.api {
            Api::OpenAi => json!({
                "id": format!("chatcmpl-scripted-{id}"),
                "object": "chat.completion",
                "created": 0,
                "model": model,
                "choices": choices.iter().enumerate().map(|(i, text)| json!({
                    "index": i,
                    "message": {"role": "assistant", "content": text},
                    "finish_reason": "stop",
                })).collect::<Vec<_>>(),
                "usage": {
                    "prompt_tokens": input,
                    "completion_tokens": output,
                    "total_tokens": input + output,
                    "prompt_tokens_details": {"cached_tokens": 0},
                },
            }),
            Api::Anthropic => json!({
                "id": format!("msg_scripted_{id}"),
                "type": "message",
                "role": "assistant",
                "model": model,
                "content": choices.iter().map(|text| json!({"type": "text", "text": text})).collect::<Vec<_>>(),
                "stop_reason": "end_turn",
                "usage": {
                    "input_tokens": input,
                    "output_tokens": output,
                    "cache_read_input_tokens": 0,
                },
            }),
        };
        (
            StatusCode::OK,
            [(header::CONTENT_TYPE, "application/json")],
            body.to_string(),
        )
            .into_response()
    }
}

/// The server's token estimate: a quarter of the characters, rounded up.
pub fn estimate_tokens(text: &str) -> u64 {
    (text.chars().count() as u64).div_ceil(4)
}

fn no_rule_matched(req: &ScriptedRequest) -> Response {
    let start: String = req.text.chars().take(120).collect();
    (
        StatusCode::INTERNAL_SERVER_ERROR,
        format!(
            "scripted server: no rule matched this request (role {:?}, n {}, text starting {start:?}); add a Rule for it",
            req.role, req.n
        ),
    )
        .into_response()
}

fn shutting_down() -> Response {
    (
        StatusCode::SERVICE_UNAVAILABLE,
        "scripted server: shutting down",
    )
        .into_response()
}

fn read_request(api: Api, headers: &HeaderMap, body: &[u8]) -> ScriptedRequest {
    let arrived = Instant::now();
    let body: Value = serde_json::from_slice(body).unwrap_or(Value::Null);
    let mut texts = Vec::new();
    let mut images = 0;
    if api == Api::Anthropic {
        collect_content(body.get("system"), &mut texts, &mut images);
    }
    for m in body
        .get("messages")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
    {
        collect_content(m.get("content"), &mut texts, &mut images);
    }
    let n = match api {
        Api::OpenAi => body
            .get("n")
            .and_then(Value::as_u64)
            .map_or(1, |n| u32::try_from(n).unwrap_or(u32::MAX)),
        Api::Anthropic => 1,
    };
    let headers: BTreeMap<String, String> = headers
        .iter()
        .map(|(k, v)| {
            (
                k.as_str().to_string(),
                String::from_utf8_lossy(v.as_bytes()).into_owned(),
            )
        })
        .collect();
    ScriptedRequest {
        api,
        role: headers.get(ROLE_HEADER).cloned(),
        n,
        text: texts.join("\n"),
        images,
        body,
        headers,
        rule: None,
        arrived,
        completed: None,
    }
}

/// Text and images of an OpenAI or Anthropic `content` (or Anthropic `system`).
fn collect_content(content: Option<&Value>, texts: &mut Vec<String>, images: &mut usize) {
    match content {
        Some(Value::String(s)) => texts.push(s.clone()),
        Some(Value::Array(parts)) => {
            for p in parts {
                match p.get("type").and_then(Value::as_str) {
                    Some("text") => {
                        if let Some(t) = p.get("text").and_then(Value::as_str) {
                            texts.push(t.to_string());
                        }
                    }
                    Some("image_url" | "image") => *images += 1,
                    _ => {}
                }
            }
        }
        _ => {}
    }
}

async fn chat_completions(
    State(shared): State<Arc<Shared>>,
    headers: HeaderMap,
    body: Bytes,
) -> Response {
    shared.serve(Api::OpenAi, headers, body).await
}

async fn messages(State(shared): State<Arc<Shared>>, headers: HeaderMap, body: Bytes) -> Response {
    shared.serve(Api::Anthropic, headers, body).await
}

async fn unknown_path() -> Response {
    (
        StatusCode::NOT_FOUND,
        "scripted server: only POST /v1/chat/completions and POST /v1/messages are served",
    )
        .into_response()
}

/// A running scripted server. Dropping it stops the server too.
pub struct ScriptedServer {
    addr: SocketAddr,
    base_url: String,
    anthropic_base_url: String,
    shared: Arc<Shared>,
    stop: watch::Sender<bool>,
    task: JoinHandle<()>,
}

impl ScriptedServer {
    /// Serves `script` on 127.0.0.1 at a free port.
    pub async fn start(script: Script) -> std::io::Result<ScriptedServer> {
        let listener = TcpListener::bind(SocketAddr::from((Ipv4Addr::LOCALHOST, 0))).await?;
        let addr = listener.local_addr()?;
        let (stop, stopped) = watch::channel(false);
        let shared = Arc::new(Shared {
            script,
            log: Mutex::new(Vec::new()),
            in_flight: AtomicUsize::new(0),
            max_in_flight: AtomicUsize::new(0),
            answered: AtomicUsize::new(0),
            stop: stopped.clone(),
        });
        let app = Router::new()
            .route("/v1/chat/completions", post(chat_completions))
            .route("/v1/messages", post(messages))
            .fallback(unknown_path)
            // Several screenshots as base64 exceed axum's 2 MB default.
            .layer(DefaultBodyLimit::disable())
            .with_state(Arc::clone(&shared));
        let task = tokio::spawn(async move {
            let mut stopped = stopped;
            let serve = axum::serve(listener, app).with_graceful_shutdown(async move {
                let _ = stopped.wait_for(|s| *s).await;
            });
            if let Err(e) = serve.await {
                tracing::warn!(error = %e, "scripted server stopped with an error");
            }
        });
        Ok(ScriptedServer {
            addr,
            base_url: format!("http://{addr}/v1"),
            anthropic_base_url: format!("http://{addr}"),
            shared,
            stop,
            task,
        })
    }

    /// "http://127.0.0.1:PORT/v1", the base URL for an OpenAI-compatible client.
    pub fn base_url(&self) -> &str {
        &self.base_url
    }

    /// "http://127.0.0.1:PORT", the base URL for the Anthropic client.
    pub fn anthropic_base_url(&self) -> &str {
        &self.anthropic_base_url
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Every request so far, in order of arrival.
    pub fn requests(&self) -> Vec<ScriptedRequest> {
        self.shared.lock_log().clone()
    }

    /// The most requests that were being handled at once.
    pub fn max_in_flight(&self) -> usize {
        self.shared.max_in_flight.load(Ordering::SeqCst)
    }

    /// Requests being handled now.
    pub fn in_flight(&self) -> usize {
        self.shared.in_flight.load(Ordering::SeqCst)
    }

    /// Stops accepting, releases hanging requests, and waits (at most 5 s) for the rest.
    pub async fn shutdown(mut self) {
        self.stop.send_replace(true);
        let task = &mut self.task;
        if tokio::time::timeout(Duration::from_secs(5), &mut *task)
            .await
            .is_err()
        {
            task.abort();
        }
    }
}

impl Drop for ScriptedServer {
    fn drop(&mut self) {
        self.stop.send_replace(true);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(role: Option<&str>, text: &str) -> ScriptedRequest {
        ScriptedRequest {
            api: Api::OpenAi,
            role: role.map(str::to_string),
            n: 1,
            text: text.into(),
            images: 0,
            body: Value::Null,
            headers: BTreeMap::new(),
            rule: None,
            arrived: Instant::now(),
            completed: None,
        }
    }

    #[test]
    fn rules_match_on_role_and_every_substring() {
        let r = Rule::role("reward")
            .and_containing("Status")
            .and_containing("Task");
        assert!(r.matches(&request(Some("reward"), "Task: x\nStatus?")));
        assert!(!r.matches(&request(Some("policy"), "Task: x\nStatus?")));
        assert!(!r.matches(&request(Some("reward"), "Status only")));
        assert!(!r.matches(&request(None, "Task Status")));
        assert!(Rule::any().matches(&request(None, "")));
    }

    #[test]
    fn times_lets_a_rule_apply_k_times_then_never() {
        let r = Rule::any().times(2);
        assert!(r.take() && r.take());
        assert!(!r.take());
        assert!(Rule::any().take(), "no limit");
    }

    #[test]
    fn token_estimate_is_a_quarter_of_the_characters_rounded_up() {
        assert_eq!(estimate_tokens(""), 0);
        assert_eq!(estimate_tokens("abcd"), 1);
        assert_eq!(estimate_tokens("abcde"), 2);
        assert_eq!(estimate_tokens("ééééé"), 2, "characters, not bytes");
    }

    #[test]
    fn openai_and_anthropic_bodies_yield_text_and_image_count() {
        let openai = json!({"n": 4, "messages": [
            {"role": "system", "content": "sys"},
            {"role": "user", "content": [{"type": "text", "text": "hi"}, {"type": "image_url", "image_url": {"url": "data:"}}]}
        ]});
        let r = read_request(
            Api::OpenAi,
            &HeaderMap::new(),
            openai.to_string().as_bytes(),
        );
        assert_eq!((r.text.as_str(), r.images, r.n), ("sys\nhi", 1, 4));
        let anthropic = json!({"system": "sys", "messages": [
            {"role": "user", "content": [{"type": "image", "source": {}}, {"type": "text", "text": "hi"}]}
        ]});
        let r = read_request(
            Api::Anthropic,
            &HeaderMap::new(),
            anthropic.to_string().as_bytes(),
        );
        assert_eq!((r.text.as_str(), r.images, r.n), ("sys\nhi", 1, 1));
        let junk = read_request(Api::OpenAi, &HeaderMap::new(), b"{not json");
        assert_eq!((junk.body, junk.n), (Value::Null, 1));
    }
}
