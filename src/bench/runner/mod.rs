//! Running a bench: every selected task of a suite under every chosen planner, each run
//! in a fresh browser and recorded as a session, judged by the suite's evaluators, one
//! report entry per run.
//!
//! The command line reads the flags and the models and prints; everything between (which
//! units run, how many at once, what one run does, what its entry says) is here, where it
//! can be tested and reused. One module per suite kind: [`sandbox`] (the dreamscope suites
//! on the built-in sites), [`miniwob`], [`webarena`], [`mind2web`]; what they share is
//! [`drive`] (one planner on one task), [`pool`] (units `jobs` at a time), [`select`] and
//! [`record`] (the run's session).

pub mod drive;
mod error;
pub mod images;
pub mod mind2web;
pub mod miniwob;
pub mod pool;
mod progress;
pub mod record;
pub mod sandbox;
pub mod select;
#[cfg(test)]
mod testing;
pub mod webarena;

use std::path::PathBuf;
use std::sync::Arc;

pub use drive::{Driven, drive, drive_tree, drive_with};
pub use error::{RunnerError, chain};
pub use progress::{Progress, Quiet};
pub use select::Selection;

use crate::bench::report::{BenchReport, REPORT_FORMAT, TaskResult};
use crate::browser::BrowserOptions;
use crate::llm::Png;
use crate::planner::tree::TreeSettings;
use crate::planner::{PlannerKind, Roles};
use crate::session::mask::Masker;

/// A planner of the bench: one of the run's, or tree search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Planner {
    Run(PlannerKind),
    Tree,
}

impl Planner {
    /// `tree` or a run planner's name.
    pub fn parse(text: &str) -> Result<Planner, RunnerError> {
        if text == "tree" {
            return Ok(Planner::Tree);
        }
        PlannerKind::from_name(text)
            .map(Planner::Run)
            .ok_or_else(|| RunnerError::NotAPlanner(text.to_string()))
    }

    pub fn name(self) -> &'static str {
        match self {
            Planner::Run(kind) => kind.as_str(),
            Planner::Tree => "tree",
        }
    }
}

/// How each run plans and where its session goes, the same for every run of a bench.
#[derive(Debug, Clone)]
pub struct RunSettings {
    pub max_steps: u32,
    pub candidates: u32,
    pub sims: u32,
    pub samples: u32,
    pub horizon: u32,
    /// The search's shape when the planner is tree search.
    pub tree: TreeSettings,
    /// Each run's session goes under `<session_dir>/<planner>`.
    pub session_dir: PathBuf,
}

/// What every run of a bench shares, whatever the suite's kind.
pub struct Bench {
    pub roles: Roles,
    /// The process's masker; each run's session gets its own copy ([`Masker::for_run`]).
    pub masker: Masker,
    pub options: BrowserOptions,
    pub settings: RunSettings,
    pub planners: Vec<Planner>,
    /// Runs at once, each with its own browser.
    pub jobs: usize,
}

impl Bench {
    /// What the bench is about to do: `3 tasks x 2 planners = 6 runs, 2 at a time`.
    fn runs_note(&self, tasks: usize, runs: usize) -> String {
        format!(
            "{tasks} tasks x {} planners = {runs} runs, {} at a time",
            self.planners.len(),
            self.jobs
        )
    }
}

/// One task as [`drive`] runs it, whatever suite it came from.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub id: String,
    pub site: String,
    pub kind: String,
    pub intent: String,
    pub start_url: String,
    /// The images the task comes with, for the roles that see.
    pub images: Arc<[Png]>,
}

/// A result with nothing measured yet.
pub fn blank(run: &RunSpec, planner: Planner) -> TaskResult {
    TaskResult {
        task: run.id.clone(),
        site: run.site.clone(),
        kind: run.kind.clone(),
        planner: planner.name().into(),
        pass: false,
        reason: String::new(),
        status: String::new(),
        steps: 0,
        wall_ms: 0,
        requests: 0,
        input_tokens: 0,
        output_tokens: 0,
        cost_usd: 0.0,
        session: None,
        error: None,
        suite: None,
        episode: None,
        seed: None,
        reward: None,
        search: None,
    }
}

/// The entry of a run that could not be carried out, saying why; a bench goes on past it.
pub fn failed(run: &RunSpec, planner: Planner, error: String) -> TaskResult {
    TaskResult {
        reason: "the run could not be carried out".into(),
        status: "error".into(),
        error: Some(error),
        ..blank(run, planner)
    }
}

/// The bench's report: its entries by task, then planner (the order runs end in depends
/// on timing; the report's must not), with the models that ran them and the shard.
pub fn report(mut results: Vec<TaskResult>, models: String, shard: Option<String>) -> BenchReport {
    results.sort_by(|a, b| (&a.task, &a.planner).cmp(&(&b.task, &b.planner)));
    BenchReport {
        format: REPORT_FORMAT,
        models,
        shard,
        tasks: results,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(id: &str) -> RunSpec {
        RunSpec {
            id: id.into(),
            site: "forum".into(),
            kind: "state".into(),
            intent: "upvote".into(),
            start_url: "http://127.0.0.1:1/".into(),
            images: Arc::from([]),
        }
    }

    #[test]
    fn every_planner_name_parses_back_and_an_unknown_one_lists_the_choices() {
        for name in [
            "dreamer",
            "reactive",
            "reactive-vote",
            "rerank",
            "no-refine",
            "tree",
        ] {
            assert_eq!(Planner::parse(name).unwrap().name(), name);
        }
        let err = Planner::parse("dremer").unwrap_err();
        assert_eq!(
            err.to_string(),
            "`dremer` is not a planner; choose from dreamer, reactive, reactive-vote, rerank, no-refine, tree"
        );
    }

    #[test]
    fn a_failed_entry_says_the_run_could_not_be_carried_out_and_why() {
        let r = failed(&spec("forum-3"), Planner::Tree, "no browser".into());
        assert_eq!(
            (
                r.task.as_str(),
                r.site.as_str(),
                r.kind.as_str(),
                r.planner.as_str()
            ),
            ("forum-3", "forum", "state", "tree")
        );
        assert!(!r.pass);
        assert_eq!(r.status, "error");
        assert_eq!(r.reason, "the run could not be carried out");
        assert_eq!(r.error.as_deref(), Some("no browser"));
    }

    #[test]
    fn the_report_orders_entries_by_task_then_planner_whatever_order_they_ended_in() {
        let tree = Planner::Tree;
        let reactive = Planner::Run(PlannerKind::Reactive);
        let ended = vec![
            blank(&spec("b"), reactive),
            blank(&spec("a"), tree),
            blank(&spec("b"), tree),
            blank(&spec("a"), reactive),
        ];
        let report = report(ended, "policy offline".into(), Some("1/2".into()));
        let order: Vec<_> = report
            .tasks
            .iter()
            .map(|r| (r.task.as_str(), r.planner.as_str()))
            .collect();
        assert_eq!(
            order,
            [
                ("a", "reactive"),
                ("a", "tree"),
                ("b", "reactive"),
                ("b", "tree")
            ]
        );
        assert_eq!(report.format, REPORT_FORMAT);
        assert_eq!(report.shard.as_deref(), Some("1/2"));
    }
}
