//! Re-running the planner on a session's recorded pages with other models
//! with no browser: the recorded observation and screenshot of each
//! step, the recorded history before it.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::reader::Session;
use crate::domain::{Action, DecidedBy};
use crate::llm::Png;
use crate::planner::decide::Decision;
use crate::planner::{Roles, Settings, StepContext, plan_step};

/// One step's recorded choice next to the new one.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Resimulated {
    pub step: u32,
    pub recorded: Option<Action>,
    pub resimulated: Option<Action>,
    pub decided_by: Option<DecidedBy>,
    pub value: Option<f64>,
    pub differs: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct ResimulationSummary {
    pub steps: usize,
    pub same: usize,
    pub differ: usize,
    pub errors: usize,
}

/// Plans every recorded step again; `on_step` sees each result as it comes.
pub async fn resimulate(
    session: &Session,
    roles: &Roles,
    settings: &Settings,
    mut on_step: impl FnMut(&Resimulated),
) -> (Vec<Resimulated>, ResimulationSummary) {
    let mut task = session.meta.task.clone();
    let mut out = Vec::new();
    let mut summary = ResimulationSummary::default();
    for view in session.steps() {
        let Some(obs) = view.observation() else {
            continue;
        };
        let screenshot = view
            .shot()
            .and_then(|p| session.read_shot(p).ok())
            .map(|png| Png(Arc::new(png)));
        // A role that plans on marks gets them again where the run kept them.
        let mut observation = obs.clone();
        observation.som_screenshot = view
            .som_shot()
            .and_then(|p| session.read_shot(p).ok())
            .map(|png| crate::domain::Screenshot { png });
        let ctx = StepContext {
            task: task.clone(),
            observation: Arc::new(observation),
            screenshot,
            history: view.history(),
            // A session does not record the task's images.
            task_images: Arc::default(),
        };
        let recorded = view.report().and_then(|r| r.chosen.clone());
        let mut result = Resimulated {
            step: view.step,
            recorded,
            resimulated: None,
            decided_by: None,
            value: None,
            differs: false,
            error: None,
        };
        match plan_step(roles, settings, &ctx, crate::planner::Emitter::none()).await {
            Ok(plan) => {
                if let Some((i, by)) = plan.chosen {
                    result.resimulated = Some(plan.candidates[i].action.clone());
                    result.decided_by = Some(by);
                    result.value = plan.candidates[i].value();
                }
            }
            Err(e) => result.error = Some(e.to_string()),
        }
        result.differs = result.recorded != result.resimulated;
        summary.steps += 1;
        if result.error.is_some() {
            summary.errors += 1;
        } else if result.differs {
            summary.differ += 1;
        } else {
            summary.same += 1;
        }
        // A person's new task holds for the steps after it.
        if let Some(Decision::Skip { task: Some(t), .. }) = view.decision() {
            task = t.clone();
        }
        on_step(&result);
        out.push(result);
    }
    (out, summary)
}
