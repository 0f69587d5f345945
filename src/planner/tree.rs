//! The tree-search baseline (DESIGN §1, after Koh et al.): best-first search
//! over *real* states. Each node is the page reached by a prefix of actions
//! from the start; its value is the reward model's judgement of that real
//! page. The most valuable open node is expanded next: its top proposals are
//! each really executed and valued. Going back to another branch means
//! resetting the site and replaying that node's prefix, which is why it runs
//! only on sites that can be reset (the sandbox). The search ends when a page
//! is judged a success, or the budget of valued pages is spent; the browser
//! is then left on the best page found.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::Arc;

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use super::gate::{self, Autonomy, GatePolicy, GateVerdict};
use super::roles::{CallRecord, Roles, StepContext};
use super::step::rank;
use crate::domain::{Action, Executed, Observation, ScoreSample};
use crate::llm::Png;

/// A site the search can put back to its start: the sandbox, reset through
/// `POST /__reset`, in a browser.
#[async_trait]
pub trait Resettable: Send + Sync {
    /// Back to the seed state and the start page; its observation.
    async fn reset(&self) -> Result<Observation, TreeError>;
    /// Executes `action` on the page of the latest observation; the next one.
    async fn act(&self, action: &Action) -> Result<Observation, TreeError>;
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum TreeError {
    #[error("the site could not be reset: {0}")]
    Reset(String),
    #[error("the browser: {0}")]
    Browser(String),
    #[error("the {role} model: {message}")]
    Model { role: &'static str, message: String },
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TreeSettings {
    /// Children per expanded node: the most frequent distinct proposals.
    pub branching: usize,
    /// Actions from the start a node may be at.
    pub max_depth: usize,
    /// Pages valued in all (the root included): the search's cost bound.
    pub budget: usize,
    /// Proposal samples per expansion.
    pub proposals: u32,
    /// Reward samples per valued page.
    pub value_samples: u32,
}

impl Default for TreeSettings {
    /// Koh et al.'s shape: branching 5, depth 5, here a budget of 20 pages.
    fn default() -> Self {
        TreeSettings {
            branching: 5,
            max_depth: 5,
            budget: 20,
            proposals: 20,
            value_samples: 5,
        }
    }
}

/// One node of the search, as reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TreeNode {
    /// The actions from the start page, in canonical text.
    pub actions: Vec<String>,
    pub url: String,
    /// The mean of the readable value samples (None: none was readable, or
    /// the action failed).
    pub value: Option<f64>,
    /// Why the node has no page (its action failed, or its replay diverged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TreeOutcome {
    /// The best node's actions: what the browser has executed at the end.
    pub best: Vec<String>,
    pub best_value: Option<f64>,
    /// A page was judged a success (value 1.0).
    pub solved: bool,
    /// The stop answer on the best path, if it ends with one.
    pub answer: Option<String>,
    /// Every node in the order it was valued.
    pub nodes: Vec<TreeNode>,
    pub resets: usize,
    /// Actions executed in the browser, replays included.
    pub actions_executed: usize,
    /// Proposals never executed because the gate refuses them even under
    /// `auto` (a local file, a browser page, a site other than the sandbox's).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skipped: Vec<TreeSkip>,
    #[serde(skip)]
    pub calls: Vec<CallRecord>,
}

/// A proposal the search did not execute, and the gate's reason.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TreeSkip {
    /// The node's actions with the refused one last, in canonical text.
    pub actions: Vec<String>,
    pub reason: String,
}

/// Why the gate refuses `action` on `obs` outright, if it does: the search
/// executes with no person to ask, so it acts as `auto` would, which still
/// never opens a local file or browser page, or leaves the allowed domains.
fn refusal(action: &Action, obs: &Observation, policy: &GatePolicy) -> Option<String> {
    match gate::assess(action, obs, None, &[], None, policy) {
        GateVerdict::Refuse { reason } => Some(reason),
        _ => None,
    }
}

struct Node {
    actions: Vec<Action>,
    /// The same actions as the history shows them, each with its target on
    /// the page it ran on (the value function sees this form).
    described: Vec<String>,
    observation: Option<Arc<Observation>>,
    value: Option<f64>,
    depth: usize,
}

/// A frontier entry: the best value first, the earlier node on a tie.
#[derive(PartialEq)]
struct Open {
    value: f64,
    index: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        self.value
            .total_cmp(&other.value)
            .then_with(|| other.index.cmp(&self.index))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

fn mean(samples: &[ScoreSample]) -> Option<f64> {
    let values: Vec<f64> = samples.iter().filter_map(ScoreSample::value).collect();
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

fn history(actions: &[Action]) -> Vec<String> {
    actions.iter().map(ToString::to_string).collect()
}

struct Search<'a> {
    site: &'a dyn Resettable,
    roles: &'a Roles,
    task: &'a str,
    settings: TreeSettings,
    nodes: Vec<Node>,
    /// The node whose page the browser shows (None: unknown, after a failure).
    at: Option<usize>,
    outcome: TreeOutcome,
    /// `auto` on the sandbox's own host (the start page's).
    policy: GatePolicy,
}

impl Search<'_> {
    fn context(&self, observation: &Arc<Observation>, described: &[String]) -> StepContext {
        StepContext {
            task: self.task.to_string(),
            observation: observation.clone(),
            screenshot: observation
                .screenshot
                .as_ref()
                .map(|s| Png(Arc::new(s.png.clone()))),
            history: described.to_vec(),
        }
    }

    async fn value(&mut self, observation: &Arc<Observation>, described: &[String]) -> Option<f64> {
        let ctx = self.context(observation, described);
        match self
            .roles
            .reward
            .value(&ctx, self.settings.value_samples)
            .await
        {
            Ok((samples, calls)) => {
                self.outcome.calls.extend(calls);
                mean(&samples)
            }
            Err(e) => {
                tracing::warn!("tree search: valuing a page failed: {e}");
                // Its requests were sent: they count in the usage.
                self.outcome.calls.extend(e.call().cloned());
                None
            }
        }
    }

    /// Puts the browser on node `index`'s page: reset, then its prefix.
    async fn go_to(&mut self, index: usize) -> Result<Arc<Observation>, String> {
        if self.at == Some(index)
            && let Some(obs) = &self.nodes[index].observation
        {
            return Ok(obs.clone());
        }
        self.at = None;
        let mut obs = self.site.reset().await.map_err(|e| e.to_string())?;
        self.outcome.resets += 1;
        let actions = self.nodes[index].actions.clone();
        for action in &actions {
            obs = self.site.act(action).await.map_err(|e| e.to_string())?;
            self.outcome.actions_executed += 1;
        }
        // The sandbox is deterministic, so a replay lands on the same page;
        // if it does not, the branch cannot be trusted.
        if let Some(seen) = &self.nodes[index].observation
            && seen.url != obs.url
        {
            return Err(format!(
                "replaying the prefix reached {} instead of {}",
                obs.url, seen.url
            ));
        }
        let obs = Arc::new(obs);
        self.nodes[index].observation = Some(obs.clone());
        self.at = Some(index);
        Ok(obs)
    }

    fn report(&mut self, index: usize, error: Option<String>) {
        let node = &self.nodes[index];
        self.outcome.nodes.push(TreeNode {
            actions: history(&node.actions),
            url: node
                .observation
                .as_ref()
                .map(|o| o.url.clone())
                .unwrap_or_default(),
            value: node.value,
            error,
        });
    }

    fn best(&self) -> usize {
        let mut best = 0;
        for (i, n) in self.nodes.iter().enumerate() {
            let v = n.value.unwrap_or(f64::MIN);
            if v > self.nodes[best].value.unwrap_or(f64::MIN) {
                best = i;
            }
        }
        best
    }

    /// Expands node `index`: proposes from its page, then executes and
    /// values each child. Returns true when a child is a success.
    async fn expand(
        &mut self,
        index: usize,
        open: &mut BinaryHeap<Open>,
    ) -> Result<bool, TreeError> {
        let obs = match self.go_to(index).await {
            Ok(obs) => obs,
            Err(e) => {
                tracing::warn!("tree search: cannot return to a node: {e}");
                return Ok(false);
            }
        };
        let prefix = self.nodes[index].actions.clone();
        let described_prefix = self.nodes[index].described.clone();
        let ctx = self.context(&obs, &described_prefix);
        let (proposals, calls) = self
            .roles
            .policy
            .propose(&ctx, self.settings.proposals)
            .await
            .map_err(|e| TreeError::Model {
                role: "policy",
                message: e.to_string(),
            })?;
        self.outcome.calls.extend(calls);
        let (candidates, _) = rank(&proposals, self.settings.branching);
        for candidate in candidates {
            if self.nodes.len() >= self.settings.budget {
                break;
            }
            let mut actions = prefix.clone();
            actions.push(candidate.action.clone());
            if let Some(reason) = refusal(&candidate.action, &obs, &self.policy) {
                tracing::info!("tree search: skipping `{}`: {reason}", candidate.action);
                self.outcome.skipped.push(TreeSkip {
                    actions: history(&actions),
                    reason,
                });
                continue;
            }
            let mut described = described_prefix.clone();
            described.push(Executed::on(&candidate.action, &obs).to_string());
            let child = self.nodes.len();
            self.nodes.push(Node {
                actions: actions.clone(),
                described: described.clone(),
                observation: None,
                value: None,
                depth: self.nodes[index].depth + 1,
            });
            if candidate.action.is_stop() {
                // A stop ends the branch where it is: the page is judged
                // with the answer in the history, and not expanded.
                self.nodes[child].observation = Some(obs.clone());
                let v = self.value(&obs, &described).await;
                self.nodes[child].value = v;
                self.report(child, None);
                if v.is_some_and(|v| v >= 1.0) {
                    return Ok(true);
                }
                continue;
            }
            let page = match self.go_to(index).await {
                Ok(_) => self.site.act(&candidate.action).await,
                Err(e) => Err(TreeError::Browser(e)),
            };
            let page = match page {
                Ok(page) => Arc::new(page),
                Err(e) => {
                    self.at = None;
                    self.report(child, Some(e.to_string()));
                    continue;
                }
            };
            self.outcome.actions_executed += 1;
            self.nodes[child].observation = Some(page.clone());
            self.at = Some(child);
            let v = self.value(&page, &described).await;
            self.nodes[child].value = v;
            self.report(child, None);
            if v.is_some_and(|v| v >= 1.0) {
                return Ok(true);
            }
            if let Some(value) = v {
                open.push(Open {
                    value,
                    index: child,
                });
            }
        }
        Ok(false)
    }
}

/// Runs the search from the site's start page. The browser ends on the best
/// page found (its prefix replayed if the search was elsewhere).
pub async fn tree_search(
    site: &dyn Resettable,
    roles: &Roles,
    task: &str,
    settings: TreeSettings,
) -> Result<TreeOutcome, TreeError> {
    let settings = TreeSettings {
        branching: settings.branching.max(1),
        budget: settings.budget.max(1),
        ..settings
    };
    let mut search = Search {
        site,
        roles,
        task,
        settings,
        nodes: Vec::new(),
        at: None,
        outcome: TreeOutcome::default(),
        policy: GatePolicy::for_start(Autonomy::Auto, "about:blank", &[]),
    };
    let root = Arc::new(site.reset().await?);
    search.policy = GatePolicy::for_start(Autonomy::Auto, &root.url, &[]);
    search.outcome.resets += 1;
    search.nodes.push(Node {
        actions: Vec::new(),
        described: Vec::new(),
        observation: Some(root.clone()),
        value: None,
        depth: 0,
    });
    search.at = Some(0);
    let v = search.value(&root, &[]).await;
    search.nodes[0].value = v;
    search.report(0, None);
    let mut open = BinaryHeap::new();
    let mut solved = v.is_some_and(|v| v >= 1.0);
    open.push(Open {
        value: v.unwrap_or(0.0),
        index: 0,
    });
    while !solved && search.nodes.len() < search.settings.budget {
        let Some(next) = open.pop() else { break };
        if search.nodes[next.index].depth >= search.settings.max_depth {
            continue;
        }
        solved = search.expand(next.index, &mut open).await?;
    }
    let best = search.best();
    let node = &search.nodes[best];
    let ends_with_stop = node.actions.last().is_some_and(Action::is_stop);
    // Leave the browser on the best page (a stop executes nothing).
    let target = if ends_with_stop {
        search
            .nodes
            .iter()
            .position(|n| {
                n.actions.len() + 1 == node.actions.len() && node.actions.starts_with(&n.actions)
            })
            .unwrap_or(0)
    } else {
        best
    };
    if let Err(e) = search.go_to(target).await {
        return Err(TreeError::Browser(format!(
            "returning to the best page: {e}"
        )));
    }
    let node = &search.nodes[best];
    let answer = match node.actions.last() {
        Some(Action::Stop { answer }) => Some(answer.clone()),
        _ => None,
    };
    let mut outcome = search.outcome;
    outcome.best = history(&node.actions);
    outcome.best_value = node.value;
    outcome.solved = solved;
    outcome.answer = answer;
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frontier_pops_the_best_value_then_the_earlier_node() {
        let mut heap = BinaryHeap::new();
        for (value, index) in [(0.5, 3), (0.9, 5), (0.9, 2), (0.1, 1)] {
            heap.push(Open { value, index });
        }
        let order: Vec<usize> = std::iter::from_fn(|| heap.pop().map(|o| o.index)).collect();
        assert_eq!(order, vec![2, 5, 3, 1]);
    }

    #[test]
    fn proposals_the_gate_refuses_under_auto_are_not_executed() {
        let obs = Observation {
            url: "http://127.0.0.1:8080/".into(),
            ..Observation::default()
        };
        let policy = GatePolicy::for_start(Autonomy::Auto, &obs.url, &[]);
        let goto = |url: &str| Action::Goto { url: url.into() };
        for url in [
            "file:///etc/passwd",
            "chrome://settings",
            "javascript:alert(1)",
            "https://elsewhere.example/",
        ] {
            assert!(refusal(&goto(url), &obs, &policy).is_some(), "{url}");
        }
        assert_eq!(
            refusal(&goto("http://127.0.0.1:8080/cart"), &obs, &policy),
            None
        );
        assert_eq!(refusal(&Action::GoBack, &obs, &policy), None);
    }

    #[test]
    fn a_value_is_the_mean_of_readable_samples() {
        let s = |verdict, on_track| ScoreSample {
            verdict,
            on_track,
            reasoning: String::new(),
            counts_zero: false,
        };
        use crate::domain::Verdict::*;
        let samples = [
            s(Some(Success), None),
            s(Some(Failure), Some(true)),
            s(None, None),
        ];
        assert_eq!(mean(&samples), Some(0.75));
        assert_eq!(mean(&[s(None, None)]), None);
    }
}
