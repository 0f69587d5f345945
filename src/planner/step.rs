//! One planning step (ARCHITECTURE.md, The planning step): propose, refine,
//! simulate S trajectories of horizon H per candidate, score each with N
//! samples, aggregate, choose. Every independent model call is in flight at
//! once (the adapters enforce the provider limits), each trajectory is scored
//! as soon as it is simulated, identical trajectories share their requests
//! (one with `n` per imagined step) and are scored once, and every result
//! streams out as a [`PlanEvent`]. Cancel a step by dropping
//! its future.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use futures::future::{BoxFuture, FutureExt, Shared, join_all};
use serde::Serialize;

pub use super::event::PlanEvent;
use super::event::{Emitter, ErrorStage, FailureCause};
use super::roles::{CallRecord, ImaginedAction, Proposal, RoleError, Roles, StepContext};
use crate::domain::{
    Action, Candidate, DecidedBy, ImaginedStep, ScoreSample, Trajectory, TrajectoryState,
    UnreadableRewards, choose,
};
use crate::lock::lock;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    /// Simulate with the world model, score with the reward model.
    Dreamer,
    /// One policy sample, executed: the paper's reactive agent.
    Reactive,
    /// The most frequent of n policy samples (self-consistency), no simulation.
    ReactiveVote,
    /// Score each candidate action directly, no simulation.
    Rerank,
    /// Dreamer without the refiner.
    NoRefine,
    /// Search over real pages, commit the best sequence, search again
    /// (Koh et al.); `planner::tree` runs it, not the step.
    Tree,
}

impl PlannerKind {
    pub const ALL: &'static [PlannerKind] = &[
        PlannerKind::Dreamer,
        PlannerKind::Reactive,
        PlannerKind::ReactiveVote,
        PlannerKind::Rerank,
        PlannerKind::NoRefine,
        PlannerKind::Tree,
    ];

    /// The planner a name (`dreamer`, `reactive-vote`, ...) stands for.
    pub fn from_name(name: &str) -> Option<PlannerKind> {
        PlannerKind::ALL
            .iter()
            .copied()
            .find(|k| k.as_str() == name)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::Dreamer => "dreamer",
            PlannerKind::Reactive => "reactive",
            PlannerKind::ReactiveVote => "reactive-vote",
            PlannerKind::Rerank => "rerank",
            PlannerKind::NoRefine => "no-refine",
            PlannerKind::Tree => "tree",
        }
    }

    fn refines(self) -> bool {
        matches!(self, PlannerKind::Dreamer | PlannerKind::Rerank)
    }

    fn simulates(self) -> bool {
        matches!(self, PlannerKind::Dreamer | PlannerKind::NoRefine)
    }

    /// Executes a proposal without valuing it.
    pub fn reactive(self) -> bool {
        matches!(self, PlannerKind::Reactive | PlannerKind::ReactiveVote)
    }
}

impl std::fmt::Display for PlannerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Settings {
    pub planner: PlannerKind,
    /// K: candidates kept after proposing.
    pub candidates: usize,
    /// S: imagined trajectories per candidate.
    pub sims: u32,
    /// N: reward samples per trajectory.
    pub samples: u32,
    /// H: imagined steps per trajectory.
    pub horizon: u32,
    /// Whether an unreadable reward sample counts 0 or is left out.
    pub unreadable_rewards: UnreadableRewards,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            planner: PlannerKind::Dreamer,
            candidates: 5,
            sims: 3,
            samples: 10,
            horizon: 1,
            unreadable_rewards: UnreadableRewards::Zero,
        }
    }
}

impl Settings {
    /// n = max(2K, 20) proposal samples; the reactive agent draws one.
    pub fn proposal_samples(&self) -> u32 {
        if self.planner == PlannerKind::Reactive {
            return 1;
        }
        (2 * self.candidates as u32).max(20)
    }
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum PlanError {
    #[error("proposing failed: {0}")]
    Propose(RoleError),
}

impl PlanError {
    /// The model call that failed, for the run's usage (its event is sent).
    pub fn call(&self) -> Option<&CallRecord> {
        match self {
            PlanError::Propose(e) => e.call(),
        }
    }
}

/// The outcome of one step: candidates with their trajectories and the choice.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StepPlan {
    pub candidates: Vec<Candidate>,
    pub chosen: Option<(usize, DecidedBy)>,
    /// Proposal samples asked for and how many could not be read.
    pub samples: usize,
    pub unreadable: usize,
    /// Every model call of the step, in completion order.
    #[serde(skip)]
    pub calls: Vec<CallRecord>,
}

impl StepPlan {
    pub fn chosen_action(&self) -> Option<&Action> {
        self.chosen.map(|(i, _)| &self.candidates[i].action)
    }

    /// No proposal sample could be read.
    pub fn unparseable(&self) -> bool {
        self.candidates.is_empty()
    }
}

/// Sends events when someone listens, and keeps the call records.
#[derive(Clone)]
struct StepLog {
    events: Emitter,
    calls: Arc<Mutex<Vec<CallRecord>>>,
}

impl StepLog {
    fn emit(&self, event: PlanEvent) {
        self.events.emit(event);
    }

    fn calls(&self, records: Vec<CallRecord>) {
        for call in records {
            self.emit(PlanEvent::Call { call: call.clone() });
            lock(&self.calls).push(call);
        }
    }

    /// Records the call a role failed on, if a model call failed: it is a
    /// `call` event with its error, and its requests count in the usage.
    fn failed(&self, error: &RoleError) {
        if let Some(call) = error.call() {
            self.calls(vec![call.clone()]);
        }
    }

    fn take_calls(&self) -> Vec<CallRecord> {
        std::mem::take(&mut *lock(&self.calls))
    }
}

/// Runs one planning step.
pub async fn plan_step(
    roles: &Roles,
    settings: &Settings,
    ctx: &StepContext,
    events: Emitter,
) -> Result<StepPlan, PlanError> {
    let log = StepLog {
        events,
        calls: Arc::default(),
    };
    let n = settings.proposal_samples();
    let (proposals, records) = match roles.policy.propose(ctx, n).await {
        Ok(answer) => answer,
        Err(e) => {
            log.failed(&e);
            return Err(PlanError::Propose(e));
        }
    };
    log.calls(records);
    let (mut candidates, unreadable) = rank(&proposals, settings.candidates);
    log.emit(PlanEvent::Proposed {
        candidates: candidates.clone(),
        samples: proposals.len(),
        unreadable,
    });
    let mut plan = StepPlan {
        samples: proposals.len(),
        unreadable,
        ..StepPlan::default()
    };
    if candidates.is_empty() {
        plan.calls = log.take_calls();
        return Ok(plan);
    }

    if settings.planner.refines() && candidates.len() > 1 {
        refine(roles, ctx, &mut candidates, &log).await;
    }

    if settings.planner.simulates() {
        simulate_all(roles, settings, ctx, &mut candidates, &log).await;
    } else if settings.planner == PlannerKind::Rerank {
        rerank(roles, settings, ctx, &mut candidates, &log).await;
    }

    plan.chosen = if settings.planner.reactive() {
        choose_by_prior(&candidates)
    } else {
        choose(&candidates)
    };
    if let Some((i, decided_by)) = plan.chosen {
        log.emit(PlanEvent::Chosen {
            chosen: i,
            action: candidates[i].action.clone(),
            decided_by,
            value: candidates[i].value(),
        });
    }
    plan.candidates = candidates;
    plan.calls = log.take_calls();
    Ok(plan)
}

/// Distinct parseable actions by frequency (ties: earlier first), top `k`.
pub(crate) fn rank(proposals: &[Proposal], k: usize) -> (Vec<Candidate>, usize) {
    let mut by_text: HashMap<String, usize> = HashMap::new();
    let mut candidates: Vec<Candidate> = Vec::new();
    let mut unreadable = 0;
    for (i, p) in proposals.iter().enumerate() {
        let Ok(action) = &p.parsed else {
            unreadable += 1;
            continue;
        };
        let text = action.to_string();
        match by_text.get(&text) {
            Some(&at) => candidates[at].count += 1,
            None => {
                by_text.insert(text, candidates.len());
                candidates.push(Candidate {
                    action: action.clone(),
                    count: 1,
                    prior: 0.0,
                    first_seen: i,
                    refined_out: false,
                    trajectories: Vec::new(),
                    direct_samples: Vec::new(),
                });
            }
        }
    }
    let readable = (proposals.len() - unreadable).max(1) as f64;
    candidates.sort_by(|a, b| b.count.cmp(&a.count).then(a.first_seen.cmp(&b.first_seen)));
    candidates.truncate(k.max(1));
    for c in &mut candidates {
        c.prior = f64::from(c.count) / readable;
    }
    (candidates, unreadable)
}

fn choose_by_prior(candidates: &[Candidate]) -> Option<(usize, DecidedBy)> {
    // `rank` sorted by count then first proposal: the first live one.
    candidates
        .iter()
        .position(|c| !c.refined_out)
        .map(|i| (i, DecidedBy::Prior))
}

/// The refiner sees the candidates shuffled (so position does not bias it),
/// in an order fixed by the step's content so a replay asks the same thing.
async fn refine(roles: &Roles, ctx: &StepContext, candidates: &mut [Candidate], log: &StepLog) {
    let order = shuffled(
        candidates.len(),
        seed(&[
            &ctx.task,
            &ctx.observation.url,
            &candidates.len().to_string(),
        ]),
    );
    let shown: Vec<Action> = order
        .iter()
        .map(|&i| candidates[i].action.clone())
        .collect();
    match roles.refiner.refine(ctx, &shown).await {
        Ok((refinement, records)) => {
            log.calls(records);
            let kept: Vec<usize> = refinement
                .keep
                .iter()
                .filter_map(|&shown_at| order.get(shown_at).copied())
                .collect();
            // Never empty: an unreadable or empty answer keeps everything.
            let keep_all = !refinement.readable || kept.is_empty();
            for (i, c) in candidates.iter_mut().enumerate() {
                c.refined_out = !keep_all && !kept.contains(&i);
            }
            let mut kept_now: Vec<usize> = (0..candidates.len())
                .filter(|&i| !candidates[i].refined_out)
                .collect();
            kept_now.sort_unstable();
            log.emit(PlanEvent::Refined {
                kept: kept_now,
                readable: refinement.readable,
            });
        }
        Err(e) => {
            log.failed(&e);
            log.emit(PlanEvent::Error {
                stage: ErrorStage::Refine,
                message: format!("{e}; keeping every candidate"),
            });
        }
    }
}

type ScoreFuture = Shared<BoxFuture<'static, Result<Vec<ScoreSample>, String>>>;

/// Scores shared between identical trajectories of the step.
#[derive(Clone, Default)]
struct ScoreCache {
    inner: Arc<Mutex<HashMap<String, ScoreFuture>>>,
}

impl ScoreCache {
    fn get_or_start(
        &self,
        roles: &Roles,
        ctx: &StepContext,
        steps: &[ImaginedStep],
        samples: u32,
        rule: UnreadableRewards,
        log: &StepLog,
    ) -> ScoreFuture {
        let key = trajectory_key(steps);
        let mut map = lock(&self.inner);
        if let Some(f) = map.get(&key) {
            return f.clone();
        }
        let (roles, ctx, steps, log) = (roles.clone(), ctx.clone(), steps.to_vec(), log.clone());
        let fut = async move {
            match roles.reward.score(&ctx, &steps, samples).await {
                Ok((mut s, records)) => {
                    log.calls(records);
                    ScoreSample::apply(&mut s, rule);
                    Ok(s)
                }
                Err(e) => {
                    log.failed(&e);
                    Err(e.to_string())
                }
            }
        }
        .boxed()
        .shared();
        map.insert(key, fut.clone());
        fut
    }
}

fn trajectory_key(steps: &[ImaginedStep]) -> String {
    steps
        .iter()
        .map(|s| format!("{}\u{1f}{}", s.text(), s.change.trim()))
        .collect::<Vec<_>>()
        .join("\u{1e}")
}

async fn simulate_all(
    roles: &Roles,
    settings: &Settings,
    ctx: &StepContext,
    candidates: &mut [Candidate],
    log: &StepLog,
) {
    let cache = ScoreCache::default();
    let live: Vec<usize> = (0..candidates.len())
        .filter(|&i| !candidates[i].refined_out)
        .collect();
    let jobs = live.iter().map(|&i| {
        let action = candidates[i].action.clone();
        let cache = cache.clone();
        async move {
            (
                i,
                simulate_candidate(roles, settings, ctx, i, &action, &cache, log).await,
            )
        }
    });
    for (i, trajectories) in join_all(jobs).await {
        candidates[i].trajectories = trajectories;
    }
}

/// S trajectories for one candidate: one world-model request with n = S for
/// the first imagined step, then the trajectories grown and scored as groups
/// of identical ones (see [`grow`]).
async fn simulate_candidate(
    roles: &Roles,
    settings: &Settings,
    ctx: &StepContext,
    candidate: usize,
    action: &Action,
    cache: &ScoreCache,
    log: &StepLog,
) -> Vec<Trajectory> {
    let sims = settings.sims.max(1);
    let first = match roles.world_model.predict(ctx, &[], action, sims).await {
        Ok((changes, records)) => {
            log.calls(records);
            changes
        }
        Err(e) => {
            log.failed(&e);
            log.emit(PlanEvent::Failed {
                candidate,
                trajectory: None,
                error: e.to_string(),
                cause: FailureCause::Predict,
            });
            return (0..sims)
                .map(|_| Trajectory {
                    state: TrajectoryState::Failed,
                    error: Some(e.to_string()),
                    ..Trajectory::new()
                })
                .collect();
        }
    };
    let trajectories: Group = first
        .into_iter()
        .take(sims as usize)
        .enumerate()
        .map(|(t, change)| {
            let step = ImaginedStep {
                action: Some(action.clone()),
                said: None,
                change,
            };
            log.emit(PlanEvent::Imagined {
                candidate,
                trajectory: t,
                step: step.clone(),
            });
            (
                t,
                Trajectory {
                    steps: vec![step],
                    ..Trajectory::new()
                },
            )
        })
        .collect();
    let sim = Simulation {
        roles,
        ctx,
        candidate,
        horizon: settings.horizon,
        samples: settings.samples,
        unreadable: settings.unreadable_rewards,
        base: 0,
        cache,
        log,
    };
    let jobs = identical(trajectories).into_iter().map(|g| grow(sim, g));
    let mut grown: Group = join_all(jobs).await.into_iter().flatten().collect();
    grown.sort_by_key(|(t, _)| *t);
    grown
        .into_iter()
        .map(|(_, trajectory)| trajectory)
        .collect()
}

/// Trajectories of one candidate, each with its index.
type Group = Vec<(usize, Trajectory)>;

/// What growing one candidate's trajectories shares.
#[derive(Clone, Copy)]
struct Simulation<'a> {
    roles: &'a Roles,
    ctx: &'a StepContext,
    candidate: usize,
    horizon: u32,
    samples: u32,
    unreadable: UnreadableRewards,
    /// A trajectory is scored only once it has more steps than this (expanding
    /// depth keeps the score of one that could not be extended).
    base: usize,
    cache: &'a ScoreCache,
    log: &'a StepLog,
}

/// Splits trajectories into groups whose imagined steps are identical.
fn identical(trajectories: Group) -> Vec<Group> {
    let mut groups: Vec<(String, Group)> = Vec::new();
    for (t, trajectory) in trajectories {
        let key = trajectory_key(&trajectory.steps);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, g)) => g.push((t, trajectory)),
            None => groups.push((key, vec![(t, trajectory)])),
        }
    }
    groups.into_iter().map(|(_, g)| g).collect()
}

/// Extends a group of identical trajectories until they have `horizon`
/// steps, end with a stop, or the imagined policy gives nothing usable, then
/// scores each (identical ones once). Identical trajectories share one
/// request per imagined step, with n = their number, the way the S
/// trajectories of a candidate share their first world-model request; where
/// the samples differ the group splits and each part goes on at once.
fn grow<'a>(sim: Simulation<'a>, mut group: Group) -> BoxFuture<'a, Group> {
    async move {
        let Some((_, first)) = group.first() else {
            return group;
        };
        if first.state == TrajectoryState::Failed {
            return group;
        }
        if first.steps.len() as u32 >= sim.horizon || first.stopped() {
            return score_group(sim, group).await;
        }
        let chain = first.steps.clone();
        let n = group.len() as u32;
        let proposals = match sim.roles.policy.imagine_next(sim.ctx, &chain, n).await {
            Ok((proposals, records)) => {
                sim.log.calls(records);
                proposals
            }
            Err(e) => {
                sim.log.failed(&e);
                for (t, trajectory) in &mut group {
                    fail(
                        sim,
                        *t,
                        trajectory,
                        FailureCause::ImagineNext,
                        e.to_string(),
                    );
                }
                return group;
            }
        };
        let mut proposals = proposals.into_iter();
        let mut ended = Group::new();
        let mut by_action: Vec<(ImaginedAction, Group)> = Vec::new();
        for (t, mut trajectory) in group {
            match proposals.next().and_then(|p| p.next) {
                Some(action) => match by_action.iter_mut().find(|(a, _)| *a == action) {
                    Some((_, g)) => g.push((t, trajectory)),
                    None => by_action.push((action, vec![(t, trajectory)])),
                },
                None => {
                    // An unreadable imagined action ends the imagination
                    // here. It stays in the trajectory as an unreadable step,
                    // so the views show where imagining stopped; the
                    // trajectory is still scored on what it has.
                    sim.log.emit(PlanEvent::Error {
                        stage: ErrorStage::Imagine,
                        message: format!(
                            "candidate {}, trajectory {t}: unreadable imagined action",
                            sim.candidate
                        ),
                    });
                    let step = ImaginedStep {
                        action: None,
                        said: None,
                        change: String::new(),
                    };
                    sim.log.emit(PlanEvent::Imagined {
                        candidate: sim.candidate,
                        trajectory: t,
                        step: step.clone(),
                    });
                    trajectory.steps.push(step);
                    ended.push((t, trajectory));
                }
            }
        }
        let chain = &chain;
        let branches = by_action
            .into_iter()
            .map(|(action, members)| imagine(sim, chain, action, members));
        let (ended, grown) = futures::join!(score_group(sim, ended), join_all(branches));
        ended
            .into_iter()
            .chain(grown.into_iter().flatten())
            .collect()
    }
    .boxed()
}

/// The world model's prediction of `action` after `chain` for every member
/// (one request, n = members), then each resulting group grown further. An
/// action in words reaches the world model as its sentence.
async fn imagine(
    sim: Simulation<'_>,
    chain: &[ImaginedStep],
    action: ImaginedAction,
    mut members: Group,
) -> Group {
    let n = members.len() as u32;
    let world_model = &sim.roles.world_model;
    let prediction = match &action {
        ImaginedAction::Real(a) if a.is_stop() => None,
        ImaginedAction::Real(a) => Some(world_model.predict(sim.ctx, chain, a, n).await),
        ImaginedAction::Said(words) => {
            Some(world_model.predict_said(sim.ctx, chain, words, n).await)
        }
    };
    let changes = match prediction {
        None => Vec::new(),
        Some(prediction) => match prediction {
            Ok((changes, records)) => {
                sim.log.calls(records);
                changes
            }
            Err(e) => {
                sim.log.failed(&e);
                for (t, trajectory) in &mut members {
                    fail(sim, *t, trajectory, FailureCause::Predict, e.to_string());
                }
                return members;
            }
        },
    };
    let mut changes = changes.into_iter();
    for (t, trajectory) in &mut members {
        let change = changes.next().unwrap_or_default();
        let step = match &action {
            ImaginedAction::Real(a) => ImaginedStep::acting(a.clone(), change),
            ImaginedAction::Said(words) => ImaginedStep::saying(words.clone(), change),
        };
        sim.log.emit(PlanEvent::Imagined {
            candidate: sim.candidate,
            trajectory: *t,
            step: step.clone(),
        });
        trajectory.steps.push(step);
    }
    let jobs = identical(members).into_iter().map(|g| grow(sim, g));
    join_all(jobs).await.into_iter().flatten().collect()
}

/// Scores every trajectory of `group` that gained a step (identical ones once).
async fn score_group(sim: Simulation<'_>, mut group: Group) -> Group {
    let jobs = group
        .iter_mut()
        .filter(|(_, trajectory)| trajectory.steps.len() > sim.base)
        .map(|(t, trajectory)| score(sim, *t, trajectory));
    join_all(jobs).await;
    group
}

/// Marks a trajectory failed by `cause`, and says so.
fn fail(
    sim: Simulation<'_>,
    t: usize,
    trajectory: &mut Trajectory,
    cause: FailureCause,
    error: String,
) {
    sim.log.emit(PlanEvent::Failed {
        candidate: sim.candidate,
        trajectory: Some(t),
        error: error.clone(),
        cause,
    });
    trajectory.state = TrajectoryState::Failed;
    trajectory.error = Some(error);
}

async fn score(sim: Simulation<'_>, t: usize, trajectory: &mut Trajectory) {
    if trajectory.state == TrajectoryState::Failed {
        return;
    }
    trajectory.state = TrajectoryState::Scoring;
    let fut = sim.cache.get_or_start(
        sim.roles,
        sim.ctx,
        &trajectory.steps,
        sim.samples.max(1),
        sim.unreadable,
        sim.log,
    );
    match fut.await {
        Ok(s) => {
            sim.log.emit(PlanEvent::Scored {
                candidate: sim.candidate,
                trajectory: Some(t),
                samples: s.clone(),
            });
            trajectory.samples = s;
            trajectory.state = TrajectoryState::Scored;
        }
        Err(e) => fail(sim, t, trajectory, FailureCause::Score, e),
    }
}

async fn rerank(
    roles: &Roles,
    settings: &Settings,
    ctx: &StepContext,
    candidates: &mut [Candidate],
    log: &StepLog,
) {
    let live: Vec<usize> = (0..candidates.len())
        .filter(|&i| !candidates[i].refined_out)
        .collect();
    let jobs = live.iter().map(|&i| {
        let action = candidates[i].action.clone();
        async move {
            (
                i,
                roles
                    .reward
                    .rerank(ctx, &action, settings.samples.max(1))
                    .await,
            )
        }
    });
    for (i, result) in join_all(jobs).await {
        match result {
            Ok((mut samples, records)) => {
                log.calls(records);
                ScoreSample::apply(&mut samples, settings.unreadable_rewards);
                log.emit(PlanEvent::Scored {
                    candidate: i,
                    trajectory: None,
                    samples: samples.clone(),
                });
                candidates[i].direct_samples = samples;
            }
            Err(e) => {
                log.failed(&e);
                log.emit(PlanEvent::Failed {
                    candidate: i,
                    trajectory: None,
                    error: e.to_string(),
                    cause: FailureCause::Rerank,
                });
            }
        }
    }
}

/// Extends the trajectories of `only` (or of every live candidate) by one
/// imagined step and rescores them; what is already known is not recomputed.
pub async fn expand_depth(
    roles: &Roles,
    settings: &Settings,
    ctx: &StepContext,
    plan: &mut StepPlan,
    only: Option<usize>,
    events: Emitter,
) {
    let log = StepLog {
        events,
        calls: Arc::default(),
    };
    let cache = ScoreCache::default();
    let mut jobs = Vec::new();
    for (i, c) in plan.candidates.iter().enumerate() {
        if c.refined_out || only.is_some_and(|o| o != i) {
            continue;
        }
        let open: Group = c
            .trajectories
            .iter()
            .enumerate()
            .filter(|(_, t)| t.state != TrajectoryState::Failed && !t.stopped())
            .map(|(t, trajectory)| (t, trajectory.clone()))
            .collect();
        for group in identical(open) {
            let base = group[0].1.steps.len();
            let sim = Simulation {
                roles,
                ctx,
                candidate: i,
                horizon: base as u32 + 1,
                samples: settings.samples,
                unreadable: settings.unreadable_rewards,
                base,
                cache: &cache,
                log: &log,
            };
            jobs.push(grow(sim, group).map(move |g| (i, g)));
        }
    }
    for (i, group) in join_all(jobs).await {
        for (t, trajectory) in group {
            plan.candidates[i].trajectories[t] = trajectory;
        }
    }
    plan.chosen = choose(&plan.candidates);
    if let Some((i, decided_by)) = plan.chosen {
        log.emit(PlanEvent::Chosen {
            chosen: i,
            action: plan.candidates[i].action.clone(),
            decided_by,
            value: plan.candidates[i].value(),
        });
    }
    plan.calls.extend(log.take_calls());
}

/// FNV-1a over the parts, each ended by a 0 byte (so `["ab", "c"]` and
/// `["a", "bc"]` differ): stable across runs and Rust versions.
fn seed(parts: &[&str]) -> u64 {
    let mut h = crate::fnv::Fnv1a::new();
    for part in parts {
        for b in part.bytes().chain(std::iter::once(0)) {
            h.byte(b);
        }
    }
    std::hash::Hasher::finish(&h)
}

/// A permutation of 0..n (Fisher-Yates with splitmix64).
fn shuffled(n: usize, state: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = crate::splitmix::SplitMix64::new(state);
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::ElementId;

    fn proposal(text: &str) -> Proposal {
        Proposal {
            parsed: Action::parse(text),
            raw: text.to_string(),
        }
    }

    #[test]
    fn proposals_are_ranked_by_frequency_then_first_seen() {
        let ps: Vec<Proposal> = [
            "click [1]",
            "click [2]",
            "click [2]",
            "junk",
            "click [3]",
            "click [1]",
            "click [4]",
        ]
        .into_iter()
        .map(proposal)
        .collect();
        let (cands, unreadable) = rank(&ps, 3);
        assert_eq!(unreadable, 1);
        let order: Vec<String> = cands.iter().map(|c| c.action.to_string()).collect();
        assert_eq!(order, ["click [1]", "click [2]", "click [3]"]);
        assert_eq!(cands[0].count, 2);
        assert!((cands[0].prior - 2.0 / 6.0).abs() < 1e-9);
        assert_eq!(cands[1].first_seen, 1);
    }

    #[test]
    fn proposal_samples_are_at_least_twenty() {
        let s = Settings {
            candidates: 5,
            ..Settings::default()
        };
        assert_eq!(s.proposal_samples(), 20);
        let s = Settings {
            candidates: 15,
            ..Settings::default()
        };
        assert_eq!(s.proposal_samples(), 30);
    }

    #[test]
    fn shuffles_are_permutations_and_repeatable() {
        let a = shuffled(7, seed(&["task", "url"]));
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..7).collect::<Vec<_>>());
        assert_eq!(a, shuffled(7, seed(&["task", "url"])));
        assert_ne!(a, (0..7).collect::<Vec<_>>(), "this seed moves something");
    }

    #[test]
    fn identical_trajectories_share_a_key() {
        let step = |c: &str| ImaginedStep {
            action: Some(Action::Click { id: ElementId(1) }),
            said: None,
            change: c.into(),
        };
        assert_eq!(trajectory_key(&[step("a ")]), trajectory_key(&[step("a")]));
        assert_ne!(trajectory_key(&[step("a")]), trajectory_key(&[step("b")]));
    }
}
