//! Anthropic's Messages API, natively (system prompt at the top level, base64 image
//! blocks, required `max_tokens`). It has no `n`: samples are parallel requests.

use std::sync::Arc;
use std::time::{Duration, Instant};

use async_trait::async_trait;
use base64::Engine;
use bytes::Bytes;
use reqwest::header::{HeaderMap, HeaderName, HeaderValue};
use serde::Deserialize;
use serde_json::{Value, json};
use tokio::sync::Semaphore;

use super::config::{
    ANTHROPIC_BASE_URL, DEFAULT_MAX_CONCURRENCY, DEFAULT_MAX_RETRIES, DEFAULT_TIMEOUT,
};
use super::gathered::{Answer, Gathered, at_least_one_sample};
use super::http::{Endpoint, JsonPost, insert_role, secret_value};
use super::pricing::Price;
use super::retry::{Backoff, RetryPolicy};
use super::secret::ApiKey;
use super::{ChatModel, ChatRequest, ChatResponse, LlmError, Message, Part, Speaker, Usage};

pub const API_VERSION: &str = "2023-06-01";
/// Anthropic requires `max_tokens`; this is used when the request sets none.
pub const DEFAULT_MAX_TOKENS: u32 = 1024;

#[derive(Debug, Clone)]
pub struct AnthropicConfig {
    /// Without the API path, e.g. `https://api.anthropic.com`; requests go to
    /// `{base_url}/v1/messages`.
    pub base_url: String,
    pub model: String,
    /// Sent as `x-api-key`.
    pub api_key: Option<ApiKey>,
    /// Bound on each HTTP attempt; retries get their own.
    pub timeout: Duration,
    pub max_retries: u32,
    pub backoff: Backoff,
    /// Used when a request sets no `max_tokens`.
    pub default_max_tokens: u32,
    /// Overrides the built-in price table for this model.
    pub price: Option<Price>,
    /// Shared by every role on this provider; see [`super::limits::ProviderLimits`].
    pub limiter: Arc<Semaphore>,
}

impl AnthropicConfig {
    /// Defaults: those of `models.toml` (`config::defaults`: api.anthropic.com,
    /// timeout, retries, concurrency, for a limiter of its own), no key, 1024
    /// output tokens and built-in prices.
    pub fn new(model: impl Into<String>) -> AnthropicConfig {
        AnthropicConfig {
            base_url: ANTHROPIC_BASE_URL.to_string(),
            model: model.into(),
            api_key: None,
            timeout: DEFAULT_TIMEOUT,
            max_retries: DEFAULT_MAX_RETRIES,
            backoff: Backoff::default(),
            default_max_tokens: DEFAULT_MAX_TOKENS,
            price: None,
            limiter: Arc::new(Semaphore::new(DEFAULT_MAX_CONCURRENCY)),
        }
    }
}

pub struct Anthropic {
    config: AnthropicConfig,
    post: JsonPost,
}

impl Anthropic {
    pub fn new(config: AnthropicConfig) -> Result<Anthropic, LlmError> {
        let post = JsonPost::for_model(Endpoint {
            base_url: &config.base_url,
            path: "/v1/messages",
            model: &config.model,
            timeout: config.timeout,
            limiter: &config.limiter,
            retry: RetryPolicy {
                max_retries: config.max_retries,
                backoff: config.backoff,
            },
        })?;
        Ok(Anthropic { config, post })
    }

    pub fn config(&self) -> &AnthropicConfig {
        &self.config
    }

    fn headers(&self, role: &str) -> Result<HeaderMap, LlmError> {
        let mut headers = HeaderMap::new();
        insert_role(&mut headers, role)?;
        headers.insert(
            HeaderName::from_static("anthropic-version"),
            HeaderValue::from_static(API_VERSION),
        );
        if let Some(key) = &self.config.api_key {
            headers.insert(
                HeaderName::from_static("x-api-key"),
                secret_value("API key", key.expose())?,
            );
        }
        Ok(headers)
    }

    async fn request(
        &self,
        req: &ChatRequest,
        headers: &HeaderMap,
        body: Bytes,
    ) -> (Result<Parsed, LlmError>, u32) {
        let (answer, sent) = self.post.send(&req.role, headers, body).await;
        let parsed = answer.and_then(|bytes| {
            parse_response(&bytes).map_err(|reason| LlmError::Malformed {
                role: req.role.clone(),
                endpoint: self.post.endpoint().to_string(),
                reason,
            })
        });
        (parsed, sent)
    }
}

#[async_trait]
impl ChatModel for Anthropic {
    fn id(&self) -> String {
        format!("anthropic:{}", self.config.model)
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

impl Anthropic {
    /// One call's samples into `got`, which keeps count of the requests
    /// sent even when the call fails.
    async fn gather(
        &self,
        req: &ChatRequest,
        got: &mut Gathered,
    ) -> Result<ChatResponse, LlmError> {
        at_least_one_sample(req)?;
        let started = Instant::now();
        let headers = self.headers(&req.role)?;
        let body = encode_request(&self.config.model, req, self.config.default_max_tokens);
        let body = serde_json::to_vec(&body).map(Bytes::from).map_err(|e| {
            LlmError::Config(format!("{}: cannot encode the request: {e}", req.role))
        })?;
        let answers = futures::future::join_all(
            (0..req.n).map(|_| self.request(req, &headers, body.clone())),
        )
        .await;
        got.add_all(answers)?;
        Ok(got.respond(&self.config.model, self.config.price, started))
    }
}

/// The Messages body for one sample of `req`.
pub fn encode_request(model: &str, req: &ChatRequest, default_max_tokens: u32) -> Value {
    let system: Vec<String> = req
        .messages
        .iter()
        .filter(|m| m.speaker == Speaker::System)
        .map(Message::text)
        .filter(|t| !t.is_empty())
        .collect();
    let messages: Vec<Value> = req
        .messages
        .iter()
        .filter(|m| m.speaker != Speaker::System)
        .map(|m| {
            let role = if m.speaker == Speaker::Assistant {
                "assistant"
            } else {
                "user"
            };
            json!({"role": role, "content": encode_content(m)})
        })
        .collect();
    let mut body = json!({
        "model": model,
        "max_tokens": req.max_tokens.unwrap_or(default_max_tokens),
        "messages": messages,
    });
    if !system.is_empty() {
        body["system"] = json!(system.join("\n\n"));
    }
    // Claude models from Opus 4.1 and Sonnet 4.5 on refuse `temperature` and
    // `top_p` in one request (Anthropic advises changing only one); the
    // temperature is what the planner varies, so `top_p` goes only alone.
    match (req.temperature, req.top_p) {
        (Some(t), _) => body["temperature"] = json!(t),
        (None, Some(p)) => body["top_p"] = json!(p),
        (None, None) => {}
    }
    if !req.stop.is_empty() {
        body["stop_sequences"] = json!(req.stop);
    }
    body
}

fn encode_content(m: &Message) -> Value {
    if m.parts.iter().all(|p| matches!(p, Part::Text(_))) {
        return Value::String(m.text());
    }
    Value::Array(
        m.parts
            .iter()
            .map(|p| match p {
                Part::Text(text) => json!({"type": "text", "text": text}),
                Part::Image { png, .. } => json!({
                    "type": "image",
                    "source": {
                        "type": "base64",
                        "media_type": png.media_type(),
                        "data": base64::engine::general_purpose::STANDARD.encode(png.0.as_slice()),
                    },
                }),
            })
            .collect(),
    )
}

/// One Messages answer: its text blocks joined, usage and model name.
#[derive(Debug, PartialEq)]
pub struct Parsed {
    pub text: String,
    pub usage: Usage,
    pub model: Option<String>,
}

impl From<Parsed> for Answer {
    fn from(p: Parsed) -> Answer {
        Answer {
            choices: vec![p.text],
            usage: p.usage,
            model: p.model,
        }
    }
}

#[derive(Deserialize)]
struct WireResponse {
    content: Vec<WireBlock>,
    #[serde(default)]
    usage: Option<WireUsage>,
    #[serde(default)]
    model: Option<String>,
}

#[derive(Deserialize)]
struct WireBlock {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    text: Option<String>,
}

#[derive(Deserialize)]
struct WireUsage {
    #[serde(default)]
    input_tokens: u64,
    #[serde(default)]
    output_tokens: u64,
    #[serde(default)]
    cache_read_input_tokens: Option<u64>,
    #[serde(default)]
    cache_creation_input_tokens: Option<u64>,
}

/// Reads a Messages answer. Anthropic counts cache reads and writes apart from
/// `input_tokens`; they are added back so `Usage::input_tokens` means all input,
/// as it does for OpenAI, with the cache reads in `cached_input_tokens`.
pub fn parse_response(bytes: &[u8]) -> Result<Parsed, String> {
    let wire: WireResponse = serde_json::from_slice(bytes).map_err(|e| {
        let start = String::from_utf8_lossy(&bytes[..bytes.len().min(200)]).into_owned();
        format!("{e} (the answer starts {start:?})")
    })?;
    let text = wire
        .content
        .iter()
        .filter(|b| b.kind == "text")
        .filter_map(|b| b.text.as_deref())
        .collect();
    let usage = wire.usage.map_or(Usage::default(), |u| {
        let read = u.cache_read_input_tokens.unwrap_or(0);
        Usage {
            input_tokens: u.input_tokens + read + u.cache_creation_input_tokens.unwrap_or(0),
            output_tokens: u.output_tokens,
            cached_input_tokens: read,
        }
    });
    Ok(Parsed {
        text,
        usage,
        model: wire.model,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::{ImageDetail, Png};

    #[test]
    fn temperature_and_top_p_never_travel_together() {
        let mut req = ChatRequest::new("reward", vec![Message::user(vec![Part::Text("t".into())])]);
        req.temperature = Some(0.7);
        req.top_p = Some(0.95);
        let body = encode_request("claude-sonnet-4-5", &req, 1024);
        assert_eq!(body["temperature"], json!(0.7_f32));
        assert!(body.get("top_p").is_none(), "{body}");
        req.temperature = None;
        let body = encode_request("claude-sonnet-4-5", &req, 1024);
        assert_eq!(body["top_p"], json!(0.95_f32));
    }

    #[test]
    fn system_messages_go_to_the_top_and_images_are_base64_blocks() {
        let mut req = ChatRequest::new(
            "reward",
            vec![
                Message::system("one"),
                Message::system("two"),
                Message::user(vec![
                    Part::Text("see".into()),
                    Part::Image {
                        png: Png(Arc::new(vec![1, 2, 3])),
                        detail: ImageDetail::Low,
                    },
                ]),
            ],
        );
        req.stop = vec!["END".into()];
        let body = encode_request("claude-sonnet-4-20250514", &req, 1024);
        assert_eq!(body["system"], "one\n\ntwo");
        assert_eq!(body["max_tokens"], 1024);
        assert_eq!(body["stop_sequences"], json!(["END"]));
        assert_eq!(body["messages"].as_array().map(Vec::len), Some(1));
        let blocks = &body["messages"][0]["content"];
        assert_eq!(blocks[0], json!({"type": "text", "text": "see"}));
        assert_eq!(
            blocks[1],
            json!({"type": "image", "source": {"type": "base64", "media_type": "image/png", "data": "AQID"}})
        );
        assert!(body.get("n").is_none() && body.get("stop").is_none());
    }

    #[test]
    fn text_blocks_are_joined_and_cache_reads_count_as_input() {
        let answer = br#"{"model":"claude-3-5-haiku-20241022","content":[
            {"type":"thinking","thinking":"hmm"},{"type":"text","text":"Status: "},{"type":"text","text":"\"success\""}],
            "usage":{"input_tokens":10,"output_tokens":4,"cache_read_input_tokens":90,"cache_creation_input_tokens":5}}"#;
        let p = parse_response(answer).expect("valid answer");
        assert_eq!(p.text, "Status: \"success\"");
        assert_eq!(
            p.usage,
            Usage {
                input_tokens: 105,
                output_tokens: 4,
                cached_input_tokens: 90
            }
        );
    }

    #[test]
    fn an_error_object_is_not_an_answer() {
        assert!(
            parse_response(br#"{"type":"error","error":{"type":"overloaded_error"}}"#).is_err()
        );
    }

    #[test]
    fn id_names_provider_and_model() {
        let mut c = AnthropicConfig::new("claude-sonnet-4-20250514");
        c.api_key = Some(ApiKey::new("sk-ant-secret"));
        assert!(!format!("{c:?}").contains("sk-ant"));
        let m = Anthropic::new(c).expect("valid config");
        assert_eq!(m.id(), "anthropic:claude-sonnet-4-20250514");
    }
}
