//! The dreamscope suites (the built-in sandbox sites): each run on a freshly reset site,
//! judged by the task's evaluator on the final page, the `stop` answer and the site's
//! state. Each worker serves its own sites, so runs in parallel never share a site's state.

use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crate::bench::report::TaskResult;
use crate::bench::{HttpVisitor, Outcome, Suite, Task, evaluate};
use crate::browser::{Browser, CdpBrowser};
use crate::lock::lock;
use crate::sandbox::{SandboxServer, Site};

use super::{
    Bench, Planner, Progress, RunSpec, RunnerError, Selection, chain, drive, failed, pool,
};

impl RunSpec {
    /// A dreamscope task started at `start_url` (its site's address and the task's path).
    pub fn of_task(task: &Task, start_url: String) -> RunSpec {
        RunSpec {
            id: task.id.clone(),
            site: task.site.name().into(),
            kind: task.kind.name().into(),
            intent: task.intent.clone(),
            start_url,
            images: Arc::from([]),
        }
    }
}

/// The tasks of a dreamscope suite this bench runs.
pub fn select(suite: &Suite, selection: &Selection) -> Result<Vec<Task>, RunnerError> {
    let tasks = selection.apply(suite.tasks().to_vec(), |t| t.id.as_str())?;
    if tasks.is_empty() {
        return Err(RunnerError::NothingSelected {
            units: "task",
            check: "--suite, --shard, --only",
        });
    }
    Ok(tasks)
}

/// What the workers share.
struct Shared {
    bench: Arc<Bench>,
    progress: Arc<dyn Progress>,
    queue: Mutex<VecDeque<(Task, Planner)>>,
    results: Mutex<Vec<TaskResult>>,
    total: usize,
}

/// Every task under every planner, `bench.jobs` at a time, each worker a task of its own;
/// the entries in the order the runs ended. A worker that cannot serve a site, or that
/// stopped, stops the bench with that error.
pub async fn run(
    bench: Arc<Bench>,
    tasks: &[Task],
    progress: Arc<dyn Progress>,
) -> Result<Vec<TaskResult>, RunnerError> {
    let queue: VecDeque<(Task, Planner)> = tasks
        .iter()
        .flat_map(|t| bench.planners.iter().map(move |p| (t.clone(), *p)))
        .collect();
    let total = queue.len();
    progress.note(&bench.runs_note(tasks.len(), total));
    let jobs = bench.jobs.max(1);
    let shared = Arc::new(Shared {
        bench,
        progress,
        queue: Mutex::new(queue),
        results: Mutex::new(Vec::new()),
        total,
    });
    let workers: Vec<_> = (0..jobs)
        .map(|_| tokio::spawn(worker(shared.clone())))
        .collect();
    for w in workers {
        w.await.map_err(RunnerError::Worker)??;
    }
    Ok(std::mem::take(&mut *lock(&shared.results)))
}

/// Takes runs from the queue until it is empty, starting each site's server the first
/// time one of its tasks comes up.
async fn worker(shared: Arc<Shared>) -> Result<(), RunnerError> {
    let mut sites: BTreeMap<Site, SandboxServer> = BTreeMap::new();
    let ended = async {
        loop {
            let next = lock(&shared.queue).pop_front();
            let Some((task, planner)) = next else {
                return Ok(());
            };
            if let std::collections::btree_map::Entry::Vacant(e) = sites.entry(task.site) {
                e.insert(SandboxServer::start(task.site, 0).await?);
            }
            let server = &sites[&task.site];
            let started = Instant::now();
            let result = match run_task(&shared, server.url(), &task, planner).await {
                Ok(r) => r,
                Err(e) => failed(&RunSpec::of_task(&task, String::new()), planner, chain(&e)),
            };
            let result = TaskResult {
                wall_ms: started.elapsed().as_millis() as u64,
                ..result
            };
            let done = {
                let mut results = lock(&shared.results);
                results.push(result.clone());
                results.len()
            };
            let line = pool::line(&result, done, shared.total);
            shared.progress.ran(&line, done, shared.total);
        }
    }
    .await;
    for (_, server) in sites {
        server.shutdown().await;
    }
    ended
}

/// One task under one planner: reset the site, a fresh browser, the run, then the
/// evaluator on the final page, answer and site state.
async fn run_task(
    shared: &Shared,
    base: &str,
    task: &Task,
    planner: Planner,
) -> Result<TaskResult, RunnerError> {
    let mut http = HttpVisitor::new(base)?;
    let reset = http.post("/__reset", &[]).await?;
    if !reset.status.is_success() {
        return Err(RunnerError::ResetAnswered(reset.status));
    }
    let start_url = format!("{}{}", base.trim_end_matches('/'), task.start);
    let bench = &*shared.bench;
    let browser = CdpBrowser::launch(&bench.options).await?;
    let run = RunSpec::of_task(task, start_url);
    let outcome = drive(bench, &browser, &run, planner, &*shared.progress).await;
    let final_url = match browser.observe(Default::default()).await {
        Ok((page, _)) => page.url,
        Err(e) => {
            tracing::warn!("bench: observing the final page: {e}");
            String::new()
        }
    };
    let _ = browser.close().await;
    let mut result = outcome?;
    let state_page = http.get("/__state").await?;
    let state: serde_json::Value =
        serde_json::from_str(&state_page.body).map_err(RunnerError::StateNotJson)?;
    let verdict = evaluate(
        &task.evaluator,
        &Outcome {
            answer: result.answer.take(),
            final_url,
            state,
        },
    );
    Ok(TaskResult {
        pass: verdict.pass,
        reason: verdict.reason,
        ..result.result
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::runner::testing::{Kept, offline_bench};
    use crate::planner::PlannerKind;

    fn only(text: &str) -> Selection {
        Selection {
            shard: None,
            only: Some(text.into()),
        }
    }

    #[test]
    fn only_picks_the_built_in_tasks_by_id_and_none_left_says_where_to_look() {
        let suite = Suite::builtin().unwrap();
        let picked = select(&suite, &only("shop-info")).unwrap();
        assert_eq!(picked.len(), 5);
        assert!(picked.iter().all(|t| t.id.starts_with("shop-info")));
        let err = select(&suite, &only("no-such-task")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "no task to run (check --suite, --shard, --only)"
        );
    }

    #[tokio::test]
    async fn every_task_under_every_planner_gets_an_entry_when_no_browser_starts() {
        let suite = Suite::builtin().unwrap();
        let tasks = select(&suite, &only("shop-nav-shoes"))
            .unwrap()
            .into_iter()
            .chain(select(&suite, &only("forum-")).unwrap().into_iter().take(1))
            .collect::<Vec<_>>();
        let sessions = tempfile::tempdir().unwrap();
        let mut bench = offline_bench(
            &[Planner::Run(PlannerKind::Reactive), Planner::Tree],
            sessions.path(),
        );
        // The sites are served and reset for real; only the browser is missing.
        bench.options.executable = Some("/nonexistent/chromium".into());
        let kept = Arc::new(Kept::default());
        let results = run(Arc::new(bench), &tasks, kept.clone()).await.unwrap();
        assert_eq!(results.len(), 4);
        for r in &results {
            assert_eq!(r.status, "error", "{r:?}");
            let error = r.error.as_deref().unwrap_or_default();
            assert!(error.contains("/nonexistent/chromium"), "{error}");
        }
        let mut runs: Vec<_> = results
            .iter()
            .map(|r| (r.task.as_str(), r.planner.as_str(), r.site.as_str()))
            .collect();
        runs.sort();
        let forum = tasks[1].id.as_str();
        assert_eq!(
            runs,
            [
                (forum, "reactive", "forum"),
                (forum, "tree", "forum"),
                ("shop-nav-shoes", "reactive", "shop"),
                ("shop-nav-shoes", "tree", "shop"),
            ]
        );
        let told = kept.0.lock().unwrap();
        assert_eq!(told[0].0, "2 tasks x 2 planners = 4 runs, 2 at a time");
        let counts: Vec<_> = told[1..].iter().map(|(_, d, t)| (*d, *t)).collect();
        assert_eq!(counts, [(1, 4), (2, 4), (3, 4), (4, 4)]);
    }
}
