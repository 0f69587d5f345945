//! Evaluators: exact, deterministic checks of how a run ended.
//!
//! A task's success is never judged by a model: an information-seeking task checks the run's
//! `stop` answer, a navigation task the final page's URL, a state-changing task the site's
//! `GET /__state` JSON. [`evaluate`] is a pure function of the evaluator and the [`Outcome`], so
//! the same run always gets the same [`Verdict`], and its reason says what was expected and what
//! was found.

//!
//! Each kind of evaluator has its part: `answer` (and [`normalise`], how answers are compared),
//! `url` and `state` (the checks of [`StateCheck`]).

mod answer;
mod state;
mod url;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::Value;

pub use self::answer::normalise;
use self::answer::{answer_contains, answer_exact};
use self::state::check;
pub use self::state::{OrderItem, StateCheck, VoteTarget};
use self::url::url_matches;

/// How a task's success is decided.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Evaluator {
    /// The normalised answer equals one of `any_of` (normalised the same way).
    AnswerExact { any_of: Vec<String> },
    /// The normalised answer contains every phrase of `all_of` as whole words, and none of
    /// `none_of` (so an answer that lists every candidate does not pass).
    AnswerContains {
        all_of: Vec<String>,
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        none_of: Vec<String>,
    },
    /// The final page's path is `path` (a trailing slash does not matter) and its query has
    /// exactly `query`: listed parameters with these values, any other parameter blank or absent,
    /// as the sites treat a blank field as absent. Host, port and fragment are ignored.
    UrlMatches {
        path: String,
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        query: BTreeMap<String, String>,
    },
    /// Every check holds in the site's `/__state` JSON after the run.
    State { checks: Vec<StateCheck> },
}

impl Evaluator {
    /// The evaluator's name in the task files, for `bench check`'s counts.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Evaluator::AnswerExact { .. } => "answer_exact",
            Evaluator::AnswerContains { .. } => "answer_contains",
            Evaluator::UrlMatches { .. } => "url_matches",
            Evaluator::State { .. } => "state",
        }
    }
}

/// What a run left behind, as far as evaluators care.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Outcome {
    /// The `stop` action's answer, if the run stopped with one.
    pub answer: Option<String>,
    /// The URL of the page the run ended on.
    pub final_url: String,
    /// The site's `GET /__state` JSON after the run (`Value::Null` if not fetched).
    pub state: Value,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Verdict {
    pub pass: bool,
    /// What was expected and what was found, in one line.
    pub reason: String,
}

impl Verdict {
    fn pass(reason: String) -> Verdict {
        Verdict { pass: true, reason }
    }
    fn fail(reason: String) -> Verdict {
        Verdict {
            pass: false,
            reason,
        }
    }
}

/// Judge one outcome. Pure: no IO, no clock, no randomness.
pub fn evaluate(evaluator: &Evaluator, outcome: &Outcome) -> Verdict {
    match evaluator {
        Evaluator::AnswerExact { any_of } => answer_exact(any_of, outcome.answer.as_deref()),
        Evaluator::AnswerContains { all_of, none_of } => {
            answer_contains(all_of, none_of, outcome.answer.as_deref())
        }
        Evaluator::UrlMatches { path, query } => url_matches(path, query, &outcome.final_url),
        Evaluator::State { checks } => {
            let results: Vec<Verdict> = checks.iter().map(|c| check(c, &outcome.state)).collect();
            let pass = !results.is_empty() && results.iter().all(|v| v.pass);
            let reason = if results.is_empty() {
                "the evaluator has no state checks".to_string()
            } else {
                results
                    .iter()
                    .map(|v| v.reason.as_str())
                    .collect::<Vec<_>>()
                    .join("; ")
            };
            Verdict { pass, reason }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluators_read_and_write_their_json_form_and_refuse_unknown_fields() {
        let text = r#"{"type": "state", "checks": [{"check": "cart_has", "product_id": 1001, "qty": 2, "options": {"colour": "Navy"}}]}"#;
        let e: Evaluator = serde_json::from_str(text).expect("parses");
        let back: Evaluator =
            serde_json::from_str(&serde_json::to_string(&e).expect("serialises")).expect("parses");
        assert_eq!(e, back);
        let typo =
            r#"{"type": "state", "checks": [{"check": "cart_has", "product_id": 1001, "qyt": 2}]}"#;
        assert!(serde_json::from_str::<Evaluator>(typo).is_err());
        let typo = r#"{"type": "url_matches", "path": "/", "qurey": {}}"#;
        assert!(serde_json::from_str::<Evaluator>(typo).is_err());
    }
}
