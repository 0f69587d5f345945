//! Sessions (ARCHITECTURE.md, Invariants): every run is journaled as it happens, and a journal
//! can be read back, replayed, re-simulated and exported.
//!
//! A session is a folder `<start time>-<slug>/` holding
//! - `session.json`: [`SessionMeta`] (format version, task, start URL,
//!   planner settings, model ids, browser version; never a secret);
//! - `events.jsonl`: one [`PlanEvent`](crate::planner::PlanEvent) per line,
//!   numbered, appended and handed to the OS as it happens, so a crash or a
//!   `kill -9` loses at most the line being written;
//! - `shots/<n>.png`: the screenshot of the `observed` event numbered `n`.
//!
//! The [`Recorder`] writes it (the run loop and the inspector feed it the same
//! event stream); [`Session::open`] reads it back and accepts a truncated last
//! line, reporting it. Secrets never reach the disk: see [`mask`].

pub mod html;
pub mod intrinsic;
pub mod journal;
pub mod judged;
pub mod judged_html;
pub mod judged_live;
pub mod judged_replay;
pub mod mask;
pub mod meta;
pub mod reader;
pub mod resimulate;
pub mod scorecard;
pub mod scorecard_html;
pub mod training;
pub mod tree_html;

use std::path::PathBuf;

pub use journal::{Recorder, session_folder_name, spawn_recorder, spawn_recorder_then};
pub use meta::{FORMAT_VERSION, ModelIds, SessionMeta, SessionSettings};
pub use reader::{Entry, Session, StepView, Truncation};

/// What can go wrong reading or writing a session. Every message names the
/// path and says what to do.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("no session at {0}: the folder does not exist")]
    NotFound(PathBuf),
    #[error(
        "{0} is not a session: it has no session.json (give the folder a run printed as `session`)"
    )]
    NotASession(PathBuf),
    #[error("{path} is corrupt: {reason}")]
    Corrupt { path: PathBuf, reason: String },
    #[error(
        "{path} has session format {found}, this dreamscope reads formats 1 to {supported}: use a dreamscope that matches the session"
    )]
    UnknownVersion {
        path: PathBuf,
        found: u64,
        supported: u32,
    },
    #[error("{path} already exists: refusing to overwrite it")]
    Exists { path: PathBuf },
    #[error("cannot {action} {path}: {source}")]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot encode an event for the journal: {0}")]
    Encode(#[from] serde_json::Error),
}

impl SessionError {
    pub(crate) fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
    ) -> impl FnOnce(std::io::Error) -> SessionError {
        let path = path.into();
        move |source| SessionError::Io {
            action,
            path,
            source,
        }
    }
}
