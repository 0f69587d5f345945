//! Which request parameters a Chat Completions model accepts.
//!
//! OpenAI's reasoning models (o1, o3, o4-mini, the gpt-5 family) refuse
//! `max_tokens` (they take `max_completion_tokens`, which also bounds their
//! hidden reasoning tokens) and refuse any `temperature` or `top_p` but the
//! default. Other servers (vLLM, Ollama, llama.cpp, older OpenAI models) take
//! `max_tokens` and sampling parameters. The default is chosen from the model
//! name; `models.toml` can say otherwise per role.

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The name of the output-length parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TokenLimitParam {
    MaxTokens,
    MaxCompletionTokens,
}

impl TokenLimitParam {
    pub fn as_str(self) -> &'static str {
        match self {
            TokenLimitParam::MaxTokens => "max_tokens",
            TokenLimitParam::MaxCompletionTokens => "max_completion_tokens",
        }
    }

    pub fn parse(s: &str) -> Option<TokenLimitParam> {
        [
            TokenLimitParam::MaxTokens,
            TokenLimitParam::MaxCompletionTokens,
        ]
        .into_iter()
        .find(|p| p.as_str() == s)
    }
}

/// How a request's limits and sampling are spelled for one model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RequestParams {
    pub token_limit: TokenLimitParam,
    /// Whether `temperature` and `top_p` are sent at all.
    pub sampling: bool,
}

impl Default for RequestParams {
    /// What every OpenAI-compatible server took before reasoning models.
    fn default() -> RequestParams {
        RequestParams {
            token_limit: TokenLimitParam::MaxTokens,
            sampling: true,
        }
    }
}

impl RequestParams {
    /// The parameters `model` accepts, judged by its name.
    pub fn for_model(model: &str) -> RequestParams {
        if is_reasoning_model(model) {
            RequestParams {
                token_limit: TokenLimitParam::MaxCompletionTokens,
                sampling: false,
            }
        } else {
            RequestParams::default()
        }
    }

    /// The automatic choice for `model`, with what the configuration fixed.
    pub fn resolve(
        model: &str,
        token_limit: Option<TokenLimitParam>,
        sampling: Option<bool>,
    ) -> RequestParams {
        let auto = RequestParams::for_model(model);
        RequestParams {
            token_limit: token_limit.unwrap_or(auto.token_limit),
            sampling: sampling.unwrap_or(auto.sampling),
        }
    }

    /// Rewrites a Chat Completions body (built with `max_tokens`, `temperature`
    /// and `top_p`) into what the model accepts.
    pub fn apply(&self, body: &mut Value) {
        let Some(map) = body.as_object_mut() else {
            return;
        };
        if self.token_limit == TokenLimitParam::MaxCompletionTokens
            && let Some(limit) = map.remove("max_tokens")
        {
            map.insert("max_completion_tokens".into(), limit);
        }
        if !self.sampling {
            map.remove("temperature");
            map.remove("top_p");
        }
    }
}

/// Whether `model` names one of OpenAI's reasoning models. A provider prefix
/// (`openai/o3` on OpenRouter) is ignored; `gpt-5-chat` models are the chat
/// (non-reasoning) variant and take the usual parameters.
pub fn is_reasoning_model(model: &str) -> bool {
    let name = model
        .rsplit('/')
        .next()
        .unwrap_or(model)
        .to_ascii_lowercase();
    let o_series = ["o1", "o3", "o4"].iter().any(|p| {
        name == *p
            || name
                .strip_prefix(p)
                .is_some_and(|rest| rest.starts_with('-'))
    });
    let gpt5 = (name == "gpt-5" || name.starts_with("gpt-5-") || name.starts_with("gpt-5."))
        && !name.contains("-chat");
    o_series || gpt5
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn reasoning_models_are_told_apart_by_name() {
        for m in [
            "o1",
            "o1-mini",
            "o3",
            "o3-mini-2025-01-31",
            "o4-mini",
            "gpt-5",
            "gpt-5-mini",
            "gpt-5-nano",
            "gpt-5.1",
            "openai/o3",
        ] {
            assert!(is_reasoning_model(m), "{m}");
        }
        for m in [
            "gpt-4o",
            "gpt-4.1-mini",
            "gpt-5-chat-latest",
            "osunlp/Dreamer-7B",
            "olmo-7b",
            "o1x",
            "smollm2",
        ] {
            assert!(!is_reasoning_model(m), "{m}");
        }
    }

    #[test]
    fn a_reasoning_model_gets_max_completion_tokens_and_no_sampling() {
        let mut body =
            json!({"model": "o3", "max_tokens": 512, "temperature": 0.0, "top_p": 0.95, "n": 2});
        RequestParams::for_model("o3").apply(&mut body);
        assert_eq!(
            body,
            json!({"model": "o3", "max_completion_tokens": 512, "n": 2})
        );
    }

    #[test]
    fn other_models_keep_the_body_as_built() {
        let before =
            json!({"model": "gpt-4o", "max_tokens": 512, "temperature": 1.0, "top_p": 0.95});
        let mut body = before.clone();
        RequestParams::for_model("gpt-4o").apply(&mut body);
        assert_eq!(body, before);
    }

    #[test]
    fn configuration_overrides_the_guess_key_by_key() {
        let p = RequestParams::resolve(
            "my-proxy-model",
            Some(TokenLimitParam::MaxCompletionTokens),
            None,
        );
        assert_eq!(p.token_limit, TokenLimitParam::MaxCompletionTokens);
        assert!(p.sampling, "sampling stays automatic");
        let p = RequestParams::resolve("o4-mini", None, Some(true));
        assert_eq!(p.token_limit, TokenLimitParam::MaxCompletionTokens);
        assert!(p.sampling);
    }
}
