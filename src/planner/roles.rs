//! The four roles of the method as traits. The step orchestrator
//! knows only these; they are backed by language models or by the offline
//! lexical implementations.

use std::sync::Arc;

use async_trait::async_trait;

use crate::domain::{Action, ImaginedStep, Observation, ParseError, ScoreSample};
use crate::llm::{LlmError, Png};

/// What every role sees of the current step.
#[derive(Debug, Clone)]
pub struct StepContext {
    pub task: String,
    pub observation: Arc<Observation>,
    /// The screenshot of `observation`, shared by every request of the step.
    pub screenshot: Option<Png>,
    /// Actions executed so far, oldest first, each in its described form
    /// (`click [12] where [12] is [link] [Electronics]`): an id alone would
    /// name whatever element has it on the current page.
    pub history: Vec<String>,
    /// Images the task itself comes with (VisualWebArena's `image`), shown
    /// after the objective to the roles that see it; shared by every request
    /// of the run, so cloned by reference.
    pub task_images: Arc<[Png]>,
}

/// One proposal sample: an action, or the reason it could not be read.
#[derive(Debug, Clone)]
pub struct Proposal {
    pub parsed: Result<Action, ParseError>,
    /// The model's whole answer, for the detail view.
    pub raw: String,
}

/// An action the world model is asked about: the candidate, an action of
/// the real page; or, after the first imagined step, the imagined policy's
/// sentence naming the operation and the element (the imagined page has no
/// ids, and an id of the real page may name another element there).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ImaginedAction {
    Real(Action),
    Said(String),
}

/// One sample of the imagined policy: the next action after an imagined
/// chain, or `None` when the answer could not be read (the trajectory then
/// shows an unreadable step and goes no further).
#[derive(Debug, Clone)]
pub struct ImaginedProposal {
    pub next: Option<ImaginedAction>,
    /// The model's whole answer, for the detail view.
    pub raw: String,
}

/// A model call, as the inspector shows it: what was asked and answered.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct CallRecord {
    pub role: String,
    pub model: String,
    /// The prompt as text (images noted, not inlined).
    pub prompt: String,
    pub responses: Vec<String>,
    pub input_tokens: u64,
    pub output_tokens: u64,
    pub cost_usd: Option<f64>,
    pub requests: u32,
    pub images: usize,
    /// Input characters that repeat an earlier request's prefix in this step.
    pub prompt_chars: usize,
    pub latency_ms: u64,
    /// Why the call failed (after its retries); its requests still count.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum RoleError {
    #[error(transparent)]
    Model(#[from] LlmError),
    /// A model call that failed, with its record: what was asked, how many
    /// requests it took, and the error.
    #[error("{error}")]
    Call {
        error: LlmError,
        call: Box<CallRecord>,
    },
    #[error("{role}: {reason}")]
    Offline { role: &'static str, reason: String },
}

impl RoleError {
    /// The record of the failed call, when a model call failed.
    pub fn call(&self) -> Option<&CallRecord> {
        match self {
            RoleError::Call { call, .. } => Some(call),
            RoleError::Model(_) | RoleError::Offline { .. } => None,
        }
    }
}

/// Answers with the records of the model calls it made.
pub type Answer<T> = Result<(T, Vec<CallRecord>), RoleError>;

#[async_trait]
pub trait Policy: Send + Sync {
    /// `n` samples of the next action for the real page.
    async fn propose(&self, ctx: &StepContext, n: u32) -> Answer<Vec<Proposal>>;

    /// The imagined policy: `n` samples of the next action after an imagined
    /// chain of (action, predicted change) pairs (n > 1 when that many
    /// identical trajectories share the chain). A model names it in words,
    /// since the imagined page has no ids; an imagined stop is in the grammar.
    async fn imagine_next(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        n: u32,
    ) -> Answer<Vec<ImaginedProposal>>;
}

/// Which candidates to keep, by index into the list it was given.
#[derive(Debug, Clone)]
pub struct Refinement {
    pub keep: Vec<usize>,
    /// False when the answer could not be read (then every candidate is kept).
    pub readable: bool,
    pub raw: String,
}

#[async_trait]
pub trait Refiner: Send + Sync {
    async fn refine(&self, ctx: &StepContext, candidates: &[Action]) -> Answer<Refinement>;
}

#[async_trait]
pub trait WorldModel: Send + Sync {
    /// `samples` predictions of the state change `action` causes after the
    /// imagined `chain` (empty for the first imagined step).
    async fn predict(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        action: &Action,
        samples: u32,
    ) -> Answer<Vec<String>>;

    /// `samples` predictions of the state change caused by an action the
    /// imagined policy named in words, after the imagined `chain`. A world
    /// model that reads only the grammar cannot predict it.
    async fn predict_said(
        &self,
        _ctx: &StepContext,
        _chain: &[ImaginedStep],
        words: &str,
        _samples: u32,
    ) -> Answer<Vec<String>> {
        Err(RoleError::Offline {
            role: "world model",
            reason: format!("cannot predict an action given in words (\"{words}\")"),
        })
    }
}

#[async_trait]
pub trait Reward: Send + Sync {
    /// `samples` judgements of how close the imagined trajectory (or, for
    /// `rerank`, the bare action with no predicted change) gets to the task.
    async fn score(
        &self,
        ctx: &StepContext,
        trajectory: &[ImaginedStep],
        samples: u32,
    ) -> Answer<Vec<ScoreSample>>;

    /// `samples` judgements of the real current page, after the actions of
    /// the history: the value function of tree search. `query` says which
    /// kind of task it is, what the agent answered (a last `stop`) and the
    /// pages it passed through just before.
    async fn value(
        &self,
        ctx: &StepContext,
        query: &ValueQuery,
        samples: u32,
    ) -> Answer<Vec<ScoreSample>>;

    /// `samples` judgements of one candidate from the current page alone,
    /// with nothing imagined (the `rerank` baseline). A reward backed by a
    /// model asks with a prompt of its own; by default the candidate is
    /// scored as a trajectory of one step with no predicted change.
    async fn rerank(
        &self,
        ctx: &StepContext,
        action: &Action,
        samples: u32,
    ) -> Answer<Vec<ScoreSample>> {
        let bare = [ImaginedStep {
            action: Some(action.clone()),
            said: None,
            change: String::new(),
        }];
        self.score(ctx, &bare, samples).await
    }
}

/// What decides whether a task is done, by its kind: an information task
/// needs a `stop` that carries the answer; a navigation task the right page;
/// a state-changing task the change made on the site.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskType {
    Info,
    Navigation,
    State,
}

impl TaskType {
    pub fn name(self) -> &'static str {
        match self {
            TaskType::Info => "info",
            TaskType::Navigation => "navigation",
            TaskType::State => "state",
        }
    }

    /// `info`, `navigation` or `state`.
    pub fn parse(text: &str) -> Option<TaskType> {
        match text {
            "info" => Some(TaskType::Info),
            "navigation" => Some(TaskType::Navigation),
            "state" => Some(TaskType::State),
            _ => None,
        }
    }
}

/// What the value function is told beside the page and the history.
#[derive(Debug, Clone, Default)]
pub struct ValueQuery {
    /// None: the model reads the kind of task from its wording.
    pub task_type: Option<TaskType>,
    /// The agent's answer, when the valued sequence ends with `stop`.
    pub answer: Option<String>,
    /// Screenshots of the pages just before the current one, oldest first:
    /// whether a change was committed often shows only across pages.
    pub earlier: Vec<Png>,
}

/// The four roles a planner needs, and whether they are the offline ones.
#[derive(Clone)]
pub struct Roles {
    pub policy: Arc<dyn Policy>,
    pub refiner: Arc<dyn Refiner>,
    pub world_model: Arc<dyn WorldModel>,
    pub reward: Arc<dyn Reward>,
    /// Grades after the fact (benchmark answers, predictions); it plays no
    /// part in planning.
    pub judge: Arc<dyn crate::judge::Judge>,
    /// A one-line description per role, for sessions and the status bar.
    pub describe: RoleDescriptions,
    /// Whether a role looks at Set-of-Mark screenshots, so each observation
    /// captures one beside the plain screenshot.
    pub som: bool,
}

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RoleDescriptions {
    pub policy: String,
    pub refiner: String,
    pub world_model: String,
    pub reward: String,
    /// The judge's model (which, without a `[judge]` section, is the
    /// reward's); empty where nothing named one.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub judge: String,
}

impl RoleDescriptions {
    /// Whether a planning role is offline (the judge does not plan, so it
    /// does not count).
    pub fn any_offline(&self) -> bool {
        [&self.policy, &self.refiner, &self.world_model, &self.reward]
            .iter()
            .any(|d| d.starts_with("offline"))
    }
}
