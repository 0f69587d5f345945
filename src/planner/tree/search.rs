//! One search from a real state: best-first over real pages, with lazy
//! valuation (a child waits in the frontier with its parent's value and is
//! executed and valued only when popped) and a budget of valued nodes.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::Arc;

use super::event::{Queued, Refused, TreeEvent};
use super::{ReplayError, Run, TreeError, place, same_page, shot_of};
use crate::domain::{Action, ActionEffects, Executed, Observation, ScoreSample, UnreadableRewards};
use crate::llm::Png;
use crate::planner::gate::{self, GateRules, GateVerdict};
use crate::planner::roles::{StepContext, ValueQuery};
use crate::planner::step::rank;

/// The priority the root's children enter the frontier with: the root is
/// not valued, so they start level, at the middle of the scale.
pub(super) const ROOT_PRIORITY: f64 = 0.5;

/// Proposal rounds at the root before a search gives up on unreadable
/// answers (deeper nodes get one: their branch just ends).
const ROOT_PROPOSALS: u32 = 3;

/// Why the search may not execute `action` on `obs`, if it may not: the
/// gate's refusals, and, since the search has no person to ask, whatever
/// the gate would ask one about (`auto` asks nothing, but still never opens
/// a local file or browser page, or leaves the allowed domains). `effects`
/// is what the action sets off on the live page, when the browser is on it.
pub(super) fn refusal(
    action: &Action,
    obs: &Observation,
    effects: Option<&ActionEffects>,
    policy: &GateRules,
) -> Option<String> {
    match gate::assess(action, obs, effects, &[], None, policy) {
        GateVerdict::Refuse { reason } => Some(reason),
        GateVerdict::Ask { reasons } => Some(format!(
            "{} autonomy would ask a person: {}",
            format!("{:?}", policy.autonomy).to_lowercase(),
            reasons.join("; ")
        )),
        GateVerdict::Execute => None,
    }
}

/// The mean of the samples, unreadable ones counting 0 (as the reference's
/// value function counts an answer it cannot parse).
pub(super) fn mean(samples: &mut [ScoreSample]) -> f64 {
    ScoreSample::apply(samples, UnreadableRewards::Zero);
    let values: Vec<f64> = samples.iter().filter_map(ScoreSample::value).collect();
    if values.is_empty() {
        0.0
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

struct Node {
    /// Unique over the run (what the events name).
    id: usize,
    parent: Option<usize>,
    /// From the search's root.
    actions: Vec<Action>,
    /// The same, as the history shows them (each with its target).
    described: Vec<String>,
    /// The page reached (a stop's is its parent's).
    observation: Option<Arc<Observation>>,
    value: Option<f64>,
    /// A replay through it diverged: nothing under it is tried.
    dropped: bool,
    /// The index of its first action among the root's children: ties in
    /// the frontier go to the earlier branch (then to the better-ranked
    /// sibling).
    branch: usize,
}

/// A frontier entry: the highest priority first; on a tie the earlier
/// branch, the better-ranked sibling, the earlier push.
#[derive(PartialEq)]
struct Open {
    priority: f64,
    branch: usize,
    rank: usize,
    seq: usize,
    index: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        self.priority
            .total_cmp(&other.priority)
            .then_with(|| other.branch.cmp(&self.branch))
            .then_with(|| other.rank.cmp(&self.rank))
            .then_with(|| other.seq.cmp(&self.seq))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Why the browser could not be put on a node's page.
enum Unreached {
    /// The replay reached another page (journaled as a divergence).
    Diverged,
    /// The site could not be reset.
    Reset(String),
}

/// How a search ended.
pub(super) enum SearchEnd {
    /// Nothing could be valued.
    Nothing,
    Best {
        node: usize,
        /// From the search's root; may end with a stop.
        actions: Vec<Action>,
        value: f64,
        /// The pages after each action but a last stop, when the browser is
        /// on the last of them (no replay needed to commit).
        pages: Option<Vec<Arc<Observation>>>,
    },
}

pub(super) struct Search<'r, 'a> {
    run: &'r mut Run<'a>,
    number: u32,
    nodes: Vec<Node>,
    /// The node whose page the browser shows (None: unknown).
    at: Option<usize>,
    frontier: BinaryHeap<Open>,
    pushed: usize,
}

impl<'r, 'a> Search<'r, 'a> {
    pub(super) fn new(run: &'r mut Run<'a>, number: u32, root: Arc<Observation>) -> Self {
        let id = run.next_node;
        run.next_node += 1;
        run.step = run.committed.actions.len() as u32 + 1;
        run.emit(TreeEvent::SearchBegan {
            search: number,
            root: id,
            committed: run.committed.actions.len(),
            url: root.url.clone(),
            title: root.title.clone(),
        });
        Search {
            run,
            number,
            nodes: vec![Node {
                id,
                parent: None,
                actions: Vec::new(),
                described: Vec::new(),
                observation: Some(root),
                value: None,
                dropped: false,
                branch: 0,
            }],
            at: Some(0),
            frontier: BinaryHeap::new(),
            pushed: 0,
        }
    }

    fn context(&self, observation: &Arc<Observation>, described: &[String]) -> StepContext {
        let mut history = self.run.committed.described.clone();
        history.extend(described.iter().cloned());
        StepContext {
            task: self.run.task.intent.clone(),
            observation: observation.clone(),
            screenshot: shot_of(observation),
            history,
            // The tree search is given no task images yet.
            task_images: Arc::default(),
        }
    }

    /// The screenshots of the pages before node `index`'s page, oldest
    /// first: the committed trajectory's, then its ancestors' in the search.
    fn earlier(&self, index: usize) -> Vec<Png> {
        let mut path = Vec::new();
        let mut at = self.nodes[index].parent;
        // A stop's page is its parent's: the pages before start above that.
        if self.nodes[index]
            .actions
            .last()
            .is_some_and(Action::is_stop)
        {
            at = at.and_then(|p| self.nodes[p].parent);
        }
        while let Some(i) = at {
            if i == 0 {
                break;
            }
            path.push(self.nodes[i].observation.as_deref().and_then(shot_of));
            at = self.nodes[i].parent;
        }
        path.reverse();
        let mut shots: Vec<Option<Png>> = self.run.committed.shots.clone();
        // The root's page (the last committed one) is before the node's,
        // except for the root's own stop, whose page it is.
        let own_root_stop = self.nodes[index].parent == Some(0)
            && self.nodes[index]
                .actions
                .last()
                .is_some_and(Action::is_stop);
        if own_root_stop {
            shots.pop();
        }
        shots.extend(path);
        let k = self.run.settings.earlier_screenshots;
        let flat: Vec<Png> = shots.into_iter().flatten().collect();
        flat[flat.len().saturating_sub(k)..].to_vec()
    }

    /// Runs the search to its budget, a success, or an empty frontier.
    pub(super) async fn run(mut self) -> Result<SearchEnd, TreeError> {
        for _ in 0..ROOT_PROPOSALS {
            if self.expand(0, ROOT_PRIORITY).await? > 0 {
                break;
            }
        }
        let mut valued = 0usize;
        let mut best: Option<usize> = None;
        while valued < self.run.settings.budget {
            let Some(open) = self.frontier.pop() else {
                break;
            };
            let index = open.index;
            if self.under_dropped(index) {
                continue;
            }
            let Some(value) = self.visit(index).await else {
                continue;
            };
            valued += 1;
            // The first of equal values stays best.
            if best.is_none_or(|b| value > self.nodes[b].value.unwrap_or(f64::MIN)) {
                best = Some(index);
            }
            if value >= 1.0 {
                break;
            }
            let node = &self.nodes[index];
            let deeper = node.actions.len() <= self.run.settings.max_depth
                && self.run.committed.actions.len() + node.actions.len()
                    < self.run.settings.max_steps
                && !node.actions.last().is_some_and(Action::is_stop);
            if deeper {
                self.expand(index, value).await?;
            }
        }
        let stats = &mut self.run.stats;
        stats.nodes_valued += valued as u32;
        stats.max_nodes_per_search = stats.max_nodes_per_search.max(valued as u32);
        let Some(best) = best else {
            return Ok(SearchEnd::Nothing);
        };
        let node = &self.nodes[best];
        let ends_with_stop = node.actions.last().is_some_and(Action::is_stop);
        let last_page = if ends_with_stop {
            node.parent
        } else {
            Some(best)
        };
        let pages = (self.at.is_some() && self.at == last_page)
            .then(|| self.path_pages(best))
            .flatten();
        Ok(SearchEnd::Best {
            node: node.id,
            actions: node.actions.clone(),
            value: node.value.unwrap_or(0.0),
            pages,
        })
    }

    /// The pages after each non-stop action on node `index`'s path.
    fn path_pages(&self, index: usize) -> Option<Vec<Arc<Observation>>> {
        let mut pages = Vec::new();
        let mut at = Some(index);
        while let Some(i) = at {
            if i == 0 {
                break;
            }
            let node = &self.nodes[i];
            if !node.actions.last().is_some_and(Action::is_stop) {
                pages.push(node.observation.clone()?);
            }
            at = node.parent;
        }
        pages.reverse();
        Some(pages)
    }

    fn under_dropped(&self, index: usize) -> bool {
        let mut at = Some(index);
        while let Some(i) = at {
            if self.nodes[i].dropped {
                return true;
            }
            at = self.nodes[i].parent;
        }
        false
    }

    /// Puts the browser on node `index`'s page: at once when it is there,
    /// otherwise by reset and replay. A replay that reaches another page
    /// than before drops the node's branch (never the root's: the search
    /// has nowhere else to go); a reset that fails says why.
    async fn go_to(&mut self, index: usize) -> Result<Arc<Observation>, Unreached> {
        if self.at == Some(index)
            && let Some(obs) = &self.nodes[index].observation
        {
            return Ok(obs.clone());
        }
        self.at = None;
        let prefix = self.nodes[index].actions.clone();
        let Some(expected) = self.nodes[index].observation.clone() else {
            return Err(Unreached::Diverged);
        };
        let id = self.nodes[index].id;
        let reached = match self.run.replay(self.number, id, &prefix).await {
            Ok(obs) => obs,
            Err(ReplayError::Reset(e)) => return Err(Unreached::Reset(e.to_string())),
            Err(e @ ReplayError::Action(_)) => {
                self.diverged(index, place(&expected), e.to_string());
                return Err(Unreached::Diverged);
            }
        };
        if !same_page(&expected, &reached) {
            self.diverged(index, place(&expected), place(&reached));
            return Err(Unreached::Diverged);
        }
        let obs = Arc::new(reached);
        self.nodes[index].observation = Some(obs.clone());
        self.at = Some(index);
        Ok(obs)
    }

    fn diverged(&mut self, index: usize, expected: String, reached: String) {
        self.run
            .diverged(self.number, self.nodes[index].id, expected, reached);
        if index != 0 {
            self.nodes[index].dropped = true;
        }
    }

    /// Executes node `index`'s action from its parent's page and values the
    /// page reached; its value, or None when it could not be reached.
    async fn visit(&mut self, index: usize) -> Option<f64> {
        let parent = self.nodes[index].parent?;
        let action = self.nodes[index].actions.last()?.clone();
        let page = if action.is_stop() {
            // A stop executes nothing: it is judged on its parent's page,
            // with its answer.
            self.nodes[parent].observation.clone()?
        } else {
            match self.go_to(parent).await {
                Ok(_) => {}
                Err(Unreached::Diverged) => return None,
                Err(Unreached::Reset(e)) => {
                    // Nothing is known about the branch: the node fails,
                    // its parent stays.
                    self.fail(index, parent, format!("the replay to its parent: {e}"));
                    return None;
                }
            }
            match self.run.site.act(&action).await {
                Ok(page) => {
                    let page = Arc::new(page);
                    self.at = Some(index);
                    page
                }
                Err(e) => {
                    self.at = None;
                    self.fail(index, parent, e.to_string());
                    return None;
                }
            }
        };
        self.nodes[index].observation = Some(page.clone());
        let ctx = self.context(&page, &self.nodes[index].described);
        let query = ValueQuery {
            task_type: self.run.task.task_type,
            answer: match &action {
                Action::Stop { answer } => Some(answer.clone()),
                _ => None,
            },
            earlier: self.earlier(index),
        };
        let samples_asked = self.run.settings.value_samples;
        let (mut samples, error) = match self
            .run
            .roles
            .reward
            .value(&ctx, &query, samples_asked)
            .await
        {
            Ok((samples, calls)) => {
                self.run.record_calls(calls);
                (samples, None)
            }
            Err(e) => {
                tracing::warn!("tree search: valuing a page failed: {e}");
                // Its requests were sent: they count in the usage.
                self.run.record_calls(e.call().cloned());
                (Vec::new(), Some(e.to_string()))
            }
        };
        // A failed call values the node 0, as the reference does.
        let value = mean(&mut samples);
        self.nodes[index].value = Some(value);
        let node = &self.nodes[index];
        self.run.emit(TreeEvent::Valued {
            search: self.number,
            node: node.id,
            parent: self.nodes[parent].id,
            actions: node.actions.iter().map(ToString::to_string).collect(),
            url: page.url.clone(),
            title: page.title.clone(),
            samples,
            value,
            error,
        });
        Some(value)
    }

    fn fail(&self, index: usize, parent: usize, error: String) {
        let node = &self.nodes[index];
        self.run.emit(TreeEvent::Failed {
            search: self.number,
            node: node.id,
            parent: self.nodes[parent].id,
            actions: node.actions.iter().map(ToString::to_string).collect(),
            error,
        });
    }

    /// Proposes from node `index`'s page and queues the top proposals with
    /// `priority`; how many readable proposals there were (refused ones too).
    async fn expand(&mut self, index: usize, priority: f64) -> Result<usize, TreeError> {
        let Some(obs) = self.nodes[index].observation.clone() else {
            return Ok(0);
        };
        let ctx = self.context(&obs, &self.nodes[index].described);
        let proposed = self
            .run
            .roles
            .policy
            .propose(&ctx, self.run.settings.proposals)
            .await;
        let proposals = match proposed {
            Ok((proposals, calls)) => {
                self.run.record_calls(calls);
                proposals
            }
            Err(e) => {
                self.run.record_calls(e.call().cloned());
                let message = e.to_string();
                self.run.emit(TreeEvent::Expanded {
                    search: self.number,
                    parent: self.nodes[index].id,
                    priority,
                    queued: Vec::new(),
                    refused: Vec::new(),
                    unreadable: 0,
                    error: Some(message.clone()),
                });
                if index == 0 {
                    // With nothing proposed at the root there is no search.
                    return Err(TreeError::Model {
                        role: "policy",
                        message,
                    });
                }
                return Ok(0);
            }
        };
        let (candidates, unreadable) = rank(&proposals, self.run.settings.branching);
        let readable = candidates.len();
        let mut queued = Vec::new();
        let mut refused = Vec::new();
        // What an action sets off is read on the live page, so only when the
        // browser shows this node's page (it does right after its visit).
        let live = self.at == Some(index);
        for (rank, candidate) in candidates.into_iter().enumerate() {
            let effects = if live {
                self.run.site.effects(&candidate.action).await
            } else {
                None
            };
            if let Some(reason) =
                refusal(&candidate.action, &obs, effects.as_ref(), &self.run.rules)
            {
                tracing::info!("tree search: skipping `{}`: {reason}", candidate.action);
                refused.push(Refused {
                    action: candidate.action.to_string(),
                    reason,
                });
                continue;
            }
            let parent = &self.nodes[index];
            let mut actions = parent.actions.clone();
            actions.push(candidate.action.clone());
            let mut described = parent.described.clone();
            described.push(Executed::on(&candidate.action, &obs).to_string());
            let branch = if index == 0 { rank } else { parent.branch };
            let child = self.nodes.len();
            let id = self.run.next_node;
            self.run.next_node += 1;
            self.nodes.push(Node {
                id,
                parent: Some(index),
                actions,
                described,
                observation: None,
                value: None,
                dropped: false,
                branch,
            });
            self.frontier.push(Open {
                priority,
                branch,
                rank,
                seq: self.pushed,
                index: child,
            });
            self.pushed += 1;
            queued.push(Queued {
                node: id,
                action: candidate.action.to_string(),
                count: candidate.count,
            });
        }
        self.run.emit(TreeEvent::Expanded {
            search: self.number,
            parent: self.nodes[index].id,
            priority,
            queued,
            refused,
            unreadable,
            error: None,
        });
        Ok(readable)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::gate::Autonomy;

    fn open(priority: f64, branch: usize, rank: usize, seq: usize) -> Open {
        Open {
            priority,
            branch,
            rank,
            seq,
            index: seq,
        }
    }

    #[test]
    fn the_frontier_pops_the_best_then_the_earlier_branch_then_the_better_rank() {
        let mut heap = BinaryHeap::new();
        for o in [
            open(0.5, 1, 0, 0),
            open(0.5, 0, 1, 1),
            open(1.0, 2, 0, 2),
            open(0.5, 0, 0, 3),
            open(0.0, 0, 0, 4),
        ] {
            heap.push(o);
        }
        let order: Vec<usize> = std::iter::from_fn(|| heap.pop().map(|o| o.seq)).collect();
        assert_eq!(order, vec![2, 3, 1, 0, 4]);
    }

    #[test]
    fn proposals_the_gate_refuses_under_auto_are_not_executed() {
        let obs = Observation {
            url: "http://127.0.0.1:8080/".into(),
            ..Observation::default()
        };
        let policy = GateRules::for_start(Autonomy::Auto, &obs.url, &[]);
        let goto = |url: &str| Action::Goto { url: url.into() };
        for url in [
            "file:///etc/passwd",
            "chrome://settings",
            "javascript:alert(1)",
            "https://elsewhere.example/",
        ] {
            assert!(refusal(&goto(url), &obs, None, &policy).is_some(), "{url}");
        }
        assert_eq!(
            refusal(&goto("http://127.0.0.1:8080/cart"), &obs, None, &policy),
            None
        );
        assert_eq!(refusal(&Action::GoBack, &obs, None, &policy), None);
    }

    #[test]
    fn a_value_is_the_mean_with_unreadable_samples_counting_zero() {
        let s = |verdict, on_track| ScoreSample {
            verdict,
            on_track,
            reasoning: String::new(),
            counts_zero: false,
        };
        use crate::domain::Verdict::*;
        let mut samples = [
            s(Some(Success), None),
            s(Some(Failure), Some(true)),
            s(None, None),
        ];
        assert_eq!(mean(&mut samples), 0.5);
        assert!(samples[2].counts_zero, "the sample says how it counted");
        assert_eq!(mean(&mut []), 0.0, "a failed call values the node 0");
    }
}
