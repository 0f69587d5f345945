//! The tree-search baseline, as Koh et al. ran it: at each real state a
//! best-first search over real pages, then the best action sequence found
//! is executed for real and the next search starts from where it led, until
//! the agent stops, a page is judged a success, or the step limit is hit.
//!
//! A search pops the most promising open node, executes its action on the
//! real site, values the page reached and proposes from there; the children
//! wait in the frontier with their parent's value and are valued only when
//! popped (lazy valuation), so a search costs at most its budget of value
//! calls. Going to another branch means resetting the site and replaying the
//! committed actions and the branch's prefix, which is why it runs only on
//! sites that can be reset (the sandbox, or a site with a reset command).

pub mod event;
pub mod record;
mod search;

use std::sync::Arc;

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use super::event::{Emitter, PlanEvent};
use super::gate::{Autonomy, GateRules};
use super::roles::{CallRecord, Roles, TaskType};
use crate::domain::{Action, ActionEffects, Executed, Observation};
use crate::llm::Png;
pub use event::{TaskTypeSource, TreeEvent};
use search::{Search, SearchEnd};

/// A site the search can put back to its start, in a browser.
#[async_trait]
pub trait Resettable: Send + Sync {
    /// Back to the seed state and the start page; its observation.
    async fn reset(&self) -> Result<Observation, TreeError>;
    /// Executes `action` on the page of the latest observation; the next one.
    async fn act(&self, action: &Action) -> Result<Observation, TreeError>;
    /// What `action` sets off on the page of the latest observation, for
    /// the gate (None: the site cannot tell).
    async fn effects(&self, action: &Action) -> Option<ActionEffects> {
        let _ = action;
        None
    }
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
    /// How far below its first action a searched sequence may go: depth d
    /// allows sequences of d + 1 actions (the reference's convention, where
    /// depth 4 is a five-step lookahead).
    pub max_depth: usize,
    /// Nodes valued per search (the root is never valued).
    pub budget: usize,
    /// Proposal samples per expansion.
    pub proposals: u32,
    /// Value samples per valued node.
    pub value_samples: u32,
    /// Pages before the current one whose screenshots the value model sees.
    pub earlier_screenshots: usize,
    /// Actions the run may commit in all.
    pub max_steps: usize,
}

impl Default for TreeSettings {
    /// Koh et al.'s: branching 5 of 20 proposals, depth 4, 20 valued nodes
    /// per search, 20 value samples with the last few screenshots.
    fn default() -> Self {
        TreeSettings {
            branching: 5,
            max_depth: 4,
            budget: 20,
            proposals: 20,
            value_samples: 20,
            earlier_screenshots: 4,
            max_steps: 15,
        }
    }
}

/// How a tree-search run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TreeStatus {
    /// The committed sequence ended with `stop`.
    Stopped,
    /// A committed page was judged a success (value 1.0).
    Solved,
    MaxSteps,
    /// A search found nothing to value (no readable proposal).
    NoProgress,
    Error,
}

impl TreeStatus {
    pub fn name(self) -> &'static str {
        match self {
            TreeStatus::Stopped => "stopped",
            TreeStatus::Solved => "solved",
            TreeStatus::MaxSteps => "max_steps",
            TreeStatus::NoProgress => "no_progress",
            TreeStatus::Error => "error",
        }
    }
}

/// What the searches cost, as the bench report shows it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SearchStats {
    pub searches: u32,
    pub nodes_valued: u32,
    pub max_nodes_per_search: u32,
    pub budget: u32,
    /// Resets followed by a replay of actions, commits included.
    pub replays: u32,
    /// Replays that did not reach the page they reached before.
    pub diverged: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TreeOutcome {
    pub status: TreeStatus,
    /// Actions executed for real on the committed path (a stop not counted).
    pub steps: u32,
    /// The committed actions in order, in canonical text (a last stop included).
    pub committed: Vec<String>,
    pub answer: Option<String>,
    pub stats: SearchStats,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Every model call, in order.
    #[serde(skip)]
    pub calls: Vec<CallRecord>,
}

/// The task as the search sees it.
#[derive(Debug, Clone)]
pub struct TreeTask {
    pub intent: String,
    pub task_type: Option<TaskType>,
    pub task_type_from: TaskTypeSource,
    /// Further domains navigation may reach (the start page's always can).
    pub allowed_domains: Vec<String>,
    /// What the search may execute with no one to ask: under `guarded` or
    /// `manual`, what the gate would ask a person about is skipped.
    pub autonomy: Autonomy,
}

/// The real trajectory so far: what every search starts from, and what a
/// replay executes before a node's own prefix.
#[derive(Debug, Default)]
struct Committed {
    actions: Vec<Action>,
    /// As the history shows them, each with its target on its page.
    described: Vec<String>,
    /// The start page's screenshot and each committed page's after it.
    shots: Vec<Option<Png>>,
    /// The URL the real trajectory is on now.
    url: String,
}

pub(crate) fn shot_of(obs: &Observation) -> Option<Png> {
    obs.screenshot
        .as_ref()
        .map(|s| Png(Arc::new(s.png.clone())))
}

/// Everything one run shares between its searches.
struct Run<'a> {
    site: &'a dyn Resettable,
    roles: &'a Roles,
    task: &'a TreeTask,
    settings: TreeSettings,
    events: Emitter,
    rules: GateRules,
    committed: Committed,
    stats: SearchStats,
    calls: Vec<CallRecord>,
    /// The next node id (ids are unique over the run).
    next_node: usize,
    /// The real trajectory's step the current search chooses (committed
    /// actions + 1 when it began): what every event is stamped with until
    /// the next search, its commit and the commit's replays included.
    step: u32,
}

impl Run<'_> {
    /// Tree events are stamped with the real trajectory's step: the one
    /// the current search chooses.
    fn emit(&self, event: TreeEvent) {
        self.stamped().emit(PlanEvent::Tree { event });
    }

    fn stamped(&self) -> Emitter {
        self.events.at(self.step)
    }

    fn record_calls(&mut self, calls: impl IntoIterator<Item = CallRecord>) {
        for call in calls {
            self.stamped().emit(PlanEvent::Call { call: call.clone() });
            self.calls.push(call);
        }
    }

    /// Resets the site and replays the committed actions, then `prefix`,
    /// to put the browser back on node `node`'s page in search `search`:
    /// the page reached, journaled as a replay. A reset that fails is no
    /// replay; an action that fails on the way is one that diverged.
    async fn replay(
        &mut self,
        search: u32,
        node: usize,
        prefix: &[Action],
    ) -> Result<Observation, ReplayError> {
        let mut obs = self.site.reset().await.map_err(ReplayError::Reset)?;
        let actions: Vec<Action> = self
            .committed
            .actions
            .iter()
            .chain(prefix)
            .cloned()
            .collect();
        // The reset worked: this is a replay, even if an action fails on
        // the way (the page it stopped on is the one it reached).
        let mut failed = None;
        for action in &actions {
            match self.site.act(action).await {
                Ok(page) => obs = page,
                Err(e) => {
                    failed = Some(format!("`{action}` failed: {e}"));
                    break;
                }
            }
        }
        self.stats.replays += 1;
        self.emit(TreeEvent::Replayed {
            search,
            node,
            actions: actions.len(),
            url: obs.url.clone(),
        });
        if let Some(e) = failed {
            return Err(ReplayError::Action(e));
        }
        Ok(obs)
    }

    /// Counts and journals a replay that reached another page than before.
    fn diverged(&mut self, search: u32, node: usize, expected: String, reached: String) {
        tracing::warn!("tree search: a replay diverged: expected {expected}, reached {reached}");
        self.stats.diverged += 1;
        self.emit(TreeEvent::Diverged {
            search,
            node,
            expected,
            reached,
        });
    }
}

/// Why a replay did not reach a page.
#[derive(Debug)]
enum ReplayError {
    /// The site could not be reset (or its start page opened): nothing
    /// about the branch is known.
    Reset(TreeError),
    /// An action that worked before failed this time: the replay diverged.
    Action(String),
}

impl std::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplayError::Reset(e) => write!(f, "{e}"),
            ReplayError::Action(e) => write!(f, "the replay failed: {e}"),
        }
    }
}

/// Whether a replay reached the page it reached before: the site is reset to
/// the same seed each time, so the same URL and title are expected (a page
/// that kept its URL but shows something else is not the same page).
pub(crate) fn same_page(expected: &Observation, reached: &Observation) -> bool {
    expected.url == reached.url && expected.title == reached.title
}

/// A page as a divergence names it: its URL, and its title when it has one.
pub(crate) fn place(obs: &Observation) -> String {
    if obs.title.is_empty() {
        obs.url.clone()
    } else {
        format!("{} ({:?})", obs.url, obs.title)
    }
}

/// Runs the task by search, commit, search again, from the site's start
/// page. `events` gets every search event (and the model calls) as they
/// happen; the outcome sums them up.
pub async fn tree_run(
    site: &dyn Resettable,
    roles: &Roles,
    task: &TreeTask,
    settings: TreeSettings,
    events: Emitter,
) -> TreeOutcome {
    let settings = TreeSettings {
        branching: settings.branching.max(1),
        budget: settings.budget.max(1),
        max_steps: settings.max_steps.max(1),
        ..settings
    };
    let mut run = Run {
        site,
        roles,
        task,
        settings,
        events,
        rules: GateRules::for_start(task.autonomy, "about:blank", &[]),
        committed: Committed::default(),
        stats: SearchStats {
            budget: settings.budget as u32,
            ..SearchStats::default()
        },
        calls: Vec::new(),
        next_node: 0,
        step: 1,
    };
    run.emit(TreeEvent::Started {
        settings,
        task_type: task.task_type,
        task_type_from: task.task_type_from,
    });
    let (status, answer, error) = episode(&mut run).await;
    let mut committed: Vec<String> = run
        .committed
        .actions
        .iter()
        .map(ToString::to_string)
        .collect();
    if let Some(answer) = &answer {
        committed.push(
            Action::Stop {
                answer: answer.clone(),
            }
            .to_string(),
        );
    }
    let outcome = TreeOutcome {
        status,
        steps: run.committed.actions.len() as u32,
        committed,
        answer,
        stats: run.stats,
        error,
        calls: std::mem::take(&mut run.calls),
    };
    run.emit(TreeEvent::Ended {
        status,
        steps: outcome.steps,
        answer: outcome.answer.clone(),
        stats: outcome.stats,
        error: outcome.error.clone(),
    });
    outcome
}

/// The searches and commits until a rule ends the run: (status, answer, error).
async fn episode(run: &mut Run<'_>) -> (TreeStatus, Option<String>, Option<String>) {
    let mut here = match run.site.reset().await {
        Ok(obs) => Arc::new(obs),
        Err(e) => return (TreeStatus::Error, None, Some(e.to_string())),
    };
    // The task's autonomy on the start page's host.
    run.rules = GateRules::for_start(run.task.autonomy, &here.url, &run.task.allowed_domains);
    run.committed.shots.push(shot_of(&here));
    run.committed.url = here.url.clone();
    loop {
        if run.committed.actions.len() >= run.settings.max_steps {
            return (TreeStatus::MaxSteps, None, None);
        }
        run.stats.searches += 1;
        let search_no = run.stats.searches;
        // The id the search gives its root.
        let root = run.next_node;
        let end = match Search::new(run, search_no, here.clone()).run().await {
            Ok(end) => end,
            Err(e) => return (TreeStatus::Error, None, Some(e.to_string())),
        };
        let SearchEnd::Best {
            node,
            actions,
            value,
            pages,
        } = end
        else {
            return (TreeStatus::NoProgress, None, None);
        };
        // Never past the step limit: the tail of a long sequence waits.
        let room = run.settings.max_steps - run.committed.actions.len();
        let (answer, moves): (Option<String>, Vec<Action>) = match actions.split_last() {
            Some((Action::Stop { answer }, before)) if before.len() <= room => {
                (Some(answer.clone()), before.to_vec())
            }
            _ => (None, actions.iter().take(room).cloned().collect()),
        };
        let truncated = moves.len() < actions.len() && answer.is_none();
        let target = Target {
            search: search_no,
            root,
        };
        match commit(run, target, &here, &moves, pages.filter(|_| !truncated)).await {
            Ok(page) => here = page,
            Err(e) => return (TreeStatus::Error, None, Some(e)),
        }
        let mut shown: Vec<String> = moves.iter().map(ToString::to_string).collect();
        if let Some(a) = &answer {
            shown.push(Action::Stop { answer: a.clone() }.to_string());
        }
        // Still this search's step, not the one its actions lead to.
        run.emit(TreeEvent::Committed {
            search: search_no,
            node,
            actions: shown,
            value,
            url: here.url.clone(),
        });
        if answer.is_some() {
            return (TreeStatus::Stopped, answer, None);
        }
        if value >= 1.0 && !truncated {
            return (TreeStatus::Solved, None, None);
        }
        if moves.is_empty() {
            // Nothing left to execute within the limit.
            return (TreeStatus::MaxSteps, None, None);
        }
    }
}

/// Executes `moves` for real from the search's root page `root`: the site
/// is reset and the committed actions replayed first, unless the browser is
/// already on the page those moves lead to (`seen` holds the search's pages
/// after each of them; the site is deterministic, so the search's own
/// execution was the real one). Returns the page reached.
/// The search a commit ends, and its root's node id (what the commit's
/// replay is journaled under).
#[derive(Clone, Copy)]
struct Target {
    search: u32,
    root: usize,
}

async fn commit(
    run: &mut Run<'_>,
    target: Target,
    root: &Arc<Observation>,
    moves: &[Action],
    seen: Option<Vec<Arc<Observation>>>,
) -> Result<Arc<Observation>, String> {
    let pages = match seen {
        Some(pages) if pages.len() == moves.len() => pages,
        _ => {
            let (expected, reached) = match run.replay(target.search, target.root, &[]).await {
                Ok(obs) if same_page(root, &obs) => (None, None),
                Ok(obs) => (Some(place(root)), Some(place(&obs))),
                Err(ReplayError::Action(e)) => (Some(place(root)), Some(e)),
                Err(e @ ReplayError::Reset(_)) => return Err(e.to_string()),
            };
            if let (Some(expected), Some(reached)) = (expected, reached) {
                run.diverged(
                    target.search,
                    target.root,
                    expected.clone(),
                    reached.clone(),
                );
                return Err(format!(
                    "replaying the committed actions reached {reached} instead of {expected}"
                ));
            }
            let mut pages = Vec::new();
            for action in moves {
                let page = run.site.act(action).await.map_err(|e| e.to_string())?;
                pages.push(Arc::new(page));
            }
            pages
        }
    };
    let mut before = root.clone();
    for (action, after) in moves.iter().zip(&pages) {
        run.committed.actions.push(action.clone());
        run.committed
            .described
            .push(Executed::on(action, &before).to_string());
        run.committed.shots.push(shot_of(after));
        before = after.clone();
    }
    run.committed.url = before.url.clone();
    Ok(before)
}

impl TreeOutcome {
    /// The run's summary as every planner's session ends with it: a stop
    /// or a success is the agent finishing, the other endings are failures.
    pub fn summary(&self) -> super::report::RunSummary {
        use super::report::{LlmTotals, RunStatus, RunSummary};
        let status = match self.status {
            TreeStatus::Stopped | TreeStatus::Solved => RunStatus::Stopped,
            TreeStatus::MaxSteps => RunStatus::MaxSteps,
            TreeStatus::NoProgress => RunStatus::NoProgress,
            TreeStatus::Error => RunStatus::Error,
        };
        let mut llm = LlmTotals::default();
        llm.add_calls(&self.calls);
        let mut llm_by_role = std::collections::BTreeMap::<String, LlmTotals>::new();
        for call in &self.calls {
            llm_by_role
                .entry(call.role.clone())
                .or_default()
                .add_calls(std::slice::from_ref(call));
        }
        RunSummary {
            status,
            steps: self.steps,
            answer: self.answer.clone(),
            session: None,
            llm,
            llm_by_role,
            blind_steps: 0,
            error: self.error.clone(),
        }
    }
}
