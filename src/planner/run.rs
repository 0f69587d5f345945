//! The agent loop: observe, plan, let the decider choose (the gate when no
//! person is there), execute, compare the prediction with what happened,
//! until a termination rule ends it (ARCHITECTURE.md, The run loop around the step).

use std::collections::BTreeMap;
use std::time::Instant;

use super::decide::{Decider, Decision, DecisionPoint, GateDecider, HaltStatus, propose, unvalued};
use super::event::Emitter;
use super::gate::{self, GatePolicy, GateVerdict};
use super::roles::{CallRecord, Roles, StepContext};
use super::step::{PlanEvent, Settings, plan_step};
use super::watch::{EpisodeWatch, Unwatched};
use crate::browser::{Browser, ObserveOptions};
use crate::domain::diff::{diff, unsupported_claims};
use crate::domain::{Action, ActionEffects, Candidate, DecidedBy, Executed, Observation};
use crate::llm::Png;

pub use super::report::{
    CandidateReport, Comparison, LlmTotals, RunStatus, RunSummary, StepReport, StepTiming,
    TrajectoryReport,
};

#[derive(Debug, Clone)]
pub struct RunConfig {
    pub task: String,
    pub start_url: String,
    pub settings: Settings,
    pub gate: GatePolicy,
    pub max_steps: u32,
    /// The images the task comes with, handed to every step's roles.
    pub task_images: std::sync::Arc<[Png]>,
}

/// How many times in a row one action may run on one element. The run ends
/// `repeated` when it runs once more than this: an agent stuck on a control
/// that does nothing gets the first try and three repeats, then stops.
const REPEAT_LIMIT: u32 = 3;

/// Unreadable proposal steps in a row that end the run.
const PARSE_FAILURE_LIMIT: u32 = 3;

/// Tracks the termination rules across steps.
#[derive(Debug, Default)]
struct Termination {
    last: Option<Executed>,
    /// How many times in a row `last` ran.
    runs: u32,
    parse_failures: u32,
}

impl Termination {
    fn unparseable(&mut self) -> Option<RunStatus> {
        self.parse_failures += 1;
        (self.parse_failures >= PARSE_FAILURE_LIMIT).then_some(RunStatus::ParseFailures)
    }

    /// Counts an executed action. A repeat is the same kind and arguments on
    /// the same element (role, name and place), not the same text: ids are
    /// renumbered on every page, so `click [0]` on three pages is three
    /// different clicks.
    fn executed(&mut self, executed: &Executed) -> Option<RunStatus> {
        self.parse_failures = 0;
        if self.last.as_ref().is_some_and(|l| l.repeats(executed)) {
            self.runs += 1;
        } else {
            self.runs = 1;
            self.last = Some(executed.clone());
        }
        (self.runs > REPEAT_LIMIT).then_some(RunStatus::Repeated)
    }
}

/// Model usage of the run so far, in all and per role.
#[derive(Debug, Default)]
struct Usage {
    totals: LlmTotals,
    by_role: BTreeMap<String, LlmTotals>,
    /// Steps executed on the prior alone because no candidate had a value.
    blind_steps: u32,
}

impl Usage {
    fn add(&mut self, calls: &[CallRecord]) {
        self.totals.add_calls(calls);
        for call in calls {
            self.by_role
                .entry(call.role.clone())
                .or_default()
                .add_calls(std::slice::from_ref(call));
        }
    }
}

/// Runs the task to a termination rule, with the gate deciding (no person).
/// `on_step` sees each step's report as soon as the step ends; `events`
/// streams everything inside the steps.
pub async fn run(
    browser: &dyn Browser,
    roles: &Roles,
    config: &RunConfig,
    events: Emitter,
    on_step: impl FnMut(&StepReport) + Send,
) -> RunSummary {
    run_with(browser, roles, config, &mut GateDecider, events, on_step).await
}

/// [`run`], also ending when `watch` says the episode is over.
pub async fn run_watched(
    browser: &dyn Browser,
    roles: &Roles,
    config: &RunConfig,
    watch: &dyn EpisodeWatch,
    events: Emitter,
    on_step: impl FnMut(&StepReport) + Send,
) -> RunSummary {
    let decider = &mut GateDecider;
    run_inner(browser, roles, config, decider, watch, events, on_step).await
}

/// Runs the task to a termination rule, `decider` choosing what each step
/// executes. Ends with a `RunEnded` event carrying the summary.
pub async fn run_with(
    browser: &dyn Browser,
    roles: &Roles,
    config: &RunConfig,
    decider: &mut dyn Decider,
    events: Emitter,
    on_step: impl FnMut(&StepReport) + Send,
) -> RunSummary {
    run_inner(browser, roles, config, decider, &Unwatched, events, on_step).await
}

async fn run_inner(
    browser: &dyn Browser,
    roles: &Roles,
    config: &RunConfig,
    decider: &mut dyn Decider,
    watch: &dyn EpisodeWatch,
    events: Emitter,
    mut on_step: impl FnMut(&StepReport) + Send,
) -> RunSummary {
    let mut end_step = |report: &StepReport| {
        events.at(report.step).emit(PlanEvent::StepEnded {
            report: Box::new(report.clone()),
        });
        on_step(report);
    };
    let summary = episode(
        browser,
        roles,
        config,
        decider,
        watch,
        &events,
        &mut end_step,
    )
    .await;
    // The run's end belongs to the step it ended in (0: before any).
    events.at(summary.steps).emit(PlanEvent::RunEnded {
        summary: summary.clone(),
    });
    summary
}

async fn observe(
    browser: &dyn Browser,
    roles: &Roles,
    step: u32,
    events: &Emitter,
) -> Result<(Observation, u64), String> {
    let started = Instant::now();
    // The marked screenshot costs a second capture: only when a role reads it.
    let options = ObserveOptions {
        screenshot: true,
        som: roles.som,
    };
    let (obs, _) = browser.observe(options).await.map_err(|e| e.to_string())?;
    events.at(step).emit(PlanEvent::Observed {
        step,
        observation: Box::new(obs.clone()),
    });
    Ok((obs, started.elapsed().as_millis() as u64))
}

/// What `action` can trigger on the live page; a browser that fails to say
/// leaves a reason, which the gate counts against the action.
async fn effects_of(browser: &dyn Browser, action: &Action) -> ActionEffects {
    match browser.effects(action).await {
        Ok(e) => e,
        Err(e) => {
            tracing::warn!("reading what `{action}` triggers: {e}");
            ActionEffects::unreadable(e.to_string())
        }
    }
}

async fn episode(
    browser: &dyn Browser,
    roles: &Roles,
    config: &RunConfig,
    decider: &mut dyn Decider,
    watch: &dyn EpisodeWatch,
    events: &Emitter,
    on_step: &mut (dyn FnMut(&StepReport) + Send),
) -> RunSummary {
    let mut usage = Usage::default();
    let summary = |status, steps, answer, error: Option<String>, usage: &Usage| RunSummary {
        status,
        steps,
        answer,
        session: None,
        llm: usage.totals,
        llm_by_role: usage.by_role.clone(),
        blind_steps: usage.blind_steps,
        error,
    };
    // The start is held to the rules of `goto`: no local files, no browser pages.
    if let Some(reason) = gate::refused_start(&config.start_url) {
        return summary(RunStatus::Error, 0, None, Some(reason), &usage);
    }
    if let Err(e) = browser.goto(&config.start_url).await {
        return summary(RunStatus::Error, 0, None, Some(e.to_string()), &usage);
    }
    let mut task = config.task.clone();
    let mut termination = Termination::default();
    let mut history: Vec<String> = Vec::new();
    let (mut current, mut observe_ms) = match observe(browser, roles, 1, events).await {
        Ok(o) => o,
        Err(e) => return summary(RunStatus::Error, 0, None, Some(e), &usage),
    };

    for step in 1..=config.max_steps {
        let here = events.at(step);
        if watch.ended().await {
            return summary(RunStatus::EpisodeEnded, step - 1, None, None, &usage);
        }
        let screenshot = current
            .screenshot
            .as_ref()
            .map(|s| Png(std::sync::Arc::new(s.png.clone())));
        let ctx = StepContext {
            task: task.clone(),
            observation: std::sync::Arc::new(current.clone()),
            screenshot,
            history: history.clone(),
            task_images: config.task_images.clone(),
        };
        let plan_started = Instant::now();
        let planned = plan_step(roles, &config.settings, &ctx, here.clone()).await;
        let mut report = StepReport {
            step,
            url: current.url.clone(),
            candidates: Vec::new(),
            chosen: None,
            target: None,
            decided_by: None,
            gate: None,
            executed: false,
            error: None,
            timing_ms: StepTiming {
                observe: observe_ms,
                plan: plan_started.elapsed().as_millis() as u64,
                execute: 0,
            },
            comparison: None,
            llm: LlmTotals::default(),
            llm_by_role: BTreeMap::new(),
        };
        let mut plan = match planned {
            Ok(p) => p,
            Err(e) => {
                // The failed call's requests were sent: they count.
                let failed: Vec<CallRecord> = e.call().cloned().into_iter().collect();
                report.add_calls(&failed);
                usage.add(&failed);
                report.error = Some(e.to_string());
                on_step(&report);
                return summary(RunStatus::Error, step, None, Some(e.to_string()), &usage);
            }
        };
        if plan.unparseable() {
            report.add_calls(&plan.calls);
            usage.add(&plan.calls);
            report.error = Some(format!(
                "none of the {} proposals could be read",
                plan.samples
            ));
            on_step(&report);
            if let Some(status) = termination.unparseable() {
                return summary(status, step, None, report.error, &usage);
            }
            continue;
        }
        // What each candidate's action can trigger, read before anyone decides.
        let mut effects = Vec::with_capacity(plan.candidates.len());
        for c in &plan.candidates {
            effects.push(if c.refined_out {
                ActionEffects::default()
            } else {
                effects_of(browser, &c.action).await
            });
        }
        let why_unvalued = unvalued(&plan.candidates, &config.settings);
        let proposed = propose(
            &plan.candidates,
            plan.chosen,
            &current,
            &effects,
            why_unvalued,
            &config.gate,
        );
        report.gate = proposed.as_ref().map(|p| p.verdict.clone());
        let calls_before = plan.calls.len();
        let decision = decider
            .decide(DecisionPoint {
                step,
                ctx: &ctx,
                plan: &mut plan,
                proposed,
                roles,
                settings: &config.settings,
                policy: &config.gate,
                effects: &effects,
                events: &here,
            })
            .await;
        // Planning includes what the decider asked for (deeper simulation).
        report.timing_ms.plan = plan_started.elapsed().as_millis() as u64;
        debug_assert!(plan.calls.len() >= calls_before);
        report.add_calls(&plan.calls);
        usage.add(&plan.calls);
        report.candidates = plan.candidates.iter().map(CandidateReport::from).collect();
        here.emit(PlanEvent::Decision {
            step,
            decision: decision.clone(),
        });
        let (action, decided_by) = match decision {
            Decision::Execute {
                action, decided_by, ..
            } => (action, decided_by),
            Decision::Skip {
                reason,
                task: new_task,
            } => {
                report.error = Some(format!("skipped: {reason}"));
                if let Some(t) = new_task {
                    task = t;
                }
                on_step(&report);
                match observe(browser, roles, step + 1, events).await {
                    Ok((obs, ms)) => (current, observe_ms) = (obs, ms),
                    Err(e) => return summary(RunStatus::Error, step, None, Some(e), &usage),
                }
                continue;
            }
            Decision::Halt { status, reason } => {
                if let Some(p) = plan.chosen {
                    report.chosen = Some(plan.candidates[p.0].action.clone());
                    report.decided_by = Some(p.1);
                }
                let (status, error) = match status {
                    HaltStatus::NeedsApproval => (RunStatus::NeedsApproval, None),
                    HaltStatus::Refused => (RunStatus::Error, Some(reason)),
                    HaltStatus::Quit => (RunStatus::Quit, None),
                };
                report.error = error.clone();
                on_step(&report);
                return summary(status, step, None, error, &usage);
            }
        };
        // Acting without any value is acting on the prior (unless a person chose).
        let blind = decided_by != DecidedBy::Human
            && unvalued(&plan.candidates, &config.settings).is_some();
        let decided_by = if blind { DecidedBy::Prior } else { decided_by };
        report.chosen = Some(action.clone());
        // The target as it is now, before the action changes the page.
        let executed_as = Executed::on(&action, &current);
        report.target = executed_as.target.clone();
        report.decided_by = Some(decided_by);
        // A person's pick passes the gate too, judged by what it triggers on
        // the page as it is now: policy refusals hold for everyone.
        let index = plan.candidates.iter().position(|c| c.action == action);
        let now = effects_of(browser, &action).await;
        let verdict = gate::assess(
            &action,
            &current,
            Some(&now),
            &plan.candidates,
            index,
            &config.gate,
        );
        if let GateVerdict::Refuse { reason } = &verdict {
            report.gate = Some(verdict.clone());
            report.error = Some(format!("refused: {reason}"));
            on_step(&report);
            return summary(RunStatus::Error, step, None, report.error, &usage);
        }
        // The page may have changed while the decider thought (a timer opened
        // a dialog, focus moved to "Place order"): a risk that was not in front
        // of whoever decided sends the step back to planning, never through.
        if let Some(risen) = index
            .and_then(|i| effects.get(i))
            .map(|before| {
                let seen = gate::assess(
                    &action,
                    &current,
                    Some(before),
                    &plan.candidates,
                    index,
                    &config.gate,
                );
                new_reasons(&verdict, &seen)
            })
            .filter(|r| !r.is_empty())
        {
            report.gate = Some(verdict.clone());
            report.error = Some(format!(
                "not executed: the page changed since the decision ({}); planning again",
                risen.join("; ")
            ));
            on_step(&report);
            match observe(browser, roles, step + 1, events).await {
                Ok((obs, ms)) => (current, observe_ms) = (obs, ms),
                Err(e) => return summary(RunStatus::Error, step, None, Some(e), &usage),
            }
            continue;
        }
        if let Action::Stop { answer } = &action {
            report.executed = true;
            on_step(&report);
            return summary(RunStatus::Stopped, step, Some(answer.clone()), None, &usage);
        }

        let exec_started = Instant::now();
        let executed = browser.execute(&action).await;
        report.timing_ms.execute = exec_started.elapsed().as_millis() as u64;
        here.emit(PlanEvent::Executed {
            action: action.clone(),
            error: executed.as_ref().err().map(ToString::to_string),
        });
        match executed {
            Ok(_) => {
                report.executed = true;
                history.push(executed_as.to_string());
                if blind {
                    usage.blind_steps += 1;
                }
            }
            Err(e) => report.error = Some(e.to_string()),
        }

        let next = match observe(browser, roles, step + 1, events).await {
            Ok((obs, ms)) => {
                observe_ms = ms;
                obs
            }
            Err(e) => {
                report.error = Some(e.clone());
                on_step(&report);
                return summary(RunStatus::Error, step, None, Some(e), &usage);
            }
        };
        if report.executed {
            let comparison = compare(index.map(|i| &plan.candidates[i]), &current, &next);
            here.emit(PlanEvent::Compared {
                comparison: comparison.clone(),
            });
            report.comparison = Some(comparison);
        }
        on_step(&report);
        current = next;
        if report.executed
            && let Some(status) = termination.executed(&executed_as)
        {
            return summary(status, step, None, None, &usage);
        }
    }
    // The last step's action may have been the one that ended the episode.
    let status = if watch.ended().await {
        RunStatus::EpisodeEnded
    } else {
        RunStatus::MaxSteps
    };
    summary(status, config.max_steps, None, None, &usage)
}

/// The reasons to ask in `now` that `before` did not give.
fn new_reasons(now: &GateVerdict, before: &GateVerdict) -> Vec<String> {
    let GateVerdict::Ask { reasons } = now else {
        return Vec::new();
    };
    let seen: &[String] = match before {
        GateVerdict::Ask { reasons } => reasons,
        _ => &[],
    };
    reasons
        .iter()
        .filter(|r| !seen.contains(r))
        .cloned()
        .collect()
}

/// Predicted versus actual for an executed action: the first
/// imagined step of each trajectory against the page that followed. An
/// action no candidate proposed (a person's edit) has no prediction.
pub fn compare(
    candidate: Option<&Candidate>,
    before: &Observation,
    after: &Observation,
) -> Comparison {
    let predicted: Vec<String> = candidate
        .map(|c| {
            c.trajectories
                .iter()
                .filter_map(|t| t.steps.first().map(|s| s.change.clone()))
                .collect()
        })
        .unwrap_or_default();
    let unsupported = predicted
        .iter()
        .flat_map(|p| unsupported_claims(p, after))
        .collect::<Vec<_>>();
    Comparison {
        predicted,
        actual: diff(before, after),
        unsupported,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::ElementId;

    fn page(url: &str, id: u32, role: &str, name: &str) -> Observation {
        Observation {
            url: url.into(),
            elements: vec![crate::domain::Element {
                id: Some(ElementId(id)),
                role: role.into(),
                name: name.into(),
                ..Default::default()
            }],
            ..Observation::default()
        }
    }

    #[test]
    fn a_risk_that_rose_after_the_decision_is_new_one_already_seen_is_not() {
        let ask = |r: &[&str]| GateVerdict::Ask {
            reasons: r.iter().map(|s| s.to_string()).collect(),
        };
        let seen = ask(&["the runner-up is close"]);
        let now = ask(&["the runner-up is close", "Enter may place an order"]);
        assert_eq!(new_reasons(&now, &seen), vec!["Enter may place an order"]);
        assert!(new_reasons(&seen, &seen).is_empty());
        assert_eq!(
            new_reasons(&now, &GateVerdict::Execute),
            vec!["the runner-up is close", "Enter may place an order"],
            "a step the gate let through that now asks"
        );
        assert!(new_reasons(&GateVerdict::Execute, &seen).is_empty());
    }

    fn click(id: u32, on: &Observation) -> Executed {
        Executed::on(&Action::Click { id: ElementId(id) }, on)
    }

    #[test]
    fn the_fourth_same_action_on_the_same_element_in_a_row_ends_the_run() {
        let mut t = Termination::default();
        let here = page("http://shop/", 1, "button", "Apply");
        let other = page("http://shop/", 2, "button", "Reset");
        assert_eq!(t.executed(&click(1, &here)), None);
        assert_eq!(t.executed(&click(1, &here)), None);
        assert_eq!(
            t.executed(&click(2, &other)),
            None,
            "a different action resets the count"
        );
        assert_eq!(t.executed(&click(2, &other)), None);
        assert_eq!(t.executed(&click(2, &other)), None, "three in a row go on");
        assert_eq!(t.executed(&click(2, &other)), Some(RunStatus::Repeated));
    }

    #[test]
    fn the_same_id_on_renumbered_pages_is_never_a_repeat() {
        let mut t = Termination::default();
        for (n, name) in ["Phones", "Laptops", "Tablets", "Cameras", "Audio"]
            .iter()
            .enumerate()
        {
            let obs = page(&format!("http://shop/{n}"), 0, "link", name);
            assert_eq!(t.executed(&click(0, &obs)), None, "page {n}");
        }
    }

    #[test]
    fn the_same_element_under_new_ids_is_a_repeat() {
        let mut t = Termination::default();
        let statuses: Vec<_> = (0..4)
            .map(|id| t.executed(&click(id, &page("http://shop/", id, "button", "Apply"))))
            .collect();
        assert_eq!(statuses, [None, None, None, Some(RunStatus::Repeated)]);
    }

    #[test]
    fn three_unreadable_proposals_in_a_row_end_the_run() {
        let mut t = Termination::default();
        assert_eq!(t.unparseable(), None);
        assert_eq!(t.unparseable(), None);
        t.executed(&Executed::on(&Action::GoBack, &Observation::default()));
        assert_eq!(
            t.unparseable(),
            None,
            "a readable step in between resets it"
        );
        assert_eq!(t.unparseable(), None);
        assert_eq!(t.unparseable(), Some(RunStatus::ParseFailures));
    }

    #[test]
    fn exit_codes_follow_the_design() {
        assert_eq!(RunStatus::Stopped.exit_code(), 0);
        assert_eq!(RunStatus::MaxSteps.exit_code(), 1);
        assert_eq!(RunStatus::NeedsApproval.exit_code(), 1);
        assert_eq!(RunStatus::Error.exit_code(), 1);
    }
}
