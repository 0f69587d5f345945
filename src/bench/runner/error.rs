//! Why a bench could not start, or why one of its runs could not be carried out.
//!
//! The messages are the ones a person reads on stderr or in a report's `error`: a
//! wrapped library error shows through unchanged, and a step of the runner that adds
//! context keeps the cause as its source, so [`chain`] prints the whole story on one line.

use std::path::PathBuf;

use crate::bench::SuiteKind;
use crate::bench::mind2web::Mind2WebError;
use crate::bench::miniwob::MiniwobError;
use crate::bench::report::ReportError;
use crate::bench::webarena::LoadError;
use crate::bench::{SelfCheckError, SuiteError};
use crate::browser::BrowserError;
use crate::browser::storage::StorageError;
use crate::planner::tree::TreeError;
use crate::sandbox::SandboxError;
use crate::session::SessionError;

use super::images::ImageError;

#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    #[error(
        "`{0}` is not a planner; choose from dreamer, reactive, reactive-vote, rerank, no-refine, tree"
    )]
    NotAPlanner(String),
    /// The selection left nothing: `units` names what was selected, `check` where to look.
    #[error("no {units} to run (check {check})")]
    NothingSelected {
        units: &'static str,
        check: &'static str,
    },
    /// Tree search cannot run on this suite; the text says why and what to do.
    #[error("{0}")]
    TreeUnfit(&'static str),
    #[error("the task comes with input images and tree search does not show them to its roles yet")]
    TreeWithImages,
    #[error("{0} is not WebArena or VisualWebArena")]
    NotWebArena(SuiteKind),

    #[error("cannot save the session under {} (choose another folder with --session-dir)", parent.display())]
    SessionPlace {
        parent: PathBuf,
        source: SessionError,
    },
    #[error("the run recorded no session to judge")]
    NoSession,
    /// The recorded run could not be read back for the judge (the cause is in the text).
    #[error("reading the session {}: {reason}", dir.display())]
    RecordedUnreadable { dir: PathBuf, reason: String },

    #[error("resetting the site answered {0}")]
    ResetAnswered(reqwest::StatusCode),
    #[error("the site's /__state is not JSON")]
    StateNotJson(#[source] serde_json::Error),
    #[error("the task needs a reset and no --reset-command was given")]
    NoResetCommand,
    #[error("cannot run the reset command `{command}`")]
    ResetUnstarted {
        command: String,
        source: std::io::Error,
    },
    #[error("the reset command `{command}` failed ({status}): {stderr}")]
    ResetFailed {
        command: String,
        status: std::process::ExitStatus,
        stderr: String,
    },
    /// The page never started its MiniWoB++ episode (the reason is the page's or the wait's).
    #[error("{url}: {reason}")]
    EpisodeUnstarted { url: String, reason: String },
    /// The shop's admin API client could not be made (bad account or URL).
    #[error("{0}")]
    ShopApi(String),
    #[error("a bench worker stopped")]
    Worker(#[source] tokio::task::JoinError),

    #[error(transparent)]
    Suite(#[from] SuiteError),
    #[error(transparent)]
    Miniwob(#[from] MiniwobError),
    #[error(transparent)]
    Mind2Web(#[from] Mind2WebError),
    #[error(transparent)]
    WebArena(#[from] LoadError),
    #[error(transparent)]
    Report(#[from] ReportError),
    #[error(transparent)]
    Browser(#[from] BrowserError),
    #[error(transparent)]
    Sandbox(#[from] SandboxError),
    #[error(transparent)]
    Session(#[from] SessionError),
    #[error(transparent)]
    Http(#[from] SelfCheckError),
    #[error(transparent)]
    Tree(#[from] TreeError),
    #[error(transparent)]
    Storage(#[from] StorageError),
    #[error(transparent)]
    Images(#[from] ImageError),
    /// The MiniWoB++ page server could not start.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// An error and its causes on one line, `outer: cause: cause`, as a report's `error`
/// field and the command line show them.
pub fn chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chain_names_the_step_then_its_cause() {
        let e = RunnerError::ResetUnstarted {
            command: "reset-sites".into(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        };
        assert_eq!(
            chain(&e),
            "cannot run the reset command `reset-sites`: no such file"
        );
    }

    #[test]
    fn a_wrapped_error_shows_through_without_repeating_itself() {
        let e = RunnerError::from(std::io::Error::other("address in use"));
        assert_eq!(chain(&e), "address in use");
    }
}
