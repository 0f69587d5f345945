//! The evaluators of WebArena and VisualWebArena, as their harnesses define them: a task
//! passes when every evaluator in its `eval_types` passes (the harness multiplies their 0/1
//! scores). Each evaluator is read from the task file when it loads ([`Evaluator`]), so a
//! form we cannot evaluate refuses the task before anything runs; judging needs the final
//! page ([`Probe`]: a browser in the real runs, a fake in unit tests), the `[judge]` role
//! for `fuzzy_match` and `page_image_query`, and for a few helpers the shop's REST API
//! ([`ShopApi`]).

mod answer;
pub mod helpers;
mod html;
mod image;
pub mod text;
pub mod url;

use std::sync::atomic::{AtomicBool, Ordering};

use async_trait::async_trait;

pub use helpers::{Helper, ReviewField, UrlHelper};
pub use url::UrlRule;

use super::Flavor;
use crate::judge::Judge;
use crate::planner::CallRecord;

/// One evaluator of a task, read from its `eval`.
#[derive(Debug, Clone, PartialEq)]
pub enum Evaluator {
    /// The `stop` answer against `reference_answers`.
    StringMatch(Vec<AnswerRule>),
    /// The final page's URL against `reference_url` (` |OR| ` alternatives).
    UrlMatch { reference: String, rule: UrlRule },
    /// Text of pages after the run (`program_html`), each target checked.
    ProgramHtml(Vec<HtmlTarget>),
    /// Images of pages after the run, asked about by the judge (`page_image_query`).
    PageImageQuery(Vec<ImageQuery>),
}

impl Evaluator {
    /// The name the task files use.
    pub fn name(&self) -> &'static str {
        match self {
            Evaluator::StringMatch(_) => "string_match",
            Evaluator::UrlMatch { .. } => "url_match",
            Evaluator::ProgramHtml(_) => "program_html",
            Evaluator::PageImageQuery(_) => "page_image_query",
        }
    }

    /// Whether judging it asks the `[judge]` role.
    pub fn needs_judge(&self) -> bool {
        match self {
            Evaluator::StringMatch(rules) => rules
                .iter()
                .any(|r| matches!(r, AnswerRule::Fuzzy(_) | AnswerRule::Unachievable { .. })),
            Evaluator::ProgramHtml(targets) => targets
                .iter()
                .any(|t| matches!(t.required, Required::Fuzzy(_))),
            Evaluator::PageImageQuery(_) => true,
            Evaluator::UrlMatch { .. } => false,
        }
    }
}

/// One approach of `reference_answers`.
#[derive(Debug, Clone, PartialEq)]
pub enum AnswerRule {
    Exact(String),
    MustInclude(Vec<String>),
    MustExclude(Vec<String>),
    RequiredValues(Vec<String>),
    OneOf(Vec<String>),
    /// Each reference judged as meaning the same as the answer.
    Fuzzy(Vec<String>),
    /// `fuzzy_match: "N/A"`: the answer says the task cannot be done, `N/A` exactly or with
    /// a reason the judge accepts against `string_note`.
    Unachievable {
        note: String,
    },
}

/// Which page a target reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// The page the run ended on.
    Last,
    Url(String),
    Helper(UrlHelper),
}

/// What a `program_html` target selects on its page.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Locator {
    /// The page's whole HTML.
    Page,
    /// A `document.`... expression; its value as text ("" when it throws).
    Script(String),
    /// A `lambda:` expression; a throw or an empty value fails the target.
    Lambda(String),
    Helper(Helper),
}

/// What a target's selection must satisfy.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Required {
    Exact(String),
    MustInclude(Vec<String>),
    MustExclude(Vec<String>),
    RequiredValues(Vec<String>),
    /// ` |OR| `-separated references, each judged (the harness multiplies them).
    Fuzzy(String),
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HtmlTarget {
    pub url: Target,
    pub locator: Locator,
    /// Scripts run on the page before the locator (errors ignored, as the harness does).
    pub prep: Vec<String>,
    pub required: Required,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageQuery {
    pub url: Target,
    /// `""` for every image of the page, `.class` for the images in (or being) those elements.
    pub class: String,
    /// Questions about the images and the answer each must have.
    pub vqa: Vec<(String, String)>,
}

/// The page after a run, as the evaluators read it.
#[async_trait]
pub trait Probe: Send + Sync {
    async fn current_url(&self) -> Result<String, String>;
    async fn goto(&self, url: &str) -> Result<(), String>;
    /// The value of a JavaScript expression in the page (promises awaited); `Err` when it
    /// throws or the page cannot be reached.
    async fn evaluate(&self, expression: &str) -> Result<serde_json::Value, String>;
}

/// The shop's REST API, for the helpers that read orders and reviews from it.
#[async_trait]
pub trait ShopApi: Send + Sync {
    async fn latest_order_url(&self) -> Result<String, String>;
    async fn latest_review(&self, sku: &str, field: ReviewField) -> Result<String, String>;
}

/// What judging a task needs.
pub struct Context<'a> {
    pub flavor: Flavor,
    pub intent: &'a str,
    /// The `stop` answer ("" when the run ended without one, as the harness's fake stop).
    pub answer: &'a str,
    pub string_note: &'a str,
    /// The URL the run ended on, read before any evaluator navigates.
    pub final_url: &'a str,
    pub probe: &'a dyn Probe,
    pub judge: &'a dyn Judge,
    pub shop: Option<&'a dyn ShopApi>,
}

/// One evaluator's verdict.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Check {
    pub evaluator: &'static str,
    pub pass: bool,
    pub reason: String,
}

#[derive(Debug, Clone, Default)]
pub struct Verdict {
    pub pass: bool,
    /// Every check's reason, `name: pass|FAIL: why`, joined by "; ".
    pub reason: String,
    pub checks: Vec<Check>,
    /// The judge's model calls.
    pub calls: Vec<CallRecord>,
    /// Whether a lexical (offline) judge decided a part.
    pub lexical: bool,
}

/// What the evaluators of one task share while judging: the context, whether the browser
/// has left the final page, and the judge's calls so far.
pub(crate) struct Run<'a> {
    pub ctx: &'a Context<'a>,
    moved: AtomicBool,
    calls: std::sync::Mutex<Vec<CallRecord>>,
    lexical: AtomicBool,
}

impl Run<'_> {
    /// Brings the browser to the target's page; the URL it is at.
    async fn visit(&self, target: &Target) -> Result<String, String> {
        let url = match target {
            Target::Last => {
                if self.moved.load(Ordering::Relaxed) {
                    // Back to the final page by its URL (what it showed from a form or a
                    // script is gone: the targets on it are checked first for that reason).
                    self.ctx.probe.goto(self.ctx.final_url).await?;
                    self.moved.store(false, Ordering::Relaxed);
                }
                return Ok(self.ctx.final_url.to_string());
            }
            Target::Url(url) => url.clone(),
            Target::Helper(UrlHelper::RedditPostUrl { url }) => {
                helpers::reddit_post_url(&url.replace("__last_url__", self.ctx.final_url))
            }
            Target::Helper(UrlHelper::LatestOrderUrl) => match self.ctx.shop {
                Some(shop) => shop.latest_order_url().await?,
                None => return Err("the latest order's URL needs the shop's REST API".into()),
            },
        };
        self.moved.store(true, Ordering::Relaxed);
        self.ctx.probe.goto(&url).await?;
        Ok(url)
    }

    /// Asks the judge whether `answer` matches each of `references` in turn;
    /// the first it finds unlike is the reason the check fails (`shown` names
    /// the answer in it). `None` when every reference matches.
    async fn unlike_any<'r>(
        &self,
        intent: &str,
        references: impl IntoIterator<Item = &'r str>,
        answer: &str,
        shown: &str,
    ) -> Option<String> {
        for reference in references {
            let (pass, why) = match self.ctx.judge.fuzzy_match(intent, reference, answer).await {
                Ok(j) => self.judged(j),
                Err(e) => (false, format!("the judge could not answer: {e}")),
            };
            if !pass {
                return Some(format!(
                    "the judge finds {shown} unlike {reference:?}: {why}"
                ));
            }
        }
        None
    }

    /// Asks the judge; its calls are kept, a failure is a failed check with the reason.
    fn judged(&self, judgement: crate::judge::Judgement) -> (bool, String) {
        if judgement.lexical {
            self.lexical.store(true, Ordering::Relaxed);
        }
        if let Ok(mut calls) = self.calls.lock() {
            calls.extend(judgement.calls);
        }
        (judgement.pass, judgement.reason)
    }
}

/// Judges a run by all of a task's evaluators, in the harness's sense: it passes when each
/// passes. The ones that read the final page in place run first, then those that visit
/// other pages.
pub async fn evaluate(evaluators: &[Evaluator], ctx: &Context<'_>) -> Verdict {
    let run = Run {
        ctx,
        moved: AtomicBool::new(false),
        calls: std::sync::Mutex::new(Vec::new()),
        lexical: AtomicBool::new(false),
    };
    let mut order: Vec<&Evaluator> = evaluators.iter().collect();
    order.sort_by_key(|e| match e {
        Evaluator::StringMatch(_) | Evaluator::UrlMatch { .. } => 0,
        Evaluator::ProgramHtml(_) => 1,
        Evaluator::PageImageQuery(_) => 2,
    });
    let mut checks = Vec::new();
    for e in order {
        let (pass, reason) = match e {
            Evaluator::StringMatch(rules) => answer::string_match(&run, rules).await,
            Evaluator::UrlMatch { reference, rule } => {
                url::url_match(ctx.flavor, *rule, reference, ctx.final_url)
            }
            Evaluator::ProgramHtml(targets) => html::program_html(&run, targets).await,
            Evaluator::PageImageQuery(queries) => image::page_image_query(&run, queries).await,
        };
        checks.push(Check {
            evaluator: e.name(),
            pass,
            reason,
        });
    }
    let pass = !checks.is_empty() && checks.iter().all(|c| c.pass);
    let reason = checks
        .iter()
        .map(|c| {
            format!(
                "{}: {}: {}",
                c.evaluator,
                if c.pass { "pass" } else { "FAIL" },
                c.reason
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    Verdict {
        pass,
        reason,
        checks,
        calls: run.calls.into_inner().unwrap_or_default(),
        lexical: run.lexical.load(Ordering::Relaxed),
    }
}

/// A page value as text the way the harness's Python prints it (`str()`): numbers without a
/// needless `.0` only when they are integers, `None`, `True`/`False`.
pub fn python_text(value: &serde_json::Value) -> String {
    use serde_json::Value;
    match value {
        Value::String(s) => s.clone(),
        Value::Null => "None".into(),
        Value::Bool(true) => "True".into(),
        Value::Bool(false) => "False".into(),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.to_string(),
            (None, Some(f)) if f.fract() == 0.0 && f.abs() < 1e16 => format!("{f:.1}"),
            _ => n.to_string(),
        },
        other => other.to_string(),
    }
}

#[cfg(test)]
pub(crate) mod fake {
    //! A page and a judge for the evaluators' unit tests: pages are HTML-free maps from URL
    //! to the values expressions yield, so each test states exactly what the page shows.

    use std::collections::BTreeMap;
    use std::sync::Mutex;

    use super::*;
    use crate::judge::Judgement;
    use crate::llm::Png;
    use crate::planner::RoleError;

    #[derive(Default)]
    pub struct FakePage {
        pub at: Mutex<String>,
        /// (url, expression fragment) → value; the first fragment the expression holds answers.
        pub values: Vec<(String, String, Result<serde_json::Value, String>)>,
        pub visits: Mutex<Vec<String>>,
    }

    impl FakePage {
        pub fn at(url: &str) -> FakePage {
            FakePage {
                at: Mutex::new(url.into()),
                ..FakePage::default()
            }
        }

        pub fn with(
            mut self,
            url: &str,
            fragment: &str,
            value: Result<serde_json::Value, String>,
        ) -> FakePage {
            self.values.push((url.into(), fragment.into(), value));
            self
        }
    }

    #[async_trait]
    impl Probe for FakePage {
        async fn current_url(&self) -> Result<String, String> {
            Ok(self.at.lock().unwrap().clone())
        }
        async fn goto(&self, url: &str) -> Result<(), String> {
            *self.at.lock().unwrap() = url.into();
            self.visits.lock().unwrap().push(url.into());
            Ok(())
        }
        async fn evaluate(&self, expression: &str) -> Result<serde_json::Value, String> {
            let at = self.at.lock().unwrap().clone();
            self.values
                .iter()
                .find(|(u, f, _)| *u == at && expression.contains(f.as_str()))
                .map(|(_, _, v)| v.clone())
                .unwrap_or_else(|| Err(format!("nothing scripted for {expression:?} at {at}")))
        }
    }

    /// Passes a fuzzy match when the answer contains the reference's first word; answers
    /// image questions from a table of (question fragment → yes/no).
    #[derive(Default)]
    pub struct FakeJudge {
        pub images: BTreeMap<String, bool>,
        pub asked: Mutex<Vec<String>>,
    }

    #[async_trait]
    impl Judge for FakeJudge {
        async fn fuzzy_match(
            &self,
            _intent: &str,
            reference: &str,
            answer: &str,
        ) -> Result<Judgement, RoleError> {
            self.asked
                .lock()
                .unwrap()
                .push(format!("fuzzy {reference} | {answer}"));
            let first = reference
                .split_whitespace()
                .next()
                .unwrap_or("")
                .to_lowercase();
            Ok(Judgement {
                pass: answer.to_lowercase().contains(&first),
                reason: format!("fake: looked for {first:?}"),
                lexical: false,
                calls: Vec::new(),
            })
        }
        async fn image_query(&self, image: &Png, question: &str) -> Result<Judgement, RoleError> {
            self.asked
                .lock()
                .unwrap()
                .push(format!("image {} | {question}", image.0.len()));
            let pass = self
                .images
                .iter()
                .find(|(q, _)| question.contains(q.as_str()))
                .map(|(_, v)| *v)
                .unwrap_or(false);
            Ok(Judgement {
                pass,
                reason: "fake".into(),
                lexical: false,
                calls: Vec::new(),
            })
        }
    }

    pub fn context<'a>(
        flavor: Flavor,
        answer: &'a str,
        final_url: &'a str,
        page: &'a FakePage,
        judge: &'a FakeJudge,
    ) -> Context<'a> {
        Context {
            flavor,
            intent: "the intent",
            answer,
            string_note: "the item is not sold here",
            final_url,
            probe: page,
            judge,
            shop: None,
        }
    }
}
