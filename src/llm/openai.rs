//! Any OpenAI-compatible Chat Completions endpoint: OpenAI, vLLM, Ollama, llama.cpp
//! server, LM Studio, OpenRouter.
//!
//! Many samples are asked for with `n` where the endpoint honours it (one prompt,
//! prefilled once); endpoints that ignore `n` get parallel single-sample requests
//! instead, and the adapter remembers that it has to split for them.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use async_trait::async_trait;
use base64::Engine;
use bytes::Bytes;
use reqwest::header::{AUTHORIZATION, HeaderMap};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use tokio::sync::Semaphore;

use super::config::{
    DEFAULT_MAX_CONCURRENCY, DEFAULT_MAX_RETRIES, DEFAULT_N_SUPPORTED, DEFAULT_TIMEOUT,
};
use super::gathered::{Answer, Gathered, at_least_one_sample};
use super::http::{Endpoint, JsonPost, insert_role, secret_value};
use super::params::RequestParams;
use super::pricing::Price;
use super::retry::{Backoff, RetryPolicy};
use super::secret::ApiKey;
use super::{
    ChatModel, ChatRequest, ChatResponse, ImageDetail, LlmError, Message, Part, Speaker, Usage,
};

/// Whether the endpoint returns `n` choices for one request: `models.toml`'s
/// `n_supported` (`"auto"`, `true`, `false`), the one type for the setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum NSupport {
    /// Ask with `n`; if fewer choices come back before the endpoint ever gave all
    /// `n`, fill the rest and split from then on. No choice at all, or fewer once
    /// the endpoint gave all `n`, is a failed attempt (retried).
    #[default]
    #[serde(rename = "auto")]
    Auto,
    /// Always ask with `n`; fewer choices are a failed attempt (retried).
    #[serde(rename = "true")]
    Yes,
    /// Never ask for more than one choice per request.
    #[serde(rename = "false")]
    No,
}

#[derive(Debug, Clone)]
pub struct OpenAiConfig {
    /// Up to and including the API version, e.g. `https://api.openai.com/v1`;
    /// requests go to `{base_url}/chat/completions`.
    pub base_url: String,
    pub model: String,
    /// Sent as `Authorization: Bearer`; local servers usually need none.
    pub api_key: Option<ApiKey>,
    /// Bound on each HTTP attempt (connect, send, answer); retries get their own.
    pub timeout: Duration,
    pub max_retries: u32,
    pub backoff: Backoff,
    /// Replaces every image's own detail when set (e.g. `Low` to save tokens).
    pub image_detail: Option<ImageDetail>,
    pub n_supported: NSupport,
    /// Overrides the built-in price table for this model.
    pub price: Option<Price>,
    /// Shared by every role on this provider; see [`super::limits::ProviderLimits`].
    pub limiter: Arc<Semaphore>,
    /// How the output limit and sampling are spelled (reasoning models differ).
    pub params: RequestParams,
}

impl OpenAiConfig {
    /// Defaults: those of `models.toml` (`config::defaults`: timeout, retries, `n`,
    /// concurrency, for a limiter of its own), no key, each image's own detail,
    /// built-in prices, and the parameters the model's name suggests.
    pub fn new(base_url: impl Into<String>, model: impl Into<String>) -> OpenAiConfig {
        let model = model.into();
        OpenAiConfig {
            base_url: base_url.into(),
            params: RequestParams::for_model(&model),
            model,
            api_key: None,
            timeout: DEFAULT_TIMEOUT,
            max_retries: DEFAULT_MAX_RETRIES,
            backoff: Backoff::default(),
            image_detail: None,
            n_supported: DEFAULT_N_SUPPORTED,
            price: None,
            limiter: Arc::new(Semaphore::new(DEFAULT_MAX_CONCURRENCY)),
        }
    }
}

pub struct OpenAiCompatible {
    config: OpenAiConfig,
    post: JsonPost,
    /// Learned in `NSupport::Auto`: this endpoint gave fewer choices than asked.
    ignores_n: AtomicBool,
    /// Learned in `NSupport::Auto`: this endpoint gave all `n` choices of a request.
    honours_n: AtomicBool,
}

impl OpenAiCompatible {
    pub fn new(config: OpenAiConfig) -> Result<OpenAiCompatible, LlmError> {
        let post = JsonPost::for_model(Endpoint {
            base_url: &config.base_url,
            path: "/chat/completions",
            model: &config.model,
            timeout: config.timeout,
            limiter: &config.limiter,
            retry: RetryPolicy {
                max_retries: config.max_retries,
                backoff: config.backoff,
            },
        })?;
        Ok(OpenAiCompatible {
            config,
            post,
            ignores_n: AtomicBool::new(false),
            honours_n: AtomicBool::new(false),
        })
    }

    pub fn config(&self) -> &OpenAiConfig {
        &self.config
    }

    /// Whether this adapter has learned that its endpoint ignores `n`.
    pub fn splits_n(&self) -> bool {
        match self.config.n_supported {
            NSupport::No => true,
            NSupport::Yes => false,
            NSupport::Auto => self.ignores_n.load(Ordering::Relaxed),
        }
    }

    fn headers(&self, role: &str) -> Result<HeaderMap, LlmError> {
        let mut headers = HeaderMap::new();
        insert_role(&mut headers, role)?;
        if let Some(key) = &self.config.api_key {
            headers.insert(
                AUTHORIZATION,
                secret_value("API key", &format!("Bearer {}", key.expose()))?,
            );
        }
        Ok(headers)
    }

    fn remember_ignores_n(&self, asked: u32, got: usize) {
        if self.config.n_supported == NSupport::Auto
            && !self.ignores_n.swap(true, Ordering::Relaxed)
        {
            tracing::info!(
                endpoint = self.post.endpoint(),
                asked,
                got,
                "endpoint ignores n; sending single-sample requests in parallel from now on"
            );
        }
    }

    /// One request (with retries) that must bring at least `at_least` choices.
    /// An answer with fewer (`choices: []`, or short of an `n` the server is
    /// known to honour) is a failed attempt, retried like a 5xx within
    /// `max_retries`: the server had a problem, and reading it as "ignores n"
    /// would fan one call out into a request per sample.
    async fn request(
        &self,
        req: &ChatRequest,
        headers: &HeaderMap,
        body: Bytes,
        at_least: usize,
    ) -> (Result<Parsed, LlmError>, u32) {
        let mut sent_in_all = 0u32;
        loop {
            let (answer, sent) = if req.image_count() > 0 {
                self.post
                    .send_with_images(&req.role, headers, body.clone())
                    .await
            } else {
                self.post.send(&req.role, headers, body.clone()).await
            };
            sent_in_all += sent;
            let parsed = answer
                .and_then(|bytes| {
                    parse_response(&bytes).map_err(|reason| LlmError::Malformed {
                        role: req.role.clone(),
                        endpoint: self.post.endpoint().to_string(),
                        reason,
                    })
                })
                .and_then(|parsed| {
                    if parsed.choices.len() >= at_least {
                        Ok(parsed)
                    } else {
                        Err(LlmError::FewerChoices {
                            role: req.role.clone(),
                            endpoint: self.post.endpoint().to_string(),
                            asked: at_least,
                            got: parsed.choices.len(),
                        })
                    }
                });
            match parsed {
                Err(e @ LlmError::FewerChoices { .. })
                    if sent_in_all <= self.config.max_retries =>
                {
                    let wait = self
                        .config
                        .backoff
                        .delay(sent_in_all.saturating_sub(1), fastrand::f64());
                    tracing::debug!(error = %e, attempt = sent_in_all, wait_ms = wait.as_millis() as u64, "model call failed; retrying");
                    tokio::time::sleep(wait).await;
                }
                other => return (other, sent_in_all),
            }
        }
    }

    /// Whether a short answer to `n > 1` is a failure rather than a sign
    /// that the server ignores `n`.
    fn honours_n(&self) -> bool {
        match self.config.n_supported {
            NSupport::Yes => true,
            NSupport::No => false,
            NSupport::Auto => {
                self.honours_n.load(Ordering::Relaxed) && !self.ignores_n.load(Ordering::Relaxed)
            }
        }
    }

    /// `count` single-choice requests in parallel (each under the provider limit).
    async fn singles(
        &self,
        req: &ChatRequest,
        headers: &HeaderMap,
        count: u32,
        into: &mut Gathered,
    ) -> Result<(), LlmError> {
        let body = self.body(req, 1)?;
        let answers = futures::future::join_all(
            (0..count).map(|_| self.request(req, headers, body.clone(), 1)),
        )
        .await;
        into.add_all(answers)
    }

    fn body(&self, req: &ChatRequest, n: u32) -> Result<Bytes, LlmError> {
        let mut value = encode_request(&self.config.model, req, n, self.config.image_detail);
        self.config.params.apply(&mut value);
        serde_json::to_vec(&value)
            .map(Bytes::from)
            .map_err(|e| LlmError::Config(format!("{}: cannot encode the request: {e}", req.role)))
    }
}

#[async_trait]
impl ChatModel for OpenAiCompatible {
    fn id(&self) -> String {
        format!("openai:{}", self.config.model)
    }

    async fn complete(&self, req: &ChatRequest) -> Result<ChatResponse, LlmError> {
        self.complete_counted(req).await.0
    }

    async fn complete_counted(&self, req: &ChatRequest) -> (Result<ChatResponse, LlmError>, u32) {
        let mut got = Gathered::default();
        let result = self.gather(req, &mut got).await;
        (result, got.requests)
    }
}

impl OpenAiCompatible {
    /// One call's answers into `got`, which keeps count of the requests sent
    /// even when the call fails.
    async fn gather(
        &self,
        req: &ChatRequest,
        got: &mut Gathered,
    ) -> Result<ChatResponse, LlmError> {
        at_least_one_sample(req)?;
        let started = Instant::now();
        let headers = self.headers(&req.role)?;
        if req.n > 1 && self.splits_n() {
            self.singles(req, &headers, req.n, got).await?;
        } else {
            let at_least = if self.honours_n() { req.n as usize } else { 1 };
            let (answer, sent) = self
                .request(req, &headers, self.body(req, req.n)?, at_least)
                .await;
            got.requests += sent;
            match answer {
                Ok(parsed) => got.add(parsed),
                // Some servers refuse `n > 1` outright rather than ignore it; a single
                // sample tells whether that was the reason (if not, its error is returned).
                Err(LlmError::Status {
                    status: 400 | 422, ..
                }) if req.n > 1 && self.config.n_supported == NSupport::Auto => {
                    self.singles(req, &headers, 1, got).await?;
                    self.remember_ignores_n(req.n, 0);
                }
                Err(e) => return Err(e),
            }
            let have = u32::try_from(got.choices.len()).unwrap_or(u32::MAX);
            if req.n > 1 && have < req.n {
                self.remember_ignores_n(req.n, got.choices.len());
                self.singles(req, &headers, req.n - have, got).await?;
            } else if req.n > 1 {
                self.honours_n.store(true, Ordering::Relaxed);
            }
        }
        // A server that gives more than asked would tip the planner's counts.
        got.choices.truncate(req.n as usize);
        Ok(got.respond(&self.config.model, self.config.price, started))
    }
}

/// The Chat Completions body for `req` asking for `n` choices.
pub fn encode_request(
    model: &str,
    req: &ChatRequest,
    n: u32,
    detail: Option<ImageDetail>,
) -> Value {
    let messages: Vec<Value> = req
        .messages
        .iter()
        .map(|m| json!({"role": speaker(m.speaker), "content": encode_content(m, detail)}))
        .collect();
    let mut body = json!({"model": model, "messages": messages, "n": n});
    if let Some(t) = req.temperature {
        body["temperature"] = json!(t);
    }
    if let Some(p) = req.top_p {
        body["top_p"] = json!(p);
    }
    if let Some(m) = req.max_tokens {
        body["max_tokens"] = json!(m);
    }
    if !req.stop.is_empty() {
        body["stop"] = json!(req.stop);
    }
    body
}

fn speaker(s: Speaker) -> &'static str {
    match s {
        Speaker::System => "system",
        Speaker::User => "user",
        Speaker::Assistant => "assistant",
    }
}

/// A plain string for text-only messages (every server accepts it, some accept
/// nothing else for system messages); typed parts when an image is present.
fn encode_content(m: &Message, detail: Option<ImageDetail>) -> Value {
    if m.parts.iter().all(|p| matches!(p, Part::Text(_))) {
        return Value::String(m.text());
    }
    let parts: Vec<Value> = m
        .parts
        .iter()
        .map(|p| match p {
            Part::Text(text) => json!({"type": "text", "text": text}),
            Part::Image { png, detail: own } => json!({
                "type": "image_url",
                "image_url": {
                    "url": png_data_url(&png.0),
                    "detail": detail_name(detail.unwrap_or(*own)),
                },
            }),
        })
        .collect();
    Value::Array(parts)
}

pub(crate) fn png_data_url(png: &[u8]) -> String {
    format!(
        "data:{};base64,{}",
        super::media_type_of(png),
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

fn detail_name(d: ImageDetail) -> &'static str {
    match d {
        ImageDetail::Low => "low",
        ImageDetail::High => "high",
        ImageDetail::Auto => "auto",
    }
}

/// One answer's choices (in `index` order), usage and model name.
#[derive(Debug, PartialEq)]
pub struct Parsed {
    pub choices: Vec<String>,
    pub usage: Usage,
    pub model: Option<String>,
}

impl From<Parsed> for Answer {
    fn from(p: Parsed) -> Answer {
        Answer {
            choices: p.choices,
            usage: p.usage,
            model: p.model,
        }
    }
}

#[derive(Deserialize)]
struct WireResponse {
    choices: Vec<WireChoice>,
    #[serde(default)]
    usage: Option<WireUsage>,
    #[serde(default)]
    model: Option<String>,
}

#[derive(Deserialize)]
struct WireChoice {
    #[serde(default)]
    index: Option<u64>,
    message: WireMessage,
}

#[derive(Deserialize)]
struct WireMessage {
    #[serde(default)]
    content: Option<Value>,
    #[serde(default)]
    refusal: Option<String>,
}

#[derive(Deserialize)]
struct WireUsage {
    #[serde(default)]
    prompt_tokens: u64,
    #[serde(default)]
    completion_tokens: u64,
    #[serde(default)]
    prompt_tokens_details: Option<WireDetails>,
}

#[derive(Deserialize)]
struct WireDetails {
    #[serde(default)]
    cached_tokens: Option<u64>,
}

/// Reads a Chat Completions answer; the error says what was missing.
pub fn parse_response(bytes: &[u8]) -> Result<Parsed, String> {
    let wire: WireResponse = serde_json::from_slice(bytes).map_err(|e| {
        let start = String::from_utf8_lossy(&bytes[..bytes.len().min(200)]).into_owned();
        format!("{e} (the answer starts {start:?})")
    })?;
    let mut choices: Vec<(u64, String)> = Vec::with_capacity(wire.choices.len());
    for (i, c) in wire.choices.into_iter().enumerate() {
        let text = match c.message.content {
            Some(content) => content_text(content)?,
            // No content: a refusal, or an answer that was only tool calls.
            None => c.message.refusal.unwrap_or_default(),
        };
        choices.push((c.index.unwrap_or(i as u64), text));
    }
    choices.sort_by_key(|(i, _)| *i);
    let usage = wire.usage.map_or(Usage::default(), |u| Usage {
        input_tokens: u.prompt_tokens,
        output_tokens: u.completion_tokens,
        cached_input_tokens: u
            .prompt_tokens_details
            .and_then(|d| d.cached_tokens)
            .unwrap_or(0),
    });
    Ok(Parsed {
        choices: choices.into_iter().map(|(_, t)| t).collect(),
        usage,
        model: wire.model,
    })
}

/// `content` is a string, or (newer servers) an array of typed parts.
fn content_text(content: Value) -> Result<String, String> {
    match content {
        Value::String(s) => Ok(s),
        Value::Null => Ok(String::new()),
        Value::Array(parts) => Ok(parts
            .iter()
            .filter(|p| {
                p.get("type")
                    .and_then(Value::as_str)
                    .is_none_or(|t| t == "text")
            })
            .filter_map(|p| p.get("text").and_then(Value::as_str))
            .collect()),
        other => Err(format!(
            "message content is neither text nor parts: {other}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::Png;

    fn request_with_image() -> ChatRequest {
        let mut req = ChatRequest::new(
            "policy",
            vec![
                Message::system("be brief"),
                Message::user(vec![
                    Part::Text("look".into()),
                    Part::Image {
                        png: Png(Arc::new(vec![0x89, b'P', b'N', b'G'])),
                        detail: ImageDetail::High,
                    },
                ]),
            ],
        );
        req.n = 3;
        req.temperature = Some(1.0);
        req.stop = vec!["\n\n".into()];
        req
    }

    #[test]
    fn text_only_messages_are_strings_and_images_are_data_url_parts() {
        let body = encode_request("gpt-4o", &request_with_image(), 3, None);
        assert_eq!(
            body["messages"][0],
            json!({"role": "system", "content": "be brief"})
        );
        let parts = &body["messages"][1]["content"];
        assert_eq!(parts[0], json!({"type": "text", "text": "look"}));
        assert_eq!(parts[1]["type"], "image_url");
        assert_eq!(
            parts[1]["image_url"]["url"],
            "data:image/png;base64,iVBORw=="
        );
        assert_eq!(parts[1]["image_url"]["detail"], "high");
        assert_eq!(body["n"], 3);
        assert_eq!(body["stop"], json!(["\n\n"]));
        assert!(body.get("top_p").is_none(), "unset options are left out");
        assert!(body.get("max_tokens").is_none());
    }

    #[test]
    fn configured_detail_overrides_each_images_own() {
        let body = encode_request("m", &request_with_image(), 1, Some(ImageDetail::Low));
        assert_eq!(
            body["messages"][1]["content"][1]["image_url"]["detail"],
            "low"
        );
    }

    #[test]
    fn choices_are_read_in_index_order_with_usage_and_cached_tokens() {
        let answer = br#"{"model":"gpt-4o-2024-08-06","choices":[
            {"index":1,"message":{"role":"assistant","content":"second"}},
            {"index":0,"message":{"role":"assistant","content":[{"type":"text","text":"fir"},{"type":"text","text":"st"}]}}],
            "usage":{"prompt_tokens":100,"completion_tokens":7,"prompt_tokens_details":{"cached_tokens":64}}}"#;
        let parsed = parse_response(answer).expect("valid answer");
        assert_eq!(parsed.choices, ["first", "second"]);
        assert_eq!(
            parsed.usage,
            Usage {
                input_tokens: 100,
                output_tokens: 7,
                cached_input_tokens: 64
            }
        );
        assert_eq!(parsed.model.as_deref(), Some("gpt-4o-2024-08-06"));
    }

    #[test]
    fn null_content_reads_as_the_refusal_or_empty() {
        let answer = br#"{"choices":[{"message":{"content":null,"refusal":"no"}},{"message":{}}]}"#;
        let parsed = parse_response(answer).expect("valid answer");
        assert_eq!(parsed.choices, ["no", ""]);
        assert_eq!(parsed.usage, Usage::default(), "usage may be missing");
    }

    #[test]
    fn an_answer_without_choices_is_an_error_that_quotes_it() {
        let err = parse_response(br#"{"error":"x"}"#).expect_err("no choices");
        assert!(err.contains("choices") && err.contains("error"), "{err}");
        assert!(parse_response(b"<html>").is_err());
        assert!(parse_response(br#"{"choices":[{"message":{"content":5}}]}"#).is_err());
    }

    #[test]
    fn config_debug_hides_the_key() {
        let mut c = OpenAiConfig::new("https://api.openai.com/v1", "gpt-4o");
        c.api_key = Some(ApiKey::new("sk-live-secret"));
        assert!(!format!("{c:?}").contains("sk-live"));
    }

    #[test]
    fn an_empty_model_name_is_a_config_error() {
        let c = OpenAiConfig::new("http://127.0.0.1:1/v1", " ");
        assert!(
            matches!(OpenAiCompatible::new(c), Err(LlmError::Config(m)) if m.contains("model"))
        );
    }

    #[test]
    fn id_names_provider_and_model() {
        let m = OpenAiCompatible::new(OpenAiConfig::new(
            "http://127.0.0.1:1/v1/",
            "osunlp/Dreamer-7B",
        ))
        .expect("valid config");
        assert_eq!(m.id(), "openai:osunlp/Dreamer-7B");
        assert!(!m.splits_n());
    }
}
