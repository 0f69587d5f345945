//! Runs a suite's units of work `jobs` at a time and collects their report entries, with
//! a line as each one ends. The suite kinds whose units each open their own browser share
//! this (the dreamscope kind has its own workers, which own sites).

use futures::StreamExt as _;

use crate::bench::report::TaskResult;

use super::Progress;

/// Awaits every unit, at most `jobs` at once. The lines come as units end; the entries
/// come back in the units' order, whichever ended first.
pub async fn run_all<F>(units: Vec<F>, jobs: usize, progress: &dyn Progress) -> Vec<TaskResult>
where
    F: Future<Output = TaskResult>,
{
    let total = units.len();
    let mut done = 0;
    let mut results: Vec<Option<TaskResult>> = vec![None; total];
    let numbered = units
        .into_iter()
        .enumerate()
        .map(|(k, unit)| async move { (k, unit.await) });
    let mut running = futures::stream::iter(numbered).buffer_unordered(jobs.max(1));
    while let Some((k, result)) = running.next().await {
        done += 1;
        progress.ran(&line(&result, done, total), done, total);
        results[k] = Some(result);
    }
    // The stream yields every unit once, so every place is filled.
    results.into_iter().flatten().collect()
}

/// `[3/10] click-button#2 reactive: pass (episode_ended, 1 steps, 2.1 s) reward 0.93`
pub fn line(r: &TaskResult, done: usize, total: usize) -> String {
    format!(
        "[{done}/{total}] {} {}: {} ({}, {} steps, {:.1} s){}{}",
        r.task,
        r.planner,
        if r.pass { "pass" } else { "FAIL" },
        r.status,
        r.steps,
        r.wall_ms as f64 / 1000.0,
        r.reward
            .map(|v| format!(" reward {v:.2}"))
            .unwrap_or_default(),
        r.error
            .as_deref()
            .map(|e| format!(" error: {e}"))
            .unwrap_or_default()
    )
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Duration;

    use super::*;
    use crate::bench::runner::testing::Kept;
    use crate::bench::runner::{Planner, RunSpec, blank, failed};
    use crate::planner::PlannerKind;

    fn spec(id: &str) -> RunSpec {
        RunSpec {
            id: id.into(),
            site: "shop".into(),
            kind: "info".into(),
            intent: String::new(),
            start_url: String::new(),
            images: std::sync::Arc::from([]),
        }
    }

    const REACTIVE: Planner = Planner::Run(PlannerKind::Reactive);

    #[tokio::test]
    async fn units_run_at_most_jobs_at_once_and_come_back_in_their_order() {
        let running = AtomicUsize::new(0);
        let most = AtomicUsize::new(0);
        // Later units end sooner, so the order they end in is not the order given.
        let units: Vec<_> = (0..6u64)
            .map(|k| {
                let (running, most) = (&running, &most);
                async move {
                    let now = running.fetch_add(1, Ordering::SeqCst) + 1;
                    most.fetch_max(now, Ordering::SeqCst);
                    tokio::time::sleep(Duration::from_millis(60 - 10 * k)).await;
                    running.fetch_sub(1, Ordering::SeqCst);
                    blank(&spec(&format!("t{k}")), REACTIVE)
                }
            })
            .collect();
        let kept = Kept::default();
        let results = run_all(units, 2, &kept).await;
        let ids: Vec<_> = results.iter().map(|r| r.task.as_str()).collect();
        assert_eq!(ids, ["t0", "t1", "t2", "t3", "t4", "t5"]);
        assert_eq!(most.load(Ordering::SeqCst), 2);
        let lines = kept.0.lock().unwrap();
        let counts: Vec<_> = lines
            .iter()
            .map(|(_, done, total)| (*done, *total))
            .collect();
        assert_eq!(counts, (1..=6).map(|d| (d, 6)).collect::<Vec<_>>());
        // t1 ends before t0 (50 ms against 60 ms, both started at once).
        assert!(
            lines[0].0.starts_with("[1/6] t1 reactive: FAIL"),
            "{}",
            lines[0].0
        );
    }

    #[tokio::test]
    async fn a_failed_unit_is_reported_with_its_error_and_the_others_go_on() {
        let units: Vec<_> = ["a", "b", "c"]
            .into_iter()
            .map(|id| async move {
                if id == "b" {
                    failed(&spec(id), REACTIVE, "the browser would not start".into())
                } else {
                    TaskResult {
                        pass: true,
                        status: "done".into(),
                        steps: 2,
                        ..blank(&spec(id), REACTIVE)
                    }
                }
            })
            .collect();
        let kept = Kept::default();
        let results = run_all(units, 1, &kept).await;
        let passed: Vec<_> = results.iter().map(|r| (r.task.as_str(), r.pass)).collect();
        assert_eq!(passed, [("a", true), ("b", false), ("c", true)]);
        assert_eq!(
            kept.texts(),
            [
                "[1/3] a reactive: pass (done, 2 steps, 0.0 s)",
                "[2/3] b reactive: FAIL (error, 0 steps, 0.0 s) error: the browser would not start",
                "[3/3] c reactive: pass (done, 2 steps, 0.0 s)",
            ]
        );
    }

    #[test]
    fn a_line_shows_the_episode_s_reward_when_there_is_one() {
        let r = TaskResult {
            status: "episode_ended".into(),
            steps: 1,
            wall_ms: 2100,
            pass: true,
            reward: Some(0.934),
            ..blank(&spec("click-button#2"), REACTIVE)
        };
        assert_eq!(
            line(&r, 3, 10),
            "[3/10] click-button#2 reactive: pass (episode_ended, 1 steps, 2.1 s) reward 0.93"
        );
    }

    #[tokio::test]
    async fn no_units_is_no_results_and_no_lines() {
        let kept = Kept::default();
        let results = run_all(Vec::<std::future::Ready<TaskResult>>::new(), 4, &kept).await;
        assert!(results.is_empty());
        assert!(kept.0.lock().unwrap().is_empty());
    }
}
