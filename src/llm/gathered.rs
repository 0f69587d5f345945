//! What the answers of one call add up to, and the response made of them.
//! Both HTTP adapters send a call as one or several requests (one per sample
//! when the server cannot give `n` at once) and gather their answers here.

use std::time::Instant;

use super::pricing::{Price, known_price};
use super::{ChatRequest, ChatResponse, LlmError, Usage};

/// One request's answer, as an adapter parsed it.
pub(super) struct Answer {
    pub choices: Vec<String>,
    pub usage: Usage,
    /// The model that answered, when the server says.
    pub model: Option<String>,
}

#[derive(Default)]
pub(super) struct Gathered {
    pub choices: Vec<String>,
    pub usage: Usage,
    /// The first answer's model.
    pub model: Option<String>,
    /// Requests sent, failed ones and retries included.
    pub requests: u32,
}

impl Gathered {
    pub fn add(&mut self, answer: impl Into<Answer>) {
        let answer = answer.into();
        self.choices.extend(answer.choices);
        self.usage += answer.usage;
        if self.model.is_none() {
            self.model = answer.model;
        }
    }

    /// Adds the answers of requests sent side by side, each with the count
    /// of requests it took. Any failure fails the call: every sample is
    /// accounted for, as a silently short answer would skew the planner's
    /// frequencies and means.
    pub fn add_all<A: Into<Answer>>(
        &mut self,
        answers: Vec<(Result<A, LlmError>, u32)>,
    ) -> Result<(), LlmError> {
        let mut first_error = None;
        for (answer, sent) in answers {
            self.requests += sent;
            match answer {
                Ok(answer) => self.add(answer),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        first_error.map_or(Ok(()), Err)
    }

    /// The call's response, its choices taken. It is priced at `price` (the
    /// configured one), else at the list price of `configured` (the model
    /// asked for), else of the model that answered.
    pub fn respond(
        &mut self,
        configured: &str,
        price: Option<Price>,
        started: Instant,
    ) -> ChatResponse {
        let model = self.model.take().unwrap_or_else(|| configured.to_string());
        let price = price
            .or_else(|| known_price(configured))
            .or_else(|| known_price(&model));
        ChatResponse {
            cost_usd: price.map(|p| p.cost(&self.usage)),
            choices: std::mem::take(&mut self.choices),
            usage: self.usage,
            model,
            requests: self.requests,
            latency: started.elapsed(),
        }
    }
}

/// Refuses a call for no samples before anything is sent.
pub(super) fn at_least_one_sample(req: &ChatRequest) -> Result<(), LlmError> {
    if req.n == 0 {
        return Err(LlmError::Config(format!(
            "{}: asked for 0 samples; n must be at least 1",
            req.role
        )));
    }
    Ok(())
}
