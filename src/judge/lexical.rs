//! The offline judge: word overlap, no model. It can tell whether an answer
//! names every content word of a reference, not whether it means the same,
//! so every verdict starts with `[offline]` and is marked lexical.

use async_trait::async_trait;

use super::claims::{Claim, ClaimsAnswer, ClaimsQuestion, Label, actual_changes};
use super::{Judge, Judgement};
use crate::domain::diff::{quoted_phrases, unsupported_claims};
use crate::llm::Png;
use crate::planner::RoleError;
use crate::planner::offline::words;

#[derive(Debug, Clone, Copy, Default)]
pub struct LexicalJudge;

fn normalised(text: &str) -> String {
    text.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase()
}

/// Passes when the answer holds every content word of the reference (all
/// of it, when the reference is only stopwords or symbols).
pub fn fuzzy_verdict(reference: &str, answer: &str) -> Judgement {
    let wanted = words(reference);
    let have = words(answer);
    let (pass, reason) = if wanted.is_empty() {
        let pass = normalised(answer).contains(&normalised(reference));
        let how = if pass { "contains" } else { "lacks" };
        (
            pass,
            format!("[offline] lexical: the answer {how} the reference {reference:?} as written"),
        )
    } else {
        let mut missing: Vec<&String> = wanted.iter().filter(|w| !have.contains(w)).collect();
        missing.dedup();
        if missing.is_empty() {
            (
                true,
                "[offline] lexical: the answer has every content word of the reference".into(),
            )
        } else {
            let list = missing
                .iter()
                .map(|w| format!("{w:?}"))
                .collect::<Vec<_>>()
                .join(", ");
            (
                false,
                format!("[offline] lexical: the answer lacks {list} of the reference"),
            )
        }
    };
    Judgement {
        pass,
        reason,
        lexical: true,
        calls: Vec::new(),
    }
}

/// The sentences of a prediction, without the `[offline]` mark and the
/// `State changes:` lead-in.
fn sentences(prediction: &str) -> Vec<String> {
    let text = prediction.trim();
    let text = text.strip_prefix("[offline]").unwrap_or(text).trim_start();
    let text = text.strip_prefix("State changes:").unwrap_or(text);
    text.split(['\n', ';'])
        .flat_map(|l| l.split(". "))
        .map(|s| s.trim().trim_end_matches('.').trim().to_string())
        .filter(|s| !words(s).is_empty())
        .collect()
}

/// What a change is about, for matching words: after its lead-in
/// (`appeared: `), without the element's role (`[link] `), which every
/// prediction names.
fn named(change: &str) -> &str {
    let rest = change.split_once(": ").map_or(change, |(_, rest)| rest);
    match rest.strip_prefix('[').and_then(|r| r.split_once("] ")) {
        Some((_, name)) => name,
        None => rest,
    }
}

/// Labels each sentence of the prediction by the words it shares with the
/// real outcome: a quoted name missing from the page that followed
/// contradicts it; quoted names all present, or most of its words among the
/// real changes, support it; anything else is unverifiable.
pub fn claims_verdict(q: &ClaimsQuestion<'_>) -> ClaimsAnswer {
    let changes = actual_changes(q.actual);
    let change_words: Vec<Vec<String>> = changes.iter().map(|c| words(named(c))).collect();
    let all_change_words: Vec<&String> = change_words.iter().flatten().collect();
    let claims = sentences(q.prediction)
        .into_iter()
        .map(|text| {
            let quoted = quoted_phrases(&text);
            let absent = unsupported_claims(&text, q.after);
            let (label, reason) = if !absent.is_empty() {
                let list = absent
                    .iter()
                    .map(|a| format!("{a:?}"))
                    .collect::<Vec<_>>()
                    .join(", ");
                (
                    Label::Contradicted,
                    format!("[offline] lexical: {list} is not on the page that followed"),
                )
            } else if !quoted.is_empty() {
                (
                    Label::Supported,
                    "[offline] lexical: every quoted name is on the page that followed".into(),
                )
            } else {
                let own = words(&text);
                let shared: Vec<&String> = own
                    .iter()
                    .filter(|w| all_change_words.contains(w))
                    .collect();
                if shared.len() * 2 >= own.len() && !shared.is_empty() {
                    (
                        Label::Supported,
                        format!(
                            "[offline] lexical: most of its words are in the real changes ({})",
                            shared
                                .iter()
                                .map(|w| w.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                } else {
                    (
                        Label::Unverifiable,
                        "[offline] lexical: it quotes no name and shares few words with the real changes".into(),
                    )
                }
            };
            Claim {
                text,
                label,
                reason,
            }
        })
        .collect();
    let predicted = words(q.prediction);
    let missed = change_words
        .iter()
        .enumerate()
        .filter(|(_, ws)| !ws.iter().any(|w| predicted.contains(w)))
        .map(|(i, _)| i)
        .collect();
    ClaimsAnswer {
        claims,
        missed,
        lexical: true,
        calls: Vec::new(),
        unreadable: None,
    }
}

#[async_trait]
impl Judge for LexicalJudge {
    async fn fuzzy_match(
        &self,
        _intent: &str,
        reference: &str,
        answer: &str,
    ) -> Result<Judgement, RoleError> {
        Ok(fuzzy_verdict(reference, answer))
    }

    async fn claims(&self, q: &ClaimsQuestion<'_>) -> Result<ClaimsAnswer, RoleError> {
        Ok(claims_verdict(q))
    }

    async fn image_query(&self, _image: &Png, question: &str) -> Result<Judgement, RoleError> {
        Err(RoleError::Offline {
            role: "judge",
            reason: format!(
                "[offline] the lexical judge cannot look at a screenshot to answer {question:?}; give [judge] a vision model in models.toml"
            ),
        })
    }
}

/// A shop's home with a "Hats" link, and the hats page it opens (two new
/// links): the step the offline judge's tests judge.
#[cfg(test)]
pub(crate) fn hats_pages() -> (crate::domain::Observation, crate::domain::Observation) {
    use crate::domain::{Element, Observation};
    let link = |name: &str| Element {
        role: "link".into(),
        name: name.into(),
        ..Element::default()
    };
    let before = Observation {
        url: "http://shop/".into(),
        title: "Shop".into(),
        elements: vec![link("Hats")],
        ..Observation::default()
    };
    let after = Observation {
        url: "http://shop/c/hats".into(),
        title: "Hats".into(),
        elements: vec![link("Straw hat"), link("Wool beanie")],
        ..Observation::default()
    };
    (before, after)
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;

    #[tokio::test]
    async fn the_offline_judge_matches_content_words_and_says_it_is_lexical() {
        let j = LexicalJudge;
        let ok = j
            .fuzzy_match("Which color?", "Navy blue", "It comes in navy  Blue.")
            .await
            .unwrap();
        assert!(ok.pass && ok.lexical && ok.calls.is_empty());
        assert!(ok.reason.starts_with("[offline] lexical"), "{}", ok.reason);
        let no = j
            .fuzzy_match("Which color?", "Navy blue", "It is blue")
            .await
            .unwrap();
        assert!(!no.pass);
        assert!(no.reason.contains("\"navy\""), "{}", no.reason);
        let symbols = j.fuzzy_match("Price?", "$", "costs $5").await.unwrap();
        assert!(symbols.pass, "{}", symbols.reason);
    }

    #[test]
    fn the_offline_judge_labels_sentences_by_the_page_that_followed() {
        use crate::domain::diff::diff;
        let (before, after) = hats_pages();
        let actual = diff(&before, &after);
        let q = ClaimsQuestion {
            action: "click [1]",
            before: &before,
            after: &after,
            prediction: "[offline] State changes: A \"Straw hat\" link appears. A \"Checkout\" button appears; the footer is redrawn",
            actual: &actual,
            before_shot: None,
            after_shot: None,
        };
        let a = claims_verdict(&q);
        let labels: Vec<Label> = a.claims.iter().map(|c| c.label).collect();
        assert_eq!(
            labels,
            [Label::Supported, Label::Contradicted, Label::Unverifiable]
        );
        assert!(
            a.claims
                .iter()
                .all(|c| c.reason.starts_with("[offline] lexical"))
        );
        let changes = actual_changes(&actual);
        let missed: Vec<&str> = a.missed.iter().map(|&i| changes[i].as_str()).collect();
        assert!(
            missed.contains(&"appeared: [link] [Wool beanie]"),
            "{missed:?}"
        );
        assert!(
            !missed.contains(&"appeared: [link] [Straw hat]"),
            "{missed:?}"
        );
        assert!(a.lexical);
    }

    #[tokio::test]
    async fn the_offline_judge_refuses_to_look_at_a_screenshot() {
        let png = Png(Arc::new(vec![0x89]));
        let err = LexicalJudge
            .image_query(&png, "Is there a red car?")
            .await
            .unwrap_err();
        assert!(err.to_string().contains("[offline]"), "{err}");
        assert!(err.to_string().contains("Is there a red car?"), "{err}");
    }
}
