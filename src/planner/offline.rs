//! The offline roles: lexical, no language model, no key, no network beyond
//! the site itself. A baseline and a demo: they rank elements by
//! word overlap with the task, peek at same-origin link targets with a GET
//! to imagine where a click leads, and score predictions by how much of the
//! task they mention. Everything they write starts with `[offline]`.

mod dialog;

use std::collections::HashSet;
use std::sync::Arc;
use std::time::Duration;

use async_trait::async_trait;

use super::roles::{
    Answer, ImaginedAction, ImaginedProposal, Policy, Proposal, Refinement, Refiner, Reward,
    RoleDescriptions, RoleError, Roles, StepContext, WorldModel,
};
use crate::domain::{
    Action, Element, Executed, ImaginedStep, Observation, ScoreSample, ScrollDirection, Verdict,
};

/// Words that say what to do rather than what to find.
const STOPWORDS: [&str; 48] = [
    "a", "an", "the", "to", "of", "for", "in", "on", "and", "or", "with", "at", "by", "from", "is",
    "are", "me", "my", "i", "it", "its", "that", "this", "what", "which", "how", "open", "find",
    "show", "go", "navigate", "view", "visit", "click", "page", "category", "section", "product",
    "item", "details", "search", "look", "up", "list", "get", "see", "tell", "please",
];

/// Lowercase content words, with a crude plural folding so "shoes" meets "shoe".
pub fn words(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty() && !STOPWORDS.contains(w))
        .map(|w| fold(w).to_string())
        .collect()
}

fn fold(w: &str) -> &str {
    if w.len() > 3 && w.ends_with('s') && !w.ends_with("ss") {
        &w[..w.len() - 1]
    } else {
        w
    }
}

/// The share of the task's content words that `text` mentions.
pub fn coverage(task: &str, text: &str) -> f64 {
    let wanted: HashSet<String> = words(task).into_iter().collect();
    if wanted.is_empty() {
        return 0.0;
    }
    let have: HashSet<String> = words(text).into_iter().collect();
    wanted.intersection(&have).count() as f64 / wanted.len() as f64
}

/// A quoted phrase of the task, or what follows "search for", as a query.
fn query_of(task: &str) -> Option<String> {
    for q in ['"', '\u{201c}', '\''] {
        let close = if q == '\u{201c}' { '\u{201d}' } else { q };
        if let Some(start) = task.find(q) {
            let rest = &task[start + q.len_utf8()..];
            if let Some(end) = rest.find(close) {
                let phrase = rest[..end].trim();
                if !phrase.is_empty() {
                    return Some(phrase.to_string());
                }
            }
        }
    }
    let lower = task.to_lowercase();
    for lead in ["search for ", "look for ", "look up "] {
        if let Some(at) = lower.find(lead) {
            let phrase = task[at + lead.len()..]
                .split(['.', ',', ';'])
                .next()
                .unwrap_or("")
                .trim();
            if !phrase.is_empty() {
                return Some(phrase.to_string());
            }
        }
    }
    None
}

fn element_text(e: &Element) -> String {
    let path = e
        .href
        .as_deref()
        .and_then(|h| url::Url::parse(h).ok())
        .map(|u| u.path().replace(['/', '-', '_'], " "))
        .unwrap_or_default();
    format!("{} {}", e.name, path)
}

/// Actions the offline policy considers, with a lexical score each.
fn scored_actions(ctx: &StepContext) -> Vec<(Action, f64)> {
    let obs = &ctx.observation;
    // A dialog holds the page: answering it is all there is to do.
    if let Some(d) = &obs.dialog {
        return dialog::answers(&ctx.task, d);
    }
    let last = ctx.history.last().map(String::as_str);
    let mut out: Vec<(Action, f64)> = Vec::new();
    let page_text = format!("{} {}", obs.title, obs.url);
    let here = coverage(&ctx.task, &page_text);
    // A results page is the way to the thing, not the thing.
    let listing = ["result", "search"]
        .iter()
        .any(|w| obs.title.to_lowercase().contains(w) || obs.url.contains(&format!("/{w}")));
    if here >= 0.99 && !ctx.history.is_empty() && !listing {
        // The page is what the task asks for.
        out.push((
            Action::Stop {
                answer: obs.title.clone(),
            },
            3.0,
        ));
    }
    // Without a quoted query, the task's content words are the search.
    let (query, query_score) = match query_of(&ctx.task) {
        Some(q) => (Some(q), 2.0),
        None => {
            let content: Vec<&str> = ctx
                .task
                .split(|c: char| !c.is_alphanumeric() && c != '-')
                .filter(|w| !w.is_empty() && !STOPWORDS.contains(&w.to_lowercase().as_str()))
                .collect();
            ((!content.is_empty()).then(|| content.join(" ")), 1.0)
        }
    };
    for e in obs
        .elements
        .iter()
        .filter(|e| e.id.is_some() && !e.disabled)
    {
        let Some(id) = e.id else { continue };
        let overlap = coverage(&ctx.task, &element_text(e));
        let action = match e.role.as_str() {
            "textbox" | "searchbox" | "combobox" if e.options.is_empty() => {
                let Some(q) = &query else { continue };
                let searchy = words(&e.name).iter().any(|w| w == "search" || w == "query")
                    || e.role == "searchbox"
                    || e.name.to_lowercase().contains("search");
                if !searchy || e.value.as_deref() == Some(q.as_str()) {
                    continue;
                }
                (
                    Action::Type {
                        id,
                        text: q.clone(),
                        enter: true,
                    },
                    query_score,
                )
            }
            "combobox" | "listbox" => {
                let Some(option) = e
                    .options
                    .iter()
                    .filter(|o| coverage(&ctx.task, o) > 0.0)
                    .max_by(|a, b| coverage(&ctx.task, a).total_cmp(&coverage(&ctx.task, b)))
                else {
                    continue;
                };
                if e.value.as_deref() == Some(option.as_str()) {
                    continue;
                }
                (
                    Action::Select {
                        id,
                        option: option.clone(),
                    },
                    1.0 + coverage(&ctx.task, option),
                )
            }
            _ if overlap > 0.0 => (Action::Click { id }, overlap * 2.0),
            _ => continue,
        };
        // The history names each action's element, so the same id on a
        // renumbered page is not the action just taken.
        if Some(Executed::on(&action.0, obs).to_string().as_str()) == last {
            continue;
        }
        out.push(action);
    }
    if out.is_empty() && obs.scroll.percent_seen() < 100 {
        out.push((
            Action::Scroll {
                direction: ScrollDirection::Down,
            },
            0.5,
        ));
    }
    if out.is_empty() {
        out.push((
            Action::Stop {
                answer: String::new(),
            },
            0.1,
        ));
    }
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    out
}

/// Spreads `n` samples over the actions in proportion to their scores
/// (largest remainders), so the planner's frequency ranking sees the order.
fn spread(actions: &[(Action, f64)], n: u32) -> Vec<Action> {
    let total: f64 = actions.iter().map(|(_, s)| s).sum();
    if actions.is_empty() || total <= 0.0 {
        return Vec::new();
    }
    let mut counts: Vec<(usize, u32, f64)> = actions
        .iter()
        .enumerate()
        .map(|(i, (_, s))| {
            let exact = s / total * f64::from(n);
            (i, exact.floor() as u32, exact - exact.floor())
        })
        .collect();
    let mut left = n - counts.iter().map(|c| c.1).sum::<u32>();
    let mut by_rest: Vec<usize> = (0..counts.len()).collect();
    by_rest.sort_by(|&a, &b| counts[b].2.total_cmp(&counts[a].2).then(a.cmp(&b)));
    for i in by_rest {
        if left == 0 {
            break;
        }
        counts[i].1 += 1;
        left -= 1;
    }
    let mut out = Vec::new();
    for (i, count, _) in counts {
        for _ in 0..count {
            out.push(actions[i].0.clone());
        }
    }
    out
}

pub struct OfflinePolicy;

#[async_trait]
impl Policy for OfflinePolicy {
    async fn propose(&self, ctx: &StepContext, n: u32) -> Answer<Vec<Proposal>> {
        let actions = scored_actions(ctx);
        let proposals = spread(&actions, n)
            .into_iter()
            .map(|a| Proposal {
                raw: format!("[offline] word overlap with the task suggests `{a}`"),
                parsed: Ok(a),
            })
            .collect();
        Ok((proposals, Vec::new()))
    }

    async fn imagine_next(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        n: u32,
    ) -> Answer<Vec<ImaginedProposal>> {
        // The imagined page is only text: stop once it covers the task.
        let last = chain.last().map(|s| s.change.as_str()).unwrap_or("");
        let action = if coverage(&ctx.task, last) >= 0.99 {
            Action::Stop {
                answer: String::new(),
            }
        } else {
            let taken: HashSet<String> = chain.iter().map(|s| s.text()).collect();
            scored_actions(ctx)
                .into_iter()
                .map(|(a, _)| a)
                .find(|a| !taken.contains(&a.to_string()))
                .unwrap_or(Action::Stop {
                    answer: String::new(),
                })
        };
        // Deterministic: every sample is the same. The offline policy
        // reads no pictures, so its actions stay those of the real page's
        // element list, in the grammar.
        let proposal = ImaginedProposal {
            raw: format!("[offline] imagined next: `{action}`"),
            next: Some(ImaginedAction::Real(action)),
        };
        Ok((vec![proposal; n.max(1) as usize], Vec::new()))
    }
}

pub struct OfflineRefiner;

#[async_trait]
impl Refiner for OfflineRefiner {
    async fn refine(&self, ctx: &StepContext, candidates: &[Action]) -> Answer<Refinement> {
        let keep: Vec<usize> = candidates
            .iter()
            .enumerate()
            .filter(
                |(_, a)| match a.element().and_then(|id| ctx.observation.element(id)) {
                    Some(e) => {
                        coverage(&ctx.task, &element_text(e)) > 0.0
                            || !matches!(a, Action::Click { .. })
                    }
                    None => true,
                },
            )
            .map(|(i, _)| i)
            .collect();
        let readable = !keep.is_empty();
        Ok((
            Refinement {
                keep,
                readable,
                raw: "[offline] kept the candidates that share a word with the task".into(),
            },
            Vec::new(),
        ))
    }
}

/// Predicts by looking: a same-origin link's target is fetched and its title
/// and headings become the predicted change.
pub struct OfflineWorldModel {
    http: reqwest::Client,
}

impl OfflineWorldModel {
    pub fn new() -> Result<OfflineWorldModel, RoleError> {
        crate::install_crypto_provider();
        let http = reqwest::Client::builder()
            .timeout(Duration::from_secs(3))
            .redirect(reqwest::redirect::Policy::limited(5))
            .build()
            .map_err(|e| RoleError::Offline {
                role: "world_model",
                reason: format!("cannot build an HTTP client: {e}"),
            })?;
        Ok(OfflineWorldModel { http })
    }

    async fn peek(&self, obs: &Observation, href: &str) -> Option<String> {
        let base = url::Url::parse(&obs.url).ok()?;
        let target = base.join(href).ok()?;
        if target.origin() != base.origin() {
            return None;
        }
        let body = self
            .http
            .get(target.clone())
            .send()
            .await
            .ok()?
            .text()
            .await
            .ok()?;
        let title = tag_text(&body, "title")
            .into_iter()
            .next()
            .unwrap_or_default();
        let mut headings = tag_text(&body, "h1");
        headings.extend(tag_text(&body, "h2").into_iter().take(4));
        Some(format!(
            "[offline] the browser opens {target}, titled \"{title}\"; the page shows {}",
            if headings.is_empty() {
                "no headings".to_string()
            } else {
                headings
                    .iter()
                    .map(|h| format!("\"{h}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        ))
    }

    async fn change(&self, obs: &Observation, action: &Action) -> String {
        if let Some(said) = dialog::change(action, obs.dialog.as_ref()) {
            return said;
        }
        let el = action.element().and_then(|id| obs.element(id));
        let name = el.map(|e| e.name.as_str()).unwrap_or("");
        match action {
            Action::Click { .. } | Action::Hover { .. } => {
                if let (Action::Click { .. }, Some(href)) =
                    (action, el.and_then(|e| e.href.as_deref()))
                    && let Some(seen) = self.peek(obs, href).await
                {
                    return seen;
                }
                let verb = if matches!(action, Action::Hover { .. }) {
                    "hovered"
                } else {
                    "pressed"
                };
                format!(
                    "[offline] \"{name}\" is {verb}; what it opens cannot be seen without a model"
                )
            }
            Action::Type { text, enter, .. } => format!(
                "[offline] the field \"{name}\" now holds \"{text}\"{}",
                if *enter {
                    ", and the form is submitted to show results for it"
                } else {
                    ""
                }
            ),
            Action::Select { option, .. } => format!("[offline] \"{name}\" now shows \"{option}\""),
            Action::Goto { url } => match self.peek(obs, url).await {
                Some(seen) => seen,
                None => format!("[offline] the browser opens {url}"),
            },
            Action::Scroll { direction } => {
                format!(
                    "[offline] the page scrolls {}, showing other parts of it",
                    direction.as_str()
                )
            }
            Action::Stop { .. } => "[offline] the task ends here".into(),
            other => format!("[offline] `{other}` happens"),
        }
    }
}

/// The text inside each `<tag ...>...</tag>` of an HTML document, tags removed.
fn tag_text(html: &str, tag: &str) -> Vec<String> {
    let lower = html.to_ascii_lowercase();
    let (open, close) = (format!("<{tag}"), format!("</{tag}>"));
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(start) = lower[at..].find(&open).map(|i| i + at) {
        let Some(body_start) = lower[start..].find('>').map(|i| i + start + 1) else {
            break;
        };
        let Some(end) = lower[body_start..].find(&close).map(|i| i + body_start) else {
            break;
        };
        let text = strip_tags(&html[body_start..end]);
        if !text.is_empty() {
            out.push(text);
        }
        at = end + close.len();
    }
    out
}

fn strip_tags(html: &str) -> String {
    let mut out = String::new();
    let mut in_tag = false;
    for c in html.chars() {
        match c {
            '<' => in_tag = true,
            '>' => in_tag = false,
            _ if !in_tag => out.push(c),
            _ => {}
        }
    }
    let decoded = out
        .replace("&amp;", "&")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&middot;", "·")
        .replace("&nbsp;", " ");
    decoded.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[async_trait]
impl WorldModel for OfflineWorldModel {
    async fn predict(
        &self,
        ctx: &StepContext,
        _chain: &[ImaginedStep],
        action: &Action,
        samples: u32,
    ) -> Answer<Vec<String>> {
        // Deterministic: the S samples agree, and the planner scores them once.
        let change = self.change(&ctx.observation, action).await;
        Ok((vec![change; samples.max(1) as usize], Vec::new()))
    }
}

pub struct OfflineReward;

#[async_trait]
impl Reward for OfflineReward {
    async fn score(
        &self,
        ctx: &StepContext,
        trajectory: &[ImaginedStep],
        samples: u32,
    ) -> Answer<Vec<ScoreSample>> {
        let last = trajectory.last();
        let sample = match last {
            Some(step) if step.is_stop() => {
                let here = coverage(
                    &ctx.task,
                    &format!("{} {}", ctx.observation.title, ctx.observation.url),
                );
                ScoreSample {
                    verdict: Some(if here >= 0.99 {
                        Verdict::Success
                    } else {
                        Verdict::Failure
                    }),
                    on_track: Some(here >= 0.99),
                    reasoning: format!(
                        "[offline] stopping on a page that mentions {:.0}% of the task's words",
                        here * 100.0
                    ),
                    counts_zero: false,
                }
            }
            Some(_) => {
                let text: String = trajectory
                    .iter()
                    .map(|s| format!("{} {} ", s.text(), s.change))
                    .collect();
                let c = coverage(&ctx.task, &text);
                ScoreSample {
                    verdict: Some(if c >= 0.99 && text.contains("opens") {
                        Verdict::Success
                    } else {
                        Verdict::Failure
                    }),
                    on_track: Some(c > 0.0),
                    reasoning: format!(
                        "[offline] the imagined result mentions {:.0}% of the task's words",
                        c * 100.0
                    ),
                    counts_zero: false,
                }
            }
            None => ScoreSample {
                verdict: None,
                on_track: None,
                reasoning: "[offline] nothing to score".into(),
                counts_zero: false,
            },
        };
        Ok((vec![sample; samples.max(1) as usize], Vec::new()))
    }

    async fn value(
        &self,
        ctx: &StepContext,
        query: &crate::planner::roles::ValueQuery,
        samples: u32,
    ) -> Answer<Vec<ScoreSample>> {
        // The real page: how much of the task its title and url name. An
        // information task is done only by a stop that answers, whatever
        // the page shows.
        let here = coverage(
            &ctx.task,
            &format!("{} {}", ctx.observation.title, ctx.observation.url),
        );
        let answered = query
            .answer
            .as_deref()
            .is_some_and(|a| !a.trim().is_empty());
        let done = match query.task_type {
            Some(crate::planner::roles::TaskType::Info) => answered && here >= 0.99,
            _ => here >= 0.99,
        };
        let sample = ScoreSample {
            verdict: Some(if done {
                Verdict::Success
            } else {
                Verdict::Failure
            }),
            on_track: Some(here >= 0.5),
            reasoning: format!(
                "[offline] the page's title and url name {:.0}% of the task's words",
                here * 100.0
            ),
            counts_zero: false,
        };
        Ok((vec![sample; samples.max(1) as usize], Vec::new()))
    }
}

/// All four offline roles.
pub fn roles() -> Result<Roles, RoleError> {
    Ok(Roles {
        policy: Arc::new(OfflinePolicy),
        refiner: Arc::new(OfflineRefiner),
        world_model: Arc::new(OfflineWorldModel::new()?),
        reward: Arc::new(OfflineReward),
        judge: Arc::new(crate::judge::LexicalJudge),
        describe: RoleDescriptions {
            policy: "offline".into(),
            refiner: "offline".into(),
            world_model: "offline".into(),
            reward: "offline".into(),
            judge: "offline".into(),
        },
        som: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::ElementId;

    fn el(id: u32, role: &str, name: &str, href: Option<&str>) -> Element {
        Element {
            id: Some(ElementId(id)),
            role: role.into(),
            name: name.into(),
            href: href.map(str::to_string),
            ..Element::default()
        }
    }

    fn ctx(task: &str, elements: Vec<Element>, history: Vec<&str>) -> StepContext {
        StepContext {
            task: task.into(),
            observation: Arc::new(Observation {
                url: "http://127.0.0.1:1/".into(),
                title: "Home · Marketly".into(),
                elements,
                ..Observation::default()
            }),
            screenshot: None,
            history: history.into_iter().map(str::to_string).collect(),
            task_images: Arc::default(),
        }
    }

    #[test]
    fn words_drop_instructions_and_fold_plurals() {
        assert_eq!(words("Open the Shoes category"), vec!["shoe"]);
        assert!((coverage("find red shoes", "Red Shoe Sale") - 1.0).abs() < 1e-9);
        assert_eq!(coverage("open shoes", "Hats"), 0.0);
    }

    #[tokio::test]
    async fn the_matching_link_gets_most_samples() {
        let c = ctx(
            "Open the Shoes category",
            vec![
                el(
                    0,
                    "link",
                    "Electronics",
                    Some("http://127.0.0.1:1/category/electronics"),
                ),
                el(
                    1,
                    "link",
                    "Shoes",
                    Some("http://127.0.0.1:1/category/shoes"),
                ),
                el(2, "link", "Sign in", None),
            ],
            vec![],
        );
        let (ps, calls) = OfflinePolicy.propose(&c, 20).await.unwrap();
        assert!(calls.is_empty());
        assert_eq!(ps.len(), 20);
        assert!(ps.iter().all(|p| p.raw.starts_with("[offline]")));
        assert!(
            ps.iter()
                .all(|p| p.parsed == Ok(Action::Click { id: ElementId(1) }))
        );
    }

    #[tokio::test]
    async fn a_search_task_types_its_query() {
        let c = ctx(
            "Search for \"wool socks\"",
            vec![
                el(0, "searchbox", "Search products", None),
                el(1, "link", "Socks", None),
            ],
            vec![],
        );
        let (ps, _) = OfflinePolicy.propose(&c, 20).await.unwrap();
        let typed = Action::Type {
            id: ElementId(0),
            text: "wool socks".into(),
            enter: true,
        };
        let n = ps
            .iter()
            .filter(|p| p.parsed.as_ref() == Ok(&typed))
            .count();
        assert!(n > 10, "{n} of 20");
    }

    #[tokio::test]
    async fn it_stops_on_the_page_the_task_names() {
        let mut c = ctx(
            "Open the Shoes category",
            vec![el(0, "link", "Shoes", None)],
            vec!["click [1]"],
        );
        Arc::make_mut(&mut c.observation).title = "Shoes · Marketly".into();
        let (ps, _) = OfflinePolicy.propose(&c, 20).await.unwrap();
        assert!(
            ps.iter()
                .filter(|p| matches!(p.parsed, Ok(Action::Stop { .. })))
                .count()
                > 10
        );
    }

    #[tokio::test]
    async fn the_action_just_taken_is_not_proposed_again_but_its_id_on_a_new_page_is() {
        let elements = || vec![el(0, "link", "Shoes", None), el(1, "link", "Hats", None)];
        let shoes = Action::Click { id: ElementId(0) };
        let proposes = |c: StepContext| {
            let shoes = shoes.clone();
            async move {
                let (ps, _) = OfflinePolicy.propose(&c, 20).await.unwrap();
                ps.iter().any(|p| p.parsed == Ok(shoes.clone()))
            }
        };
        let same = ctx(
            "Open the Shoes category",
            elements(),
            vec!["click [0] where [0] is [link] [Shoes]"],
        );
        assert!(!proposes(same).await, "the same element was just clicked");
        let renumbered = ctx(
            "Open the Shoes category",
            elements(),
            vec!["click [0] where [0] is [link] [Electronics]"],
        );
        assert!(proposes(renumbered).await, "[0] was another element then");
    }

    #[test]
    fn samples_are_spread_by_score() {
        let a = Action::Click { id: ElementId(0) };
        let b = Action::Click { id: ElementId(1) };
        let out = spread(&[(a.clone(), 3.0), (b.clone(), 1.0)], 20);
        assert_eq!(out.iter().filter(|x| **x == a).count(), 15);
        assert_eq!(out.iter().filter(|x| **x == b).count(), 5);
    }

    #[test]
    fn html_text_is_extracted() {
        let html = "<html><head><title>Shoes &middot; Shop</title></head><body><h1 class=x>All <b>shoes</b></h1><h2>Trail</h2></body>";
        assert_eq!(tag_text(html, "title"), vec!["Shoes · Shop"]);
        assert_eq!(tag_text(html, "h1"), vec!["All shoes"]);
        assert_eq!(tag_text(html, "h2"), vec!["Trail"]);
    }

    #[tokio::test]
    async fn the_reward_prefers_predictions_that_mention_the_task() {
        let c = ctx("Open the Shoes category", vec![], vec![]);
        let step = |change: &str| ImaginedStep {
            action: Some(Action::Click { id: ElementId(1) }),
            said: None,
            change: change.into(),
        };
        let (good, _) = OfflineReward
            .score(
                &c,
                &[step("[offline] the browser opens x, titled \"Shoes\"")],
                3,
            )
            .await
            .unwrap();
        let (bad, _) = OfflineReward
            .score(
                &c,
                &[step("[offline] the browser opens y, titled \"Hats\"")],
                3,
            )
            .await
            .unwrap();
        assert_eq!(good.len(), 3);
        assert_eq!(good[0].value(), Some(1.0));
        assert_eq!(bad[0].value(), Some(0.0));
        assert!(good[0].reasoning.starts_with("[offline]"));
    }
}
