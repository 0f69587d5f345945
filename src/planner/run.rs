//! The agent loop: observe, plan, let the decider choose (the gate when no
//! person is there), execute, compare the prediction with what happened,
//! until a termination rule ends it (ARCHITECTURE.md, The run loop around the step).
//! The entry points are here; the loop itself is `episode::Episode`, one
//! step at a time, failing with a typed [`RunError`].

use super::decide::{Decider, GateDecider};
use super::event::Emitter;
use super::gate::GateRules;
use super::roles::Roles;
use super::step::{PlanEvent, Settings};
use super::watch::{EpisodeWatch, Unwatched};
use crate::browser::Browser;
use crate::domain::diff::{diff, unsupported_claims};
use crate::domain::{Candidate, Observation};
use crate::llm::Png;

mod episode;
mod error;
mod termination;

pub use error::{Replan, RunError};

pub use super::report::{
    CandidateReport, Comparison, LlmTotals, RunStatus, RunSummary, StepReport, StepTiming,
    TrajectoryReport,
};

#[derive(Debug, Clone)]
pub struct RunConfig {
    pub task: String,
    pub start_url: String,
    pub settings: Settings,
    pub gate: GateRules,
    pub max_steps: u32,
    /// The images the task comes with, handed to every step's roles.
    pub task_images: std::sync::Arc<[Png]>,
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
    let summary = episode::run_episode(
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

    #[test]
    fn exit_codes_follow_the_design() {
        assert_eq!(RunStatus::Stopped.exit_code(), 0);
        assert_eq!(RunStatus::MaxSteps.exit_code(), 1);
        assert_eq!(RunStatus::NeedsApproval.exit_code(), 1);
        assert_eq!(RunStatus::Error.exit_code(), 1);
    }
}
