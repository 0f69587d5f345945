//! The roles backed by chat models: prompts from [`Prompts`], answers read
//! by [`parse`](super::parse) and the action grammar.

use std::sync::Arc;

use async_trait::async_trait;

use super::parse;
use super::prompts::{Prompts, Sight, Vision, action_description};
use super::roles::{
    Answer, CallRecord, ImaginedAction, ImaginedProposal, Policy, Proposal, Refinement, Refiner,
    Reward, RoleError, StepContext, ValueQuery, WorldModel,
};
use crate::domain::{Action, ImaginedStep, ScoreSample, parse_model_output};
use crate::llm::{ChatModel, ChatRequest, ChatResponse, ImageDetail, Message, Part};

/// How one role talks to its model.
#[derive(Clone)]
pub struct LlmRole {
    pub model: Arc<dyn ChatModel>,
    pub prompts: Arc<Prompts>,
    pub detail: ImageDetail,
    /// Sampling temperature for sampled calls (proposals, predictions, scores).
    pub temperature: f32,
    pub max_tokens: u32,
    /// The Dreamer-7B world-model form (`prompt = "dreamer"` in models.toml).
    pub dreamer_style: bool,
    /// Which picture of the page the model gets (`vision`, `som` in models.toml).
    pub sight: Sight,
}

impl LlmRole {
    pub fn new(model: Arc<dyn ChatModel>, prompts: Arc<Prompts>) -> LlmRole {
        LlmRole {
            model,
            prompts,
            detail: ImageDetail::Auto,
            temperature: 1.0,
            max_tokens: 1024,
            dreamer_style: false,
            sight: Sight::Screenshot,
        }
    }

    /// How this role's prompts show the page.
    pub fn vision(&self) -> Vision {
        Vision {
            sight: self.sight,
            detail: self.detail,
        }
    }

    /// One call to the role's model, recorded whether it succeeds or not.
    pub(crate) async fn ask(
        &self,
        role: &str,
        messages: Vec<Message>,
        n: u32,
        temperature: f32,
    ) -> Result<(ChatResponse, CallRecord), RoleError> {
        let mut request = ChatRequest::new(role, messages);
        request.n = n.max(1);
        request.temperature = Some(temperature);
        request.top_p = Some(0.95);
        request.max_tokens = Some(self.max_tokens);
        let started = std::time::Instant::now();
        match self.model.complete_counted(&request).await {
            (Ok(response), _) => {
                let record = record(&request, &response, &self.model.id());
                Ok((response, record))
            }
            (Err(error), sent) => {
                // The failed call is recorded too: its requests were sent
                // (and may be billed), and the inspector shows why it failed.
                let failed = ChatResponse {
                    choices: Vec::new(),
                    usage: Default::default(),
                    model: self.model.id(),
                    // Failed attempts bring no tokens to pay for.
                    cost_usd: Some(0.0),
                    requests: sent,
                    latency: started.elapsed(),
                };
                let mut call = record(&request, &failed, &self.model.id());
                call.error = Some(error.to_string());
                Err(RoleError::Call {
                    error,
                    call: Box::new(call),
                })
            }
        }
    }
}

/// What the inspector's detail view shows of a call.
fn record(request: &ChatRequest, response: &ChatResponse, model: &str) -> CallRecord {
    let prompt = request
        .messages
        .iter()
        .map(|m| {
            let body: Vec<String> = m
                .parts
                .iter()
                .map(|p| match p {
                    Part::Text(t) => t.clone(),
                    Part::Image { png, .. } => format!("[screenshot, {} bytes]", png.0.len()),
                })
                .collect();
            format!("## {:?}\n{}", m.speaker, body.join("\n"))
        })
        .collect::<Vec<_>>()
        .join("\n\n");
    CallRecord {
        role: request.role.clone(),
        model: model.to_string(),
        prompt_chars: prompt.len(),
        prompt,
        responses: response.choices.clone(),
        input_tokens: response.usage.input_tokens,
        output_tokens: response.usage.output_tokens,
        cost_usd: response.cost_usd,
        requests: response.requests,
        images: request.image_count(),
        latency_ms: response.latency.as_millis() as u64,
        error: None,
    }
}

pub struct LlmPolicy(pub LlmRole);

#[async_trait]
impl Policy for LlmPolicy {
    async fn propose(&self, ctx: &StepContext, n: u32) -> Answer<Vec<Proposal>> {
        let r = &self.0;
        let messages = r.prompts.policy(ctx, &[], r.vision());
        let (response, call) = r.ask("policy", messages, n, r.temperature).await?;
        let proposals = response
            .choices
            .into_iter()
            .map(|raw| Proposal {
                parsed: parse_model_output(&raw),
                raw,
            })
            .collect();
        Ok((proposals, vec![call]))
    }

    async fn imagine_next(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        n: u32,
    ) -> Answer<Vec<ImaginedProposal>> {
        let r = &self.0;
        let messages = r.prompts.policy(ctx, chain, r.vision());
        let (response, call) = r.ask("policy", messages, n, r.temperature).await?;
        let proposals = response
            .choices
            .into_iter()
            .map(|raw| ImaginedProposal {
                next: parse::imagined_action(&raw),
                raw,
            })
            .collect();
        Ok((proposals, vec![call]))
    }
}

pub struct LlmRefiner(pub LlmRole);

#[async_trait]
impl Refiner for LlmRefiner {
    async fn refine(&self, ctx: &StepContext, candidates: &[Action]) -> Answer<Refinement> {
        let r = &self.0;
        let messages = r.prompts.refiner(ctx, candidates, r.vision());
        // One careful answer, not a sample.
        let (response, call) = r.ask("refiner", messages, 1, 0.0).await?;
        let raw = response.choices.into_iter().next().unwrap_or_default();
        let keep = parse::refinement(&raw, candidates.len());
        Ok((
            Refinement {
                readable: keep.is_some(),
                keep: keep.unwrap_or_else(|| (0..candidates.len()).collect()),
                raw,
            },
            vec![call],
        ))
    }
}

pub struct LlmWorldModel(pub LlmRole);

impl LlmWorldModel {
    async fn ask_change(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        action: &ImaginedAction,
        samples: u32,
    ) -> Answer<Vec<String>> {
        let r = &self.0;
        let messages = if r.dreamer_style {
            // Dreamer-7B sees the real screenshot only: the changes
            // predicted for the earlier imagined actions come in words
            // before the sentence about this one.
            let description = match action {
                ImaginedAction::Real(a) => action_description(a, &ctx.observation),
                ImaginedAction::Said(words) => words.clone(),
            };
            r.prompts
                .world_model_dreamer(ctx, chain, &description, r.vision())
        } else {
            r.prompts.world_model(ctx, chain, action, r.vision())
        };
        let (response, call) = r
            .ask("world_model", messages, samples, r.temperature)
            .await?;
        let changes = response
            .choices
            .iter()
            .map(|c| parse::state_change(c))
            .collect();
        Ok((changes, vec![call]))
    }
}

#[async_trait]
impl WorldModel for LlmWorldModel {
    async fn predict(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        action: &Action,
        samples: u32,
    ) -> Answer<Vec<String>> {
        let action = ImaginedAction::Real(action.clone());
        self.ask_change(ctx, chain, &action, samples).await
    }

    async fn predict_said(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        words: &str,
        samples: u32,
    ) -> Answer<Vec<String>> {
        let action = ImaginedAction::Said(words.to_string());
        self.ask_change(ctx, chain, &action, samples).await
    }
}

pub struct LlmReward(pub LlmRole);

#[async_trait]
impl Reward for LlmReward {
    async fn score(
        &self,
        ctx: &StepContext,
        trajectory: &[ImaginedStep],
        samples: u32,
    ) -> Answer<Vec<ScoreSample>> {
        let r = &self.0;
        let messages = r.prompts.reward(ctx, trajectory, r.vision());
        let (response, call) = r.ask("reward", messages, samples, r.temperature).await?;
        Ok((
            response.choices.iter().map(|c| parse::score(c)).collect(),
            vec![call],
        ))
    }

    async fn value(
        &self,
        ctx: &StepContext,
        query: &ValueQuery,
        samples: u32,
    ) -> Answer<Vec<ScoreSample>> {
        let r = &self.0;
        let messages = r.prompts.value(ctx, query, r.vision());
        let (response, call) = r.ask("reward", messages, samples, r.temperature).await?;
        Ok((
            response.choices.iter().map(|c| parse::score(c)).collect(),
            vec![call],
        ))
    }

    async fn rerank(
        &self,
        ctx: &StepContext,
        action: &Action,
        samples: u32,
    ) -> Answer<Vec<ScoreSample>> {
        let r = &self.0;
        let messages = r.prompts.rerank(ctx, action, r.vision());
        let (response, call) = r.ask("reward", messages, samples, r.temperature).await?;
        Ok((
            response.choices.iter().map(|c| parse::score(c)).collect(),
            vec![call],
        ))
    }
}
