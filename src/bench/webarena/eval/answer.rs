//! `string_match`: the run's `stop` answer against `reference_answers`, every approach of
//! the task required. Fuzzy references and reasons for `N/A` go to the judge, with the
//! answer as the harness cleans it.

use super::super::Flavor;
use super::text::{self, alternatives};
use super::{AnswerRule, Run};

pub(super) async fn string_match(run: &Run<'_>, rules: &[AnswerRule]) -> (bool, String) {
    let ctx = run.ctx;
    let flavor = ctx.flavor;
    let pred = text::clean(flavor, ctx.answer);
    let shown = if ctx.answer.trim().is_empty() {
        "the run gave no answer".to_string()
    } else {
        format!("the answer {:?}", ctx.answer)
    };
    for rule in rules {
        let failed = match rule {
            AnswerRule::Exact(reference) => (!text::exact_match(flavor, reference, &pred))
                .then(|| format!("{shown} is not exactly {reference:?}")),
            AnswerRule::MustInclude(values) => {
                let whole_word = values.len() == 1;
                values
                    .iter()
                    .find(|v| {
                        let mut options: Vec<&str> = match flavor {
                            // WebArena's string_match reads ` |OR| ` literally.
                            Flavor::WebArena => vec![v.as_str()],
                            Flavor::VisualWebArena => alternatives(v).collect(),
                        };
                        !options
                            .drain(..)
                            .any(|o| text::must_include(flavor, o, &pred, whole_word))
                    })
                    .map(|v| format!("{shown} lacks {v:?}"))
            }
            AnswerRule::MustExclude(values) => values
                .iter()
                .find(|v| !text::must_exclude(v, &pred))
                .map(|v| format!("{shown} has {v:?}, which it must not")),
            AnswerRule::RequiredValues(bounds) => match text::integer(&pred) {
                None => Some(format!("{shown} is not a whole number")),
                Some(n) => (!text::required_values(n as f64, bounds))
                    .then(|| format!("{n} is not {}", bounds.join(" and "))),
            },
            AnswerRule::OneOf(values) => (!values
                .iter()
                .any(|v| pred.contains(&text::clean(flavor, v))))
            .then(|| format!("{shown} has none of {values:?}")),
            AnswerRule::Fuzzy(references) => {
                run.unlike_any(
                    ctx.intent,
                    references.iter().map(String::as_str),
                    &pred,
                    &shown,
                )
                .await
            }
            AnswerRule::Unachievable { note } => {
                if text::exact_match(flavor, "N/A", &pred) {
                    None
                } else {
                    let reference = format!("N/A (the task cannot be done: {note})");
                    let (pass, why) =
                        match ctx.judge.fuzzy_match(ctx.intent, &reference, &pred).await {
                            Ok(j) => run.judged(j),
                            Err(e) => (false, format!("the judge could not answer: {e}")),
                        };
                    (!pass).then(|| {
                        format!("the task cannot be done ({note}), and the judge does not find that in {shown}: {why}")
                    })
                }
            }
        };
        if let Some(why) = failed {
            return (false, why);
        }
    }
    (true, format!("{shown} matches the reference"))
}

#[cfg(test)]
mod tests {
    use super::super::fake::{FakeJudge, FakePage, context};
    use super::super::{Evaluator, evaluate};
    use super::*;

    async fn verdict(
        flavor: Flavor,
        rules: Vec<AnswerRule>,
        answer: &str,
    ) -> (bool, String, Vec<String>) {
        let page = FakePage::at("http://s/");
        let judge = FakeJudge::default();
        let ctx = context(flavor, answer, "http://s/", &page, &judge);
        let v = evaluate(&[Evaluator::StringMatch(rules)], &ctx).await;
        let asked = judge.asked.lock().unwrap().clone();
        (v.pass, v.reason, asked)
    }

    #[tokio::test]
    async fn exact_and_included_answers_pass_and_near_misses_fail() {
        let exact = vec![AnswerRule::Exact("Quest Lumaflex™ Band".into())];
        assert!(
            verdict(Flavor::WebArena, exact.clone(), " \"quest lumaflex™ band\"")
                .await
                .0
        );
        let (pass, why, _) = verdict(Flavor::WebArena, exact, "Quest Lumaflex™ Band, $19").await;
        assert!(!pass && why.contains("is not exactly"), "{why}");

        let include = vec![AnswerRule::MustInclude(vec![
            "Hollister".into(),
            "7".into(),
        ])];
        assert!(
            verdict(Flavor::WebArena, include.clone(), "Hollister, 7 orders")
                .await
                .0
        );
        let (pass, why, _) = verdict(Flavor::WebArena, include, "Hollister only").await;
        assert!(!pass && why.contains("lacks \"7\""), "{why}");
        // A lone one-character reference is a whole token: "0" is not in "10".
        let zero = vec![AnswerRule::MustInclude(vec!["0".into()])];
        assert!(!verdict(Flavor::WebArena, zero.clone(), "10").await.0);
        assert!(verdict(Flavor::WebArena, zero, "0 reviews").await.0);
        // VisualWebArena reads alternatives.
        let or = vec![AnswerRule::MustInclude(vec!["red |OR| crimson".into()])];
        assert!(
            verdict(Flavor::VisualWebArena, or.clone(), "crimson")
                .await
                .0
        );
        assert!(!verdict(Flavor::VisualWebArena, or, "reddish").await.0);
    }

    #[tokio::test]
    async fn numbers_bounds_exclusions_and_one_of_follow_visualwebarena() {
        let bounds = vec![AnswerRule::RequiredValues(vec![
            "> 2".into(),
            "<= 10".into(),
        ])];
        assert!(verdict(Flavor::VisualWebArena, bounds.clone(), "7").await.0);
        assert!(
            !verdict(Flavor::VisualWebArena, bounds.clone(), "11")
                .await
                .0
        );
        let (pass, why, _) = verdict(Flavor::VisualWebArena, bounds, "seven").await;
        assert!(!pass && why.contains("not a whole number"), "{why}");
        let exclude = vec![AnswerRule::MustExclude(vec!["used".into()])];
        assert!(
            verdict(Flavor::VisualWebArena, exclude.clone(), "a new kayak")
                .await
                .0
        );
        assert!(
            !verdict(Flavor::VisualWebArena, exclude, "a used kayak")
                .await
                .0
        );
        let one_of = vec![AnswerRule::OneOf(vec!["Yellow".into(), "gold".into()])];
        assert!(
            verdict(Flavor::VisualWebArena, one_of.clone(), "golden")
                .await
                .0
        );
        assert!(!verdict(Flavor::VisualWebArena, one_of, "amber").await.0);
    }

    #[tokio::test]
    async fn fuzzy_references_and_unachievable_reasons_go_to_the_judge() {
        let fuzzy = vec![AnswerRule::Fuzzy(vec!["January 2023".into()])];
        let (pass, _, asked) = verdict(Flavor::WebArena, fuzzy.clone(), "In JANUARY of 2023").await;
        assert!(pass);
        assert_eq!(
            asked,
            ["fuzzy January 2023 | in january of 2023"],
            "the cleaned answer"
        );
        let (pass, why, _) = verdict(Flavor::WebArena, fuzzy, "February").await;
        assert!(!pass && why.contains("unlike \"January 2023\""), "{why}");

        let na = vec![AnswerRule::Unachievable {
            note: "the item is not sold here".into(),
        }];
        let (pass, _, asked) = verdict(Flavor::WebArena, na.clone(), "n/a").await;
        assert!(pass && asked.is_empty(), "N/A exactly needs no judge");
        // The fake judge looks for the first word of the reference, "N/A".
        let (pass, _, asked) = verdict(Flavor::WebArena, na.clone(), "N/A: it is not sold").await;
        assert!(pass && asked.len() == 1, "{asked:?}");
        assert!(asked[0].contains("the task cannot be done: the item is not sold here"));
        assert!(!verdict(Flavor::WebArena, na, "It costs $5").await.0);
    }
}
