//! The journal writer: one numbered event per line, screenshots beside it.

use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tokio::sync::mpsc::UnboundedReceiver;
use tokio::task::JoinHandle;

use super::SessionError;
use super::mask::Masker;
use super::meta::SessionMeta;
use crate::planner::{PlanEvent, StepEvent};

pub const META_FILE: &str = "session.json";
pub const EVENTS_FILE: &str = "events.jsonl";
pub const SHOTS_DIR: &str = "shots";

/// One line of `events.jsonl` as written.
#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct Line<E> {
    /// 1, 2, 3, ... in the order the events happened.
    pub n: u64,
    /// Milliseconds since the session started.
    pub t_ms: u64,
    /// The step the event belongs to, as its emitter stamped it. Absent in
    /// journals written before events were stamped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<u32>,
    /// `shots/<n>.png`, for an `observed` event with a screenshot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shot: Option<String>,
    /// `shots/<n>.som.png`: the same page with Set-of-Mark boxes and ids, when
    /// a role planned on that.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub som_shot: Option<String>,
    pub event: E,
}

/// `<start time>-<slug>`: sorts by time, and says what the run was about.
pub fn session_folder_name(started: std::time::SystemTime, task: &str) -> String {
    let (_, stamp) = super::meta::utc_stamps(started);
    let mut slug = String::new();
    for c in task.chars() {
        if c.is_ascii_alphanumeric() {
            slug.push(c.to_ascii_lowercase());
        } else if !slug.ends_with('-') && !slug.is_empty() {
            slug.push('-');
        }
        if slug.len() >= 40 {
            break;
        }
    }
    let slug = slug.trim_end_matches('-');
    if slug.is_empty() {
        stamp
    } else {
        format!("{stamp}-{slug}")
    }
}

/// Writes a session as its events happen.
///
/// Each line goes to the OS in one `write` as soon as the event is recorded
/// (no user-space buffer), so a killed process leaves every recorded event
/// on disk; at most a line being written is cut short, and the reader
/// accepts that.
pub struct Recorder {
    dir: PathBuf,
    events: File,
    n: u64,
    started: Instant,
    masker: Masker,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("dir", &self.dir)
            .field("n", &self.n)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Creates the session folder `dir` (which must not exist yet; its parent
    /// is created) and writes `session.json`.
    pub fn create(dir: &Path, meta: &SessionMeta) -> Result<Recorder, SessionError> {
        Recorder::create_with(dir, meta, Masker::new())
    }

    /// As [`Recorder::create`], with a masker that already knows secrets
    /// (the API keys of the run's models).
    pub fn create_with(
        dir: &Path,
        meta: &SessionMeta,
        masker: Masker,
    ) -> Result<Recorder, SessionError> {
        if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(SessionError::io("create", parent))?;
        }
        std::fs::create_dir(dir).map_err(|e| {
            if e.kind() == std::io::ErrorKind::AlreadyExists {
                SessionError::Exists { path: dir.into() }
            } else {
                SessionError::io("create", dir)(e)
            }
        })?;
        let shots = dir.join(SHOTS_DIR);
        std::fs::create_dir(&shots).map_err(SessionError::io("create", &shots))?;
        let mut value = serde_json::to_value(meta)?;
        masker.scrub_value(&mut value);
        let mut text = serde_json::to_string_pretty(&value)?;
        text.push('\n');
        let meta_path = dir.join(META_FILE);
        std::fs::write(&meta_path, text).map_err(SessionError::io("write", &meta_path))?;
        let events_path = dir.join(EVENTS_FILE);
        let events = OpenOptions::new()
            .create_new(true)
            .append(true)
            .open(&events_path)
            .map_err(SessionError::io("create", &events_path))?;
        Ok(Recorder {
            dir: dir.into(),
            events,
            n: 0,
            started: Instant::now(),
            masker,
        })
    }

    /// Creates `<parent>/<start time>-<slug>`, with `-2`, `-3`, ... when two
    /// runs start in the same second.
    pub fn create_in(
        parent: &Path,
        meta: &SessionMeta,
        masker: Masker,
    ) -> Result<Recorder, SessionError> {
        let name = session_folder_name(std::time::SystemTime::now(), &meta.task);
        for k in 1..100 {
            let dir = if k == 1 {
                parent.join(&name)
            } else {
                parent.join(format!("{name}-{k}"))
            };
            // Every try gets the run's own masker (a clone shares what it
            // knows): a fresh one would not know the run's keys.
            match Recorder::create_with(&dir, meta, masker.clone()) {
                // Nothing was written; try the next name.
                Err(SessionError::Exists { .. }) => continue,
                other => return other,
            }
        }
        Err(SessionError::Exists {
            path: parent.join(name),
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Events recorded so far.
    pub fn len(&self) -> u64 {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Appends one event (and its screenshot); returns its number.
    pub fn record(&mut self, stamped: &StepEvent) -> Result<u64, SessionError> {
        self.record_at(stamped.step, &stamped.event)
    }

    /// Appends `event` as step `step`'s (and its screenshot); returns its
    /// number.
    pub fn record_at(&mut self, step: u32, event: &PlanEvent) -> Result<u64, SessionError> {
        let n = self.n + 1;
        let mut value = serde_json::to_value(event)?;
        let mut shot = None;
        let mut som_shot = None;
        if let PlanEvent::Observed { observation, step } = event {
            if let Some(obs) = value.get_mut("observation") {
                self.masker.observe(*step, obs);
            }
            if let Some(png) = observation
                .screenshot
                .as_ref()
                .filter(|s| !s.png.is_empty())
            {
                let rel = format!("{SHOTS_DIR}/{n}.png");
                let path = self.dir.join(&rel);
                // The picture is on disk before the line that names it.
                std::fs::write(&path, &png.png).map_err(SessionError::io("write", &path))?;
                shot = Some(rel);
            }
            if let Some(png) = observation
                .som_screenshot
                .as_ref()
                .filter(|s| !s.png.is_empty())
            {
                let rel = format!("{SHOTS_DIR}/{n}.som.png");
                let path = self.dir.join(&rel);
                std::fs::write(&path, &png.png).map_err(SessionError::io("write", &path))?;
                som_shot = Some(rel);
            }
        }
        if let PlanEvent::Executed {
            action,
            error: None,
        } = event
        {
            self.masker.executed(action);
        }
        self.masker.scrub_value(&mut value);
        let line = Line {
            n,
            t_ms: self.started.elapsed().as_millis() as u64,
            step: Some(step),
            shot,
            som_shot,
            event: value,
        };
        let mut text = serde_json::to_string(&line)?;
        text.push('\n');
        let path = &self.dir;
        (&self.events)
            .write_all(text.as_bytes())
            .map_err(SessionError::io("append to the journal in", path))?;
        self.n = n;
        Ok(n)
    }
}

/// Records every event `rx` yields until its senders are gone, on a blocking
/// thread (file writes). Ends with the recorder, or the first error (later
/// events are then dropped, and the run goes on).
pub fn spawn_recorder(
    recorder: Recorder,
    rx: UnboundedReceiver<StepEvent>,
) -> JoinHandle<Result<Recorder, SessionError>> {
    spawn_recorder_then(recorder, rx, |_| {})
}

/// [`spawn_recorder`], calling `then` with each event once it is on disk
/// (or, after a recording error, as it arrives): whatever `then` reports,
/// such as a step line on stdout, is never ahead of the journal. `then` sees
/// the event masked as the journal holds it, so what it prints is what a
/// replay of the journal prints.
pub fn spawn_recorder_then(
    mut recorder: Recorder,
    mut rx: UnboundedReceiver<StepEvent>,
    mut then: impl FnMut(&PlanEvent) + Send + 'static,
) -> JoinHandle<Result<Recorder, SessionError>> {
    tokio::task::spawn_blocking(move || {
        let mut failed = None;
        while let Some(event) = rx.blocking_recv() {
            if failed.is_none()
                && let Err(e) = recorder.record(&event)
            {
                tracing::error!(error = %e, "session recording stopped");
                failed = Some(e);
            }
            then(&recorder.masker.mask_event(&event.event));
        }
        match failed {
            Some(e) => Err(e),
            None => Ok(recorder),
        }
    })
}
