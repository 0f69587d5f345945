//! A bench run's session: what it records before the first event, the recorder the run
//! streams into, and tree search recorded the same way.

use std::path::{Path, PathBuf};

use tokio::task::JoinHandle;

use crate::browser::Browser;
use crate::planner::event::{Emitter, PlanEvent};
use crate::planner::gate::{Autonomy, GateRules};
use crate::planner::run::RunConfig;
use crate::planner::tree::{Resettable, TreeOutcome, TreeSettings, TreeTask, tree_run};
use crate::planner::{PlannerKind, Roles, Settings};
use crate::session::mask::Masker;
use crate::session::meta::utc_stamps;
use crate::session::{FORMAT_VERSION, Recorder, SessionError, SessionMeta};

use super::{Progress, RunnerError};

/// What the session records about a run before its first event.
pub async fn session_meta(
    autonomy: Autonomy,
    config: &RunConfig,
    roles: &Roles,
    browser: &dyn Browser,
) -> SessionMeta {
    SessionMeta {
        format: FORMAT_VERSION,
        dreamscope: env!("CARGO_PKG_VERSION").into(),
        created: utc_stamps(std::time::SystemTime::now()).0,
        task: config.task.clone(),
        start_url: config.start_url.clone(),
        settings: config.settings.into(),
        max_steps: config.max_steps,
        autonomy: format!("{autonomy:?}").to_lowercase(),
        models: (&roles.describe).into(),
        offline: roles.describe.any_offline(),
        browser: browser.version().await.ok(),
        note: None,
    }
}

/// What the session records about a tree-search run before its first event (`tree`
/// says its autonomy and allowed domains).
pub async fn tree_session_meta(
    tree: &TreeTask,
    start_url: &str,
    settings: &TreeSettings,
    roles: &Roles,
    browser: &dyn Browser,
) -> SessionMeta {
    let config = RunConfig {
        task: tree.intent.clone(),
        start_url: start_url.to_string(),
        settings: Settings {
            planner: PlannerKind::Tree,
            candidates: settings.branching,
            sims: 0,
            samples: settings.value_samples,
            horizon: 0,
            ..Settings::default()
        },
        gate: GateRules::for_start(tree.autonomy, start_url, &tree.allowed_domains),
        max_steps: settings.max_steps as u32,
        task_images: Default::default(),
    };
    session_meta(tree.autonomy, &config, roles, browser).await
}

/// The recorder's task: it ends when every emitter of the run is dropped.
pub type RecorderTask = JoinHandle<Result<Recorder, SessionError>>;

/// A session being recorded: its folder, where the run's events go, and the recorder.
pub struct Recording {
    pub dir: PathBuf,
    pub events: Emitter,
    pub recorder: RecorderTask,
}

/// Creates the run's session under `parent` and starts recording; `then` sees each event
/// once it is on disk.
pub fn start(
    parent: &Path,
    meta: &SessionMeta,
    masker: Masker,
    then: impl FnMut(&PlanEvent) + Send + 'static,
) -> Result<Recording, RunnerError> {
    let recorder =
        Recorder::create_in(parent, meta, masker).map_err(|source| RunnerError::SessionPlace {
            parent: parent.to_path_buf(),
            source,
        })?;
    let dir = recorder.dir().to_path_buf();
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    Ok(Recording {
        dir,
        events: Emitter::new(tx),
        recorder: crate::session::spawn_recorder_then(recorder, rx, then),
    })
}

/// Waits for the recorder to write what the run sent. A failure is told to `progress`
/// and the run's result stands: the run happened, only its record is short.
pub async fn finish(recorder: RecorderTask, progress: &dyn Progress) {
    match recorder.await {
        Ok(Ok(_)) => {}
        Ok(Err(e)) => progress.note(&format!("the session is incomplete: {e}")),
        Err(e) => progress.note(&format!("the session recorder stopped: {e}")),
    }
}

/// Where a recorded run's session goes: a new folder under `parent`.
pub struct SessionPlace<'a> {
    pub parent: &'a Path,
    pub meta: &'a SessionMeta,
    pub masker: Masker,
}

/// Runs the search on `site` as a session: every search event and model call is
/// journaled, and the run's summary ends it. `then` sees each event once it is on disk.
pub async fn recorded_tree(
    place: SessionPlace<'_>,
    site: &dyn Resettable,
    roles: &Roles,
    task: &TreeTask,
    settings: TreeSettings,
    then: impl FnMut(&PlanEvent) + Send + 'static,
    progress: &dyn Progress,
) -> Result<(TreeOutcome, PathBuf), RunnerError> {
    let Recording {
        dir,
        events,
        recorder,
    } = start(place.parent, place.meta, place.masker, then)?;
    let outcome = tree_run(site, roles, task, settings, events.clone()).await;
    let mut summary = outcome.summary();
    summary.session = Some(dir.display().to_string());
    // The run's end belongs to the step it ended in (0: before any).
    events
        .at(outcome.steps)
        .emit(PlanEvent::RunEnded { summary });
    drop(events);
    finish(recorder, progress).await;
    Ok((outcome, dir))
}
