//! One run of the loop as a value: [`Episode`] holds what lasts across steps
//! (the page, the task, the history, the termination counts, the usage) and
//! runs one step at a time. A step's phases return `ControlFlow`: going on
//! to the next phase, or leaving the step early ([`Cut`]) either for the
//! next step or for the end of the run ([`RunEnd`]). Every early exit is
//! built by one of the few methods below, so what each one reports (the
//! step's record, the summary's status and error) is said once.

use std::collections::BTreeMap;
use std::ops::ControlFlow::{self, Break, Continue};
use std::sync::Arc;
use std::time::Instant;

use super::error::{Replan, RunError};
use super::termination::Termination;
use super::{RunConfig, compare};
use crate::browser::{Browser, BrowserError, ObserveOptions};
use crate::domain::{Action, ActionEffects, DecidedBy, Executed, Observation};
use crate::llm::Png;
use crate::planner::decide::{Decider, Decision, DecisionPoint, HaltStatus, recommend, unvalued};
use crate::planner::event::Emitter;
use crate::planner::gate::{self, GateVerdict};
use crate::planner::report::{
    CandidateReport, LlmTotals, RunStatus, RunSummary, StepReport, StepTiming,
};
use crate::planner::roles::{CallRecord, Roles, StepContext};
use crate::planner::step::{PlanError, PlanEvent, StepPlan, plan_step};
use crate::planner::watch::EpisodeWatch;

/// Runs `config`'s task to a termination rule and says how it ended.
pub(super) async fn run_episode(
    browser: &dyn Browser,
    roles: &Roles,
    config: &RunConfig,
    decider: &mut dyn Decider,
    watch: &dyn EpisodeWatch,
    events: &Emitter,
    on_step: &mut (dyn FnMut(&StepReport) + Send),
) -> RunSummary {
    let parts = Parts {
        browser,
        roles,
        config,
        decider,
        watch,
        events,
        on_step,
    };
    let mut episode = match Episode::open(parts).await {
        Ok(episode) => episode,
        Err(end) => return end.summary(&Usage::default()),
    };
    let end = loop {
        if let Break(end) = episode.step().await {
            break end;
        }
    };
    end.summary(&episode.usage)
}

/// What the loop is given, borrowed for the run.
struct Parts<'a> {
    browser: &'a dyn Browser,
    roles: &'a Roles,
    config: &'a RunConfig,
    decider: &'a mut dyn Decider,
    watch: &'a dyn EpisodeWatch,
    events: &'a Emitter,
    /// Sees each step's record as the step ends.
    on_step: &'a mut (dyn FnMut(&StepReport) + Send),
}

/// How a run ended, as its summary says it.
#[derive(Debug)]
pub(super) struct RunEnd {
    status: RunStatus,
    /// The steps the run took (the step it ended in).
    steps: u32,
    answer: Option<String>,
    error: Option<RunError>,
}

impl RunEnd {
    fn new(status: RunStatus, steps: u32) -> RunEnd {
        RunEnd {
            status,
            steps,
            answer: None,
            error: None,
        }
    }

    fn failed(steps: u32, error: RunError) -> RunEnd {
        RunEnd {
            error: Some(error),
            ..RunEnd::new(RunStatus::Error, steps)
        }
    }

    /// The summary the journal stores: the error as the text it always had.
    fn summary(self, usage: &Usage) -> RunSummary {
        RunSummary {
            status: self.status,
            steps: self.steps,
            answer: self.answer,
            session: None,
            llm: usage.totals,
            llm_by_role: usage.by_role.clone(),
            blind_steps: usage.blind_steps,
            error: self.error.map(|e| e.to_string()),
        }
    }
}

/// How a step leaves off before its end.
#[derive(Debug)]
enum Cut {
    /// The step is over (its record sent); the loop goes on with the next.
    Next,
    /// The run is over.
    End(RunEnd),
}

/// A phase of a step: its result for the next phase, or where the step
/// leaves off.
type Phase<T> = ControlFlow<Cut, T>;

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

/// The run between its start and its end.
pub(super) struct Episode<'a> {
    /// What the loop was given.
    parts: Parts<'a>,
    /// The task as it stands (a person may edit it when skipping a step).
    task: String,
    /// The step [`Episode::step`] runs next.
    next: u32,
    /// The page the next step plans on, and what observing it took.
    current: Observation,
    observe_ms: u64,
    /// The executed actions, described as they were when they ran.
    history: Vec<String>,
    termination: Termination,
    usage: Usage,
}

/// A decision to execute, with what the gate saw before and sees now.
struct Chosen {
    action: Action,
    /// Acting without any value is acting on the prior.
    blind: bool,
    /// The action in its described form, its target as it was before acting.
    executed_as: Executed,
    /// The candidate it was, if the planner proposed it.
    index: Option<usize>,
}

impl<'a> Episode<'a> {
    /// Opens the start page and observes it for the first step. The start
    /// is held to the rules of `goto`: no local files, no browser pages.
    async fn open(parts: Parts<'a>) -> Result<Episode<'a>, RunEnd> {
        let Parts {
            browser,
            roles,
            config,
            events,
            ..
        } = parts;
        if let Some(reason) = gate::refused_start(&config.start_url) {
            return Err(RunEnd::failed(0, RunError::StartRefused { reason }));
        }
        if let Err(e) = browser.goto(&config.start_url).await {
            return Err(RunEnd::failed(0, RunError::Open(e)));
        }
        let (current, observe_ms) = observe(browser, roles, events, 1)
            .await
            .map_err(|e| RunEnd::failed(0, RunError::Observe(e)))?;
        Ok(Episode {
            parts,
            task: config.task.clone(),
            next: 1,
            current,
            observe_ms,
            history: Vec::new(),
            termination: Termination::default(),
            usage: Usage::default(),
        })
    }

    /// Runs the next step; `Break` when the run is over.
    async fn step(&mut self) -> ControlFlow<RunEnd> {
        let step = self.next;
        if step > self.parts.config.max_steps {
            return Break(out_of_steps(self.parts.watch, self.parts.config.max_steps).await);
        }
        self.next += 1;
        match self.run_step(step).await {
            Continue(()) | Break(Cut::Next) => Continue(()),
            Break(Cut::End(end)) => Break(end),
        }
    }

    async fn run_step(&mut self, step: u32) -> Phase<()> {
        if self.parts.watch.ended().await {
            return Break(Cut::End(RunEnd::new(RunStatus::EpisodeEnded, step - 1)));
        }
        let here = self.parts.events.at(step);
        let ctx = self.context();
        let plan_started = Instant::now();
        let planned = plan_step(
            self.parts.roles,
            &self.parts.config.settings,
            &ctx,
            here.clone(),
        )
        .await;
        let mut report = self.report(step, plan_started);
        let mut plan = self.planned(planned, &mut report)?;
        // What each candidate's action can trigger, read before anyone decides.
        let mut effects = Vec::with_capacity(plan.candidates.len());
        for c in &plan.candidates {
            effects.push(if c.refined_out {
                ActionEffects::default()
            } else {
                effects_of(self.parts.browser, &c.action).await
            });
        }
        let decision = self
            .decide(&here, &ctx, &mut plan, &effects, &mut report)
            .await;
        // Planning includes what the decider asked for (deeper simulation).
        report.timing_ms.plan = plan_started.elapsed().as_millis() as u64;
        report.add_calls(&plan.calls);
        self.usage.add(&plan.calls);
        report.candidates = plan.candidates.iter().map(CandidateReport::from).collect();
        here.emit(PlanEvent::Decision {
            step,
            decision: decision.clone(),
        });
        let chosen = self.carry_out(decision, &plan, &mut report).await?;
        let chosen = self
            .still_allowed(chosen, &plan, &effects, &mut report)
            .await?;
        if let Action::Stop { answer } = &chosen.action {
            report.executed = true;
            let end = RunEnd {
                answer: Some(answer.clone()),
                ..RunEnd::new(RunStatus::Stopped, step)
            };
            return Break(self.end(&report, end));
        }
        self.execute(&here, chosen, &plan, report).await
    }

    /// What the roles see this step.
    fn context(&self) -> StepContext {
        let screenshot = self
            .current
            .screenshot
            .as_ref()
            .map(|s| Png(Arc::new(s.png.clone())));
        StepContext {
            task: self.task.clone(),
            observation: Arc::new(self.current.clone()),
            screenshot,
            history: self.history.clone(),
            task_images: self.parts.config.task_images.clone(),
        }
    }

    /// The step's record as planning left it, before anything is decided.
    fn report(&self, step: u32, plan_started: Instant) -> StepReport {
        StepReport {
            step,
            url: self.current.url.clone(),
            candidates: Vec::new(),
            chosen: None,
            target: None,
            decided_by: None,
            gate: None,
            executed: false,
            error: None,
            timing_ms: StepTiming {
                observe: self.observe_ms,
                plan: plan_started.elapsed().as_millis() as u64,
                execute: 0,
            },
            comparison: None,
            llm: LlmTotals::default(),
            llm_by_role: BTreeMap::new(),
        }
    }

    /// The plan, unless planning failed (which ends the run) or nothing it
    /// proposed could be read (which ends the step, and the run once that
    /// has happened too often in a row).
    fn planned(
        &mut self,
        planned: Result<StepPlan, PlanError>,
        report: &mut StepReport,
    ) -> Phase<StepPlan> {
        let plan = match planned {
            Ok(plan) => plan,
            Err(e) => {
                // The failed call's requests were sent: they count.
                let failed: Vec<CallRecord> = e.call().cloned().into_iter().collect();
                report.add_calls(&failed);
                self.usage.add(&failed);
                return Break(self.fail(report, RunError::Plan(e)));
            }
        };
        if !plan.unparseable() {
            return Continue(plan);
        }
        report.add_calls(&plan.calls);
        self.usage.add(&plan.calls);
        let unreadable = RunError::Unreadable {
            samples: plan.samples,
        };
        report.error = Some(unreadable.to_string());
        (self.parts.on_step)(report);
        Break(match self.termination.unparseable() {
            Some(status) => Cut::End(RunEnd {
                error: Some(unreadable),
                ..RunEnd::new(status, report.step)
            }),
            None => Cut::Next,
        })
    }

    /// The gate's proposal, then the decider's answer.
    async fn decide(
        &mut self,
        here: &Emitter,
        ctx: &StepContext,
        plan: &mut StepPlan,
        effects: &[ActionEffects],
        report: &mut StepReport,
    ) -> Decision {
        let config = self.parts.config;
        let why_unvalued = unvalued(&plan.candidates, &config.settings);
        let proposed = recommend(
            &plan.candidates,
            plan.chosen,
            &self.current,
            effects,
            why_unvalued,
            &config.gate,
        );
        report.gate = proposed.as_ref().map(|p| p.verdict.clone());
        let calls_before = plan.calls.len();
        let decision = self
            .parts
            .decider
            .decide(DecisionPoint {
                step: report.step,
                ctx,
                plan,
                proposed,
                roles: self.parts.roles,
                settings: &config.settings,
                rules: &config.gate,
                effects,
                events: here,
            })
            .await;
        debug_assert!(plan.calls.len() >= calls_before);
        decision
    }

    /// What the decision asks for: an action to execute, or the step's end
    /// (skipped: plan again; halted: the run ends).
    async fn carry_out(
        &mut self,
        decision: Decision,
        plan: &StepPlan,
        report: &mut StepReport,
    ) -> Phase<Chosen> {
        let (action, decided_by) = match decision {
            Decision::Execute {
                action, decided_by, ..
            } => (action, decided_by),
            Decision::Skip { reason, task } => {
                if let Some(task) = task {
                    self.task = task;
                }
                return Break(self.replan(report, Replan::Skipped { reason }).await);
            }
            Decision::Halt { status, reason } => {
                if let Some((index, decided_by)) = plan.chosen {
                    report.chosen = Some(plan.candidates[index].action.clone());
                    report.decided_by = Some(decided_by);
                }
                let end = match status {
                    HaltStatus::NeedsApproval => RunEnd::new(RunStatus::NeedsApproval, report.step),
                    HaltStatus::Refused => {
                        RunEnd::failed(report.step, RunError::Refused { reason })
                    }
                    HaltStatus::Quit => RunEnd::new(RunStatus::Quit, report.step),
                };
                report.error = end.error.as_ref().map(ToString::to_string);
                return Break(self.end(report, end));
            }
        };
        // Acting without any value is acting on the prior (unless a person chose).
        let blind = decided_by != DecidedBy::Human
            && unvalued(&plan.candidates, &self.parts.config.settings).is_some();
        let decided_by = if blind { DecidedBy::Prior } else { decided_by };
        report.chosen = Some(action.clone());
        // The target as it is now, before the action changes the page.
        let executed_as = Executed::on(&action, &self.current);
        report.target = executed_as.target.clone();
        report.decided_by = Some(decided_by);
        let index = plan.candidates.iter().position(|c| c.action == action);
        Continue(Chosen {
            action,
            blind,
            executed_as,
            index,
        })
    }

    /// Whatever was decided, and by whom, passes the gate on the page as it
    /// is now: a person's pick too, since policy refusals hold for everyone.
    /// The page may have changed while the decider thought (a timer opened
    /// a dialog, focus moved to "Place order"): a risk that was not in front
    /// of whoever decided sends the step back to planning, never through.
    async fn still_allowed(
        &mut self,
        chosen: Chosen,
        plan: &StepPlan,
        effects: &[ActionEffects],
        report: &mut StepReport,
    ) -> Phase<Chosen> {
        let config = self.parts.config;
        let now = effects_of(self.parts.browser, &chosen.action).await;
        let assess = |effects: &ActionEffects| {
            gate::assess(
                &chosen.action,
                &self.current,
                Some(effects),
                &plan.candidates,
                chosen.index,
                &config.gate,
            )
        };
        let verdict = assess(&now);
        if let GateVerdict::Refuse { reason } = &verdict {
            let reason = reason.clone();
            report.gate = Some(verdict);
            return Break(self.fail(report, RunError::GateRefused { reason }));
        }
        let risen = chosen
            .index
            .and_then(|i| effects.get(i))
            .map(|before| new_reasons(&verdict, &assess(before)))
            .unwrap_or_default();
        if risen.is_empty() {
            return Continue(chosen);
        }
        report.gate = Some(verdict);
        Break(self.replan(report, Replan::PageChanged { risen }).await)
    }

    /// Executes the action, observes the page that follows and compares it
    /// with the prediction; the step ends here.
    async fn execute(
        &mut self,
        here: &Emitter,
        chosen: Chosen,
        plan: &StepPlan,
        mut report: StepReport,
    ) -> Phase<()> {
        let Chosen {
            action,
            blind,
            executed_as,
            index,
        } = chosen;
        let started = Instant::now();
        let executed = self.parts.browser.execute(&action).await;
        report.timing_ms.execute = started.elapsed().as_millis() as u64;
        here.emit(PlanEvent::Executed {
            action: action.clone(),
            error: executed.as_ref().err().map(ToString::to_string),
        });
        match executed {
            Ok(_) => {
                report.executed = true;
                self.history.push(executed_as.to_string());
                if blind {
                    self.usage.blind_steps += 1;
                }
            }
            // A failed action fails the step, not the run: the page that
            // is there now is planned on next.
            Err(e) => report.error = Some(RunError::Execute(e).to_string()),
        }
        let next = match observe(
            self.parts.browser,
            self.parts.roles,
            self.parts.events,
            report.step + 1,
        )
        .await
        {
            Ok((next, ms)) => {
                self.observe_ms = ms;
                next
            }
            Err(e) => return Break(self.fail(&mut report, RunError::Observe(e))),
        };
        if report.executed {
            let candidate = index.map(|i| &plan.candidates[i]);
            let comparison = compare(candidate, &self.current, &next);
            here.emit(PlanEvent::Compared {
                comparison: comparison.clone(),
            });
            report.comparison = Some(comparison);
        }
        (self.parts.on_step)(&report);
        self.current = next;
        if report.executed
            && let Some(status) = self.termination.executed(&executed_as)
        {
            return Break(Cut::End(RunEnd::new(status, report.step)));
        }
        Continue(())
    }

    /// Ends the step with its record and the run with `end`.
    fn end(&mut self, report: &StepReport, end: RunEnd) -> Cut {
        (self.parts.on_step)(report);
        Cut::End(end)
    }

    /// Ends the step and the run on `error`, which both records say.
    fn fail(&mut self, report: &mut StepReport, error: RunError) -> Cut {
        report.error = Some(error.to_string());
        let end = RunEnd::failed(report.step, error);
        self.end(report, end)
    }

    /// Ends the step having executed nothing, and observes the page the
    /// next step (numbered one on, as every step is) plans on.
    async fn replan(&mut self, report: &mut StepReport, why: Replan) -> Cut {
        report.error = Some(why.to_string());
        (self.parts.on_step)(report);
        match observe(
            self.parts.browser,
            self.parts.roles,
            self.parts.events,
            report.step + 1,
        )
        .await
        {
            Ok((page, ms)) => {
                (self.current, self.observe_ms) = (page, ms);
                Cut::Next
            }
            Err(e) => Cut::End(RunEnd::failed(report.step, RunError::Observe(e))),
        }
    }
}

/// After the last step: its action may have been the one that ended the
/// episode. (Not a method: a future holding `&Episode` would need the
/// decider to be `Sync`.)
async fn out_of_steps(watch: &dyn EpisodeWatch, max_steps: u32) -> RunEnd {
    let status = if watch.ended().await {
        RunStatus::EpisodeEnded
    } else {
        RunStatus::MaxSteps
    };
    RunEnd::new(status, max_steps)
}

/// Observes the page that `step` plans on and says so, with how long it took.
async fn observe(
    browser: &dyn Browser,
    roles: &Roles,
    events: &Emitter,
    step: u32,
) -> Result<(Observation, u64), BrowserError> {
    let started = Instant::now();
    // The marked screenshot costs a second capture: only when a role reads it.
    let options = ObserveOptions {
        screenshot: true,
        som: roles.som,
    };
    let (obs, _) = browser.observe(options).await?;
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

#[cfg(test)]
mod tests;
