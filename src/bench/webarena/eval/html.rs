//! `program_html`: each target's page visited, its locator evaluated there, and the
//! selection checked against `required_contents`. Targets on the final page are checked
//! before any target sends the browser elsewhere.

use serde_json::Value;

use super::super::Flavor;
use super::text::{self, alternatives};
use super::{HtmlTarget, Locator, Required, Run, Target, python_text};

/// What a locator selected: text, a number a helper counted, or nothing (the page is not
/// what the task expects).
#[derive(Debug, Clone, PartialEq)]
enum Selected {
    Text(String),
    Number(f64),
    Nothing(String),
}

pub(super) async fn program_html(run: &Run<'_>, targets: &[HtmlTarget]) -> (bool, String) {
    let mut order: Vec<&HtmlTarget> = targets.iter().collect();
    order.sort_by_key(|t| t.url != Target::Last);
    let mut passed = Vec::new();
    for target in order {
        let (pass, why) = check(run, target).await;
        if !pass {
            return (false, why);
        }
        passed.push(why);
    }
    (true, passed.join("; "))
}

async fn check(run: &Run<'_>, target: &HtmlTarget) -> (bool, String) {
    let ctx = run.ctx;
    let url = match run.visit(&target.url).await {
        Ok(u) => u,
        Err(e) => {
            return (
                false,
                format!("the page of a target could not be opened: {e}"),
            );
        }
    };
    for prep in &target.prep {
        // The harness ignores a failing preparation too: the locator then reads what is there.
        let _ = ctx.probe.evaluate(&format!("(() => ({prep}))()")).await;
    }
    let selected = select(run, &target.locator).await;
    let selected = match (ctx.flavor, selected) {
        (Flavor::WebArena, Selected::Text(t)) => Selected::Text(text::unescape_html(&t)),
        (_, s) => s,
    };
    let text = match &selected {
        Selected::Text(t) => t.clone(),
        Selected::Number(n) => python_text(&serde_json::json!(n)),
        Selected::Nothing(why) => return (false, format!("at {url}: {why}")),
    };
    let shown = excerpt(&text);
    let flavor = ctx.flavor;
    let failed = match &target.required {
        Required::Exact(reference) => (!text::exact_match(flavor, reference, &text))
            .then(|| format!("{shown} is not exactly {reference:?}")),
        Required::MustInclude(values) => values
            .iter()
            .find(|v| {
                !alternatives(v).any(|o| match flavor {
                    Flavor::WebArena => text::must_include(flavor, o, &text, false),
                    // VisualWebArena's program_html uses its string rule as is.
                    Flavor::VisualWebArena => text::must_include(flavor, o, &text, true),
                })
            })
            .map(|v| format!("{shown} lacks {v:?}")),
        Required::MustExclude(values) => values
            .iter()
            .find(|v| !text::must_exclude(v, &text))
            .map(|v| format!("{shown} has {v:?}, which it must not")),
        Required::RequiredValues(bounds) => {
            let value = match selected {
                Selected::Number(n) => Some(n),
                _ => text::integer(&text).map(|n| n as f64),
            };
            match value {
                None => Some(format!("{shown} is not a whole number")),
                Some(n) => (!text::required_values(n, bounds))
                    .then(|| format!("{n} is not {}", bounds.join(" and "))),
            }
        }
        Required::Fuzzy(references) => {
            run.unlike_any("NOT USED", alternatives(references), &text, &shown)
                .await
        }
    };
    match failed {
        Some(why) => (false, format!("at {url}: {why}")),
        None => (true, format!("at {url}: {shown} as required")),
    }
}

async fn select(run: &Run<'_>, locator: &Locator) -> Selected {
    let ctx = run.ctx;
    let probe = ctx.probe;
    match locator {
        Locator::Page => match probe.evaluate("document.documentElement.outerHTML").await {
            Ok(Value::String(html)) => Selected::Text(html),
            Ok(other) => Selected::Text(python_text(&other)),
            Err(e) => Selected::Nothing(format!("the page's HTML could not be read: {e}")),
        },
        Locator::Script(expression) => {
            match probe.evaluate(&format!("(() => {expression})()")).await {
                Ok(v) => Selected::Text(python_text(&v)),
                // The harness reads a throwing locator as an empty selection.
                Err(_) => Selected::Text(String::new()),
            }
        }
        Locator::Lambda(expression) => match probe.evaluate(expression).await {
            Ok(v) if truthy(&v) => Selected::Text(python_text(&v)),
            Ok(v) => Selected::Nothing(format!("the locator found nothing ({})", python_text(&v))),
            Err(e) => Selected::Nothing(format!("the locator failed: {e}")),
        },
        Locator::Helper(helper) => {
            if let super::Helper::SkuReview { sku, field } = helper {
                return match ctx.shop {
                    Some(shop) => match shop.latest_review(sku, *field).await {
                        Ok(t) => Selected::Text(t),
                        Err(e) => Selected::Nothing(format!("the shop's API: {e}")),
                    },
                    None => Selected::Nothing("the review needs the shop's REST API".into()),
                };
            }
            let Some(script) = helper.script() else {
                return Selected::Nothing(format!("{helper:?} has no page script"));
            };
            match probe.evaluate(&script).await {
                Ok(Value::Number(n)) => Selected::Number(n.as_f64().unwrap_or(0.0)),
                Ok(v) => Selected::Text(python_text(&v)),
                // Our helpers catch their own errors; this is the browser failing.
                Err(e) => Selected::Nothing(format!("the helper failed: {e}")),
            }
        }
    }
}

/// Python's truth of a value (`if not x`).
fn truthy(v: &Value) -> bool {
    match v {
        Value::Null => false,
        Value::Bool(b) => *b,
        Value::Number(n) => n.as_f64().is_some_and(|f| f != 0.0),
        Value::String(s) => !s.is_empty(),
        Value::Array(a) => !a.is_empty(),
        Value::Object(o) => !o.is_empty(),
    }
}

fn excerpt(text: &str) -> String {
    let flat: String = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if flat.chars().count() > 120 {
        format!("{:?}...", flat.chars().take(120).collect::<String>())
    } else {
        format!("{flat:?}")
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::super::fake::{FakeJudge, FakePage, context};
    use super::super::{Evaluator, Helper, UrlHelper, evaluate};
    use super::*;

    fn target(url: Target, locator: Locator, required: Required) -> HtmlTarget {
        HtmlTarget {
            url,
            locator,
            prep: Vec::new(),
            required,
        }
    }

    async fn run(flavor: Flavor, page: &FakePage, targets: Vec<HtmlTarget>) -> (bool, String) {
        let judge = FakeJudge::default();
        let ctx = context(flavor, "", "http://s/final", page, &judge);
        let v = evaluate(&[Evaluator::ProgramHtml(targets)], &ctx).await;
        (v.pass, v.reason)
    }

    #[tokio::test]
    async fn a_locator_on_the_final_page_must_hold_the_contents() {
        let page = FakePage::at("http://s/final").with(
            "http://s/final",
            "#title",
            Ok(json!("Wireless  Earbuds &amp; Case")),
        );
        let t = |req| {
            vec![target(
                Target::Last,
                Locator::Script("document.querySelector('#title').outerText".into()),
                req,
            )]
        };
        assert!(
            run(
                Flavor::WebArena,
                &page,
                t(Required::MustInclude(vec!["earbuds & case".into()]))
            )
            .await
            .0
        );
        assert!(
            run(
                Flavor::WebArena,
                &page,
                t(Required::Exact("wireless  earbuds & case".into()))
            )
            .await
            .0
        );
        let (pass, why) = run(
            Flavor::WebArena,
            &page,
            t(Required::MustInclude(vec![
                "Headphones |OR| Speaker".into(),
            ])),
        )
        .await;
        assert!(
            !pass && why.contains("lacks \"Headphones |OR| Speaker\""),
            "{why}"
        );
        // VisualWebArena does not decode character references.
        assert!(
            !run(
                Flavor::VisualWebArena,
                &page,
                t(Required::MustInclude(vec!["earbuds & case".into()]))
            )
            .await
            .0
        );
    }

    #[tokio::test]
    async fn a_throwing_locator_selects_nothing_and_a_lambda_that_finds_nothing_fails() {
        let page = FakePage::at("http://s/final")
            .with("http://s/final", "#gone", Err("TypeError: null".into()))
            .with("http://s/final", "#empty", Ok(json!("")));
        let script = vec![target(
            Target::Last,
            Locator::Script("document.querySelector('#gone').outerText".into()),
            Required::MustExclude(vec!["sold".into()]),
        )];
        assert!(
            run(Flavor::VisualWebArena, &page, script).await.0,
            "an empty selection excludes everything"
        );
        let lambda = vec![target(
            Target::Last,
            Locator::Lambda("(() => document.querySelector('#empty').textContent)()".into()),
            Required::MustExclude(vec!["sold".into()]),
        )];
        let (pass, why) = run(Flavor::VisualWebArena, &page, lambda).await;
        assert!(!pass && why.contains("found nothing"), "{why}");
    }

    #[tokio::test]
    async fn other_pages_are_visited_after_the_final_page_and_helpers_count() {
        let targets = vec![
            target(
                Target::Helper(UrlHelper::RedditPostUrl {
                    url: "__last_url__".into(),
                }),
                Locator::Helper(Helper::RedditLatestComment {
                    user: "emma".into(),
                }),
                Required::Exact("great read".into()),
            ),
            target(
                Target::Last,
                Locator::Script("document.querySelector('#a').outerText".into()),
                Required::MustInclude(vec!["final".into()]),
            ),
            target(
                Target::Url("http://s/orders/1".into()),
                Locator::Helper(Helper::OrderQuantity { sku: "B1".into() }),
                Required::RequiredValues(vec![">= 2".into()]),
            ),
        ];
        let page2 = FakePage::at("http://s/f/books/12/-/comment/7")
            .with(
                "http://s/f/books/12/-/comment/7",
                "#a",
                Ok(json!("on the final page")),
            )
            .with(
                "http://s/f/books/12/",
                "comment__content",
                Ok(json!("Great read")),
            )
            .with("http://s/orders/1", "my-orders-table", Ok(json!(3)));
        let judge = FakeJudge::default();
        let ctx = context(
            Flavor::VisualWebArena,
            "",
            "http://s/f/books/12/-/comment/7",
            &page2,
            &judge,
        );
        let v = evaluate(&[Evaluator::ProgramHtml(targets.clone())], &ctx).await;
        assert!(v.pass, "{}", v.reason);
        assert_eq!(
            *page2.visits.lock().unwrap(),
            ["http://s/f/books/12/", "http://s/orders/1"],
            "the final page first"
        );
        // Near miss: one fewer in the order than required.
        let mut short = targets;
        short[2].required = Required::RequiredValues(vec![">= 4".into()]);
        *page2.at.lock().unwrap() = "http://s/f/books/12/-/comment/7".into();
        let v = evaluate(&[Evaluator::ProgramHtml(short)], &ctx).await;
        assert!(
            !v.pass && v.reason.contains("3 is not >= 4"),
            "{}",
            v.reason
        );
    }

    #[tokio::test]
    async fn the_latest_order_without_the_shop_api_fails_saying_so() {
        let page = FakePage::at("http://s/final");
        let t = vec![target(
            Target::Helper(UrlHelper::LatestOrderUrl),
            Locator::Page,
            Required::MustInclude(vec!["x".into()]),
        )];
        let (pass, why) = run(Flavor::VisualWebArena, &page, t).await;
        assert!(!pass && why.contains("REST API"), "{why}");
    }
}
