//! Online-Mind2Web / Mind2Web-Live tasks on their live sites. Each run may go only to its
//! task's website (and the allowed domains), under the autonomy given (`guarded` by
//! default at the command line: a risky step ends the run as needing approval rather than
//! buying or posting on a real site); afterwards the `[judge]` role reads the recorded run
//! and its verdict, with the reasons, goes into the session and the report.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crate::bench::mind2web::{self, Mind2WebTask, Recorded};
use crate::bench::report::TaskResult;
use crate::browser::{Browser, CdpBrowser};
use crate::judge::trajectory::Trajectory;
use crate::planner::PlanEvent;
use crate::planner::gate::{Autonomy, GateRules};
use crate::planner::watch::Unwatched;
use crate::session::judged::Appender;
use crate::session::reader::Session;

use super::{
    Bench, Planner, Progress, RunSpec, RunnerError, Selection, chain, drive_with, failed, pool,
};

/// How far the runs may act on the live sites.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// `auto` also lets the agent submit, buy and delete; `guarded` ends a run at such a step.
    pub autonomy: Autonomy,
    /// More domains the runs may reach beside each task's website.
    pub allow_domains: Vec<String>,
}

/// Loads the task file (telling `progress` which tasks are skipped and why) and picks the
/// tasks, in id order.
pub fn select(
    file: &Path,
    selection: &Selection,
    progress: &dyn Progress,
) -> Result<Vec<Mind2WebTask>, RunnerError> {
    let suite = mind2web::load(file)?;
    for r in &suite.check.refused {
        progress.note(&format!("skipping {}: {}", r.id, r.reason));
    }
    let mut tasks = suite.tasks;
    tasks.sort_by(|a, b| a.id.cmp(&b.id));
    let tasks = selection.apply(tasks, |t| t.id.as_str())?;
    if tasks.is_empty() {
        return Err(RunnerError::NothingSelected {
            units: "task",
            check: "--suite, --shard, --only",
        });
    }
    Ok(tasks)
}

/// Every task under every planner, then the judge on each recorded run.
pub async fn run(
    bench: &Bench,
    tasks: &[Mind2WebTask],
    options: &LiveOptions,
    progress: &dyn Progress,
) -> Result<Vec<TaskResult>, RunnerError> {
    if bench.planners.contains(&Planner::Tree) {
        return Err(RunnerError::TreeUnfit(
            "tree search backtracks by resetting the site; live websites cannot be reset, so choose other planners",
        ));
    }
    if bench.roles.describe.judge.contains("offline") {
        progress.note(
            "the judge is OFFLINE: verdicts are lexical (the task's words on the last page) and marked [offline]",
        );
    }
    progress.note(&format!(
        "{} tasks x {} planners, {} at a time, autonomy {:?}",
        tasks.len(),
        bench.planners.len(),
        bench.jobs,
        options.autonomy
    ));
    let runs = tasks
        .iter()
        .flat_map(|t| bench.planners.iter().map(move |p| (t, *p)))
        .map(|(t, p)| run_task(bench, options, t, p, progress))
        .collect();
    Ok(pool::run_all(runs, bench.jobs, progress).await)
}

async fn run_task(
    bench: &Bench,
    options: &LiveOptions,
    task: &Mind2WebTask,
    planner: Planner,
    progress: &dyn Progress,
) -> TaskResult {
    let started = Instant::now();
    let run = RunSpec {
        id: task.id.clone(),
        site: task.domain.clone(),
        kind: task.level.clone().unwrap_or_else(|| "live".into()),
        intent: task.task.clone(),
        start_url: task.start_url.clone(),
        images: Arc::from([]),
    };
    let result = match attempt(bench, options, task, &run, planner, progress).await {
        Ok(r) => r,
        Err(e) => failed(&run, planner, chain(&e)),
    };
    TaskResult {
        wall_ms: started.elapsed().as_millis() as u64,
        suite: Some("mind2web".into()),
        ..result
    }
}

async fn attempt(
    bench: &Bench,
    options: &LiveOptions,
    task: &Mind2WebTask,
    run: &RunSpec,
    planner: Planner,
    progress: &dyn Progress,
) -> Result<TaskResult, RunnerError> {
    let browser = CdpBrowser::launch(&bench.options).await?;
    let mut allowed = options.allow_domains.clone();
    allowed.push(task.domain.clone());
    let gate = GateRules::for_start(options.autonomy, &run.start_url, &allowed);
    let driven = drive_with(bench, &browser, run, planner, gate, &Unwatched, progress).await;
    let _ = browser.close().await;
    let driven = driven?;
    let mut result = driven.result;
    let dir = PathBuf::from(result.session.clone().ok_or(RunnerError::NoSession)?);
    let recorded = Recorded::of(&dir).map_err(|e| RunnerError::RecordedUnreadable {
        dir: dir.clone(),
        reason: e.to_string(),
    })?;
    let trajectory = Trajectory {
        task: &task.task,
        actions: &recorded.actions,
        answer: recorded.answer.as_deref().or(driven.answer.as_deref()),
        final_url: &recorded.final_url,
        final_page: &recorded.final_page,
        screenshots: &recorded.screenshots,
    };
    let verdict = match bench.roles.judge.trajectory(&trajectory).await {
        Ok(v) => v,
        Err(e) => {
            result.reason = format!("the judge could not give a verdict: {e}");
            result.error = Some(e.to_string());
            return Ok(result);
        }
    };
    for call in &verdict.calls {
        result.requests += u64::from(call.requests);
        result.input_tokens += call.input_tokens;
        result.output_tokens += call.output_tokens;
        result.cost_usd += call.cost_usd.unwrap_or(0.0);
    }
    result.pass = verdict.pass;
    result.reason = format!(
        "judge: {} (key points: {}; screenshots looked at: {})",
        verdict.reason,
        verdict.key_points.join("; "),
        if verdict.picked.is_empty() {
            "none".to_string()
        } else {
            verdict
                .picked
                .iter()
                .map(|p| (p.index + 1).to_string())
                .collect::<Vec<_>>()
                .join(", ")
        }
    );
    // The session keeps the verdict beside the run it judged.
    let mut journal = Appender::open(&Session::open(&dir)?, bench.masker.for_run())?;
    journal.append(&PlanEvent::Verdict {
        verdict: Box::new(verdict),
    })?;
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::runner::Quiet;
    use crate::bench::runner::testing::{Kept, offline_bench};
    use crate::planner::PlannerKind;

    fn task_file(dir: &Path) -> PathBuf {
        let path = dir.join("tasks.json");
        let tasks = serde_json::json!([
            {"task_id": "m2w-b", "confirmed_task": "Find the kettle", "website": "http://127.0.0.1:9/", "level": "easy"},
            {"task_id": "m2w-nowhere", "confirmed_task": "Do something"},
            {"task_id": "m2w-a", "confirmed_task": "Find the charger", "website": "http://127.0.0.1:9/"},
        ]);
        std::fs::write(&path, tasks.to_string()).unwrap();
        path
    }

    #[test]
    fn the_tasks_come_in_id_order_and_the_refused_ones_are_told() {
        let dir = tempfile::tempdir().unwrap();
        let kept = Kept::default();
        let tasks = select(&task_file(dir.path()), &Selection::default(), &kept).unwrap();
        let ids: Vec<_> = tasks.iter().map(|t| t.id.as_str()).collect();
        assert_eq!(ids, ["m2w-a", "m2w-b"]);
        assert_eq!(
            kept.texts(),
            ["skipping m2w-nowhere: no website to start on"]
        );
    }

    #[tokio::test]
    async fn a_task_whose_browser_cannot_start_fails_alone_and_the_offline_judge_is_told() {
        let dir = tempfile::tempdir().unwrap();
        let tasks = select(&task_file(dir.path()), &Selection::default(), &Quiet).unwrap();
        let mut bench = offline_bench(&[Planner::Run(PlannerKind::Reactive)], dir.path());
        bench.options.executable = Some("/nonexistent/chromium".into());
        let options = LiveOptions {
            autonomy: Autonomy::Guarded,
            allow_domains: Vec::new(),
        };
        let kept = Kept::default();
        let results = run(&bench, &tasks, &options, &kept).await.unwrap();
        let entries: Vec<_> = results
            .iter()
            .map(|r| {
                (
                    r.task.as_str(),
                    r.kind.as_str(),
                    r.status.as_str(),
                    r.suite.as_deref(),
                )
            })
            .collect();
        assert_eq!(
            entries,
            [
                ("m2w-a", "live", "error", Some("mind2web")),
                ("m2w-b", "easy", "error", Some("mind2web")),
            ]
        );
        let told = kept.texts();
        assert!(told[0].starts_with("the judge is OFFLINE"), "{told:?}");
        assert_eq!(
            told[1],
            "2 tasks x 1 planners, 2 at a time, autonomy Guarded"
        );
        assert_eq!(told.len(), 4, "{told:?}");
    }

    #[tokio::test]
    async fn tree_search_is_refused_on_live_sites() {
        let dir = tempfile::tempdir().unwrap();
        let tasks = select(&task_file(dir.path()), &Selection::default(), &Quiet).unwrap();
        let bench = offline_bench(&[Planner::Tree], dir.path());
        let options = LiveOptions {
            autonomy: Autonomy::Auto,
            allow_domains: Vec::new(),
        };
        let err = run(&bench, &tasks, &options, &Quiet).await.unwrap_err();
        assert!(
            err.to_string().contains("live websites cannot be reset"),
            "{err}"
        );
    }
}
