//! MiniWoB++ suites: every task page of a folder, `episodes` times each with recorded
//! seeds, under every chosen planner; the reward is the page's own.
//!
//! Each episode gets a fresh browser whose init script starts the episode (see
//! [`crate::bench::miniwob::episode`]): the page is opened once to learn the instruction
//! its seed gives, then the run opens it again (same seed, same problem) and acts until
//! the page ends the episode or a termination rule ends the run.

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::bench::miniwob::episode::{Episode, episode_id, seed_of};
use crate::bench::miniwob::serve::MiniwobServer;
use crate::bench::miniwob::{self, MiniwobSuite, MiniwobTask};
use crate::bench::report::TaskResult;
use crate::browser::{Browser, CdpBrowser};
use crate::planner::gate::{Autonomy, GateRules};

use super::{
    Bench, Planner, Progress, RunSpec, RunnerError, Selection, chain, drive_with, failed, pool,
};

/// How the episodes are set up.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeOptions {
    /// Episodes per task, each with its own seed.
    pub episodes: u32,
    /// The seed of the first episode; episode K uses SEED + K - 1, so the same seed and
    /// episodes give the same problems again.
    pub seed: u32,
    /// The episode's time limit in seconds, set in the page before it starts (the pages'
    /// own 7 to 30 s are for policies that act at once; a longer one of a page stays).
    pub episode_time: u32,
}

/// The episodes this bench runs, by id (`click-button#2`), from a loaded suite.
#[derive(Debug)]
pub struct Selected {
    pub suite: MiniwobSuite,
    pub episodes: Vec<(String, MiniwobTask, u32)>,
}

/// Loads the folder's task pages (telling `progress` which are skipped and why) and picks
/// the episodes: they are the report's tasks, so shards split them and `only` picks by
/// their ids.
pub fn select(
    dir: &Path,
    options: &EpisodeOptions,
    selection: &Selection,
    progress: &dyn Progress,
) -> Result<Selected, RunnerError> {
    let suite = miniwob::load(dir)?;
    for r in &suite.check.refused {
        progress.note(&format!("skipping {}: {}", r.id, r.reason));
    }
    let mut episodes: Vec<(String, MiniwobTask, u32)> = suite
        .tasks
        .iter()
        .flat_map(|t| (1..=options.episodes).map(move |e| (episode_id(&t.name, e), t.clone(), e)))
        .collect();
    episodes.sort_by(|a, b| a.0.cmp(&b.0));
    let episodes = selection.apply(episodes, |(id, _, _)| id.as_str())?;
    if episodes.is_empty() {
        return Err(RunnerError::NothingSelected {
            units: "episode",
            check: "--suite, --shard, --only",
        });
    }
    Ok(Selected { suite, episodes })
}

/// One episode of one task under one planner.
struct Unit {
    task: MiniwobTask,
    episode: u32,
    seed: u64,
    planner: Planner,
}

/// Every selected episode under every planner, served from the suite's folder.
pub async fn run(
    bench: &Bench,
    selected: &Selected,
    options: &EpisodeOptions,
    progress: &dyn Progress,
) -> Result<Vec<TaskResult>, RunnerError> {
    if bench.planners.contains(&Planner::Tree) {
        return Err(RunnerError::TreeUnfit(
            "tree search backtracks by resetting a site and replaying actions; a MiniWoB++ episode has no such reset here, so choose other planners",
        ));
    }
    let server = MiniwobServer::start(&selected.suite.root).await?;
    let units: Vec<Unit> = selected
        .episodes
        .iter()
        .flat_map(|(_, task, episode)| {
            bench.planners.iter().map(|p| Unit {
                task: task.clone(),
                episode: *episode,
                seed: seed_of(u64::from(options.seed), *episode),
                planner: *p,
            })
        })
        .collect();
    progress.note(&format!(
        "{} episodes x {} planners = {} runs, {} at a time (seeds from {}, episode time limit {} s)",
        selected.episodes.len(),
        bench.planners.len(),
        units.len(),
        bench.jobs,
        options.seed,
        options.episode_time
    ));
    let limit = Duration::from_secs(u64::from(options.episode_time));
    let runs = units
        .iter()
        .map(|u| run_episode(bench, &server, u, limit, progress))
        .collect();
    let results = pool::run_all(runs, bench.jobs, progress).await;
    server.shutdown().await;
    Ok(results)
}

async fn run_episode(
    bench: &Bench,
    server: &MiniwobServer,
    unit: &Unit,
    limit: Duration,
    progress: &dyn Progress,
) -> TaskResult {
    let started = Instant::now();
    let mut run = RunSpec {
        id: episode_id(&unit.task.name, unit.episode),
        site: "miniwob".into(),
        kind: "episode".into(),
        intent: String::new(),
        start_url: server.page_url(&unit.task.page),
        images: Arc::from([]),
    };
    let episode = server.episode();
    let result = match attempt(bench, &episode, &mut run, unit, limit, progress).await {
        Ok(r) => r,
        Err(e) => failed(&run, unit.planner, chain(&e)),
    };
    server.forget(&episode);
    TaskResult {
        wall_ms: started.elapsed().as_millis() as u64,
        suite: Some("miniwob".into()),
        episode: Some(unit.episode),
        seed: Some(unit.seed),
        ..result
    }
}

async fn attempt(
    bench: &Bench,
    episode: &Episode,
    run: &mut RunSpec,
    unit: &Unit,
    limit: Duration,
    progress: &dyn Progress,
) -> Result<TaskResult, RunnerError> {
    let mut options = bench.options.clone();
    // The pages are on loopback; nothing of theirs needs the web.
    options.local_only = true;
    options
        .init_scripts
        .push(episode.init_script(unit.seed, limit));
    let browser = CdpBrowser::launch(&options).await?;
    let outcome = async {
        browser.goto(&run.start_url).await?;
        let instruction = episode
            .started(1, options.navigation_timeout)
            .await
            .map_err(|reason| RunnerError::EpisodeUnstarted {
                url: run.start_url.clone(),
                reason,
            })?;
        run.intent = instruction.clone();
        let watch = episode.watch(&instruction);
        // Loopback pages of the user's own copy: the agent may click anything there.
        let gate = GateRules::for_start(Autonomy::Auto, &run.start_url, &[]);
        let driven = drive_with(bench, &browser, run, unit.planner, gate, &watch, progress).await?;
        Ok::<_, RunnerError>((driven, watch.instruction_changed()))
    }
    .await;
    let _ = browser.close().await;
    let (driven, changed) = outcome?;
    let log = episode.log();
    let reward = if changed { 0.0 } else { log.reward() };
    let reason = if changed {
        "opened again with the same seed, the page asked for something else: its problem does not follow the seed, so the episode is not scored".to_string()
    } else {
        log.reason()
    };
    Ok(TaskResult {
        pass: reward > 0.0,
        reason,
        reward: Some(reward),
        ..driven.result
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::SuiteCheck;
    use crate::bench::runner::testing::{Kept, offline_bench};

    fn page(name: &str) -> MiniwobTask {
        MiniwobTask {
            name: name.into(),
            page: format!("miniwob/{name}.html"),
        }
    }

    #[tokio::test]
    async fn tree_search_is_refused_before_any_page_is_served() {
        let sessions = tempfile::tempdir().unwrap();
        let bench = offline_bench(&[Planner::Tree], sessions.path());
        let selected = Selected {
            suite: MiniwobSuite {
                root: "/nonexistent/miniwob".into(),
                tasks: vec![page("click-button")],
                check: SuiteCheck::default(),
            },
            episodes: vec![("click-button#1".into(), page("click-button"), 1)],
        };
        let options = EpisodeOptions {
            episodes: 1,
            seed: 0,
            episode_time: 60,
        };
        let kept = Kept::default();
        let err = run(&bench, &selected, &options, &kept).await.unwrap_err();
        assert!(matches!(err, RunnerError::TreeUnfit(_)), "{err}");
        assert!(err.to_string().contains("choose other planners"), "{err}");
        assert!(kept.texts().is_empty());
    }

    #[test]
    fn episodes_are_the_units_a_shard_and_only_pick_from_and_refused_pages_are_told() {
        let root = tempfile::tempdir().unwrap();
        let pages = root.path().join("miniwob");
        std::fs::create_dir_all(&pages).unwrap();
        std::fs::create_dir_all(root.path().join("core")).unwrap();
        std::fs::write(root.path().join("core/core.js"), "// core").unwrap();
        let body = r#"<script src="../core/core.js"></script><script>var genProblem = function() {};</script>"#;
        for name in ["click-button", "click-link"] {
            std::fs::write(pages.join(format!("{name}.html")), body).unwrap();
        }
        std::fs::write(
            pages.join("broken.html"),
            r#"<script src="../core/core.js"></script>"#,
        )
        .unwrap();
        let options = EpisodeOptions {
            episodes: 2,
            seed: 7,
            episode_time: 60,
        };
        let kept = Kept::default();
        let selection = Selection {
            shard: Some("1/2".into()),
            only: Some("#1".into()),
        };
        let selected = select(root.path(), &options, &selection, &kept).unwrap();
        // In id order: click-button#1, click-button#2, click-link#1, click-link#2; shard
        // 1/2 keeps the first and third, both episode 1.
        let ids: Vec<_> = selected.episodes.iter().map(|e| e.0.as_str()).collect();
        assert_eq!(ids, ["click-button#1", "click-link#1"]);
        let told = kept.texts();
        assert_eq!(told.len(), 1, "{told:?}");
        assert_eq!(
            told[0],
            "skipping broken: the page defines no genProblem, so core cannot make its problem"
        );
        let nothing = Selection {
            shard: None,
            only: Some("type-text".into()),
        };
        let err = select(root.path(), &options, &nothing, &Kept::default()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "no episode to run (check --suite, --shard, --only)"
        );
    }
}
