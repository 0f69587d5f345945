//! One planner on one task in a browser the caller opened, recorded as a session under
//! `<session_dir>/<planner>`; the report's entry so far, which the suite's evaluator
//! completes.

use crate::bench::report::{SearchReport, TaskResult};
use crate::browser::CdpBrowser;
use crate::planner::Settings;
use crate::planner::gate::{Autonomy, GateRules};
use crate::planner::roles::TaskType;
use crate::planner::run::{RunConfig, run_watched};
use crate::planner::tree::{TaskTypeSource, TreeTask};
use crate::planner::watch::{EpisodeWatch, Unwatched};
use crate::sandbox::reset::SandboxSite;

use super::record::{self, Recording, SessionPlace};
use super::{Bench, Planner, Progress, RunSpec, RunnerError, blank};

/// What a planner did on a task: the report's entry so far (the caller adds the verdict)
/// and the `stop` answer.
pub struct Driven {
    pub result: TaskResult,
    pub answer: Option<String>,
}

/// One planner on one task in `browser`. The sandbox is where mistakes cost nothing: the
/// agent may buy and delete, which state-changing tasks need.
pub async fn drive(
    bench: &Bench,
    browser: &CdpBrowser,
    run: &RunSpec,
    planner: Planner,
    progress: &dyn Progress,
) -> Result<Driven, RunnerError> {
    let gate = GateRules::for_start(Autonomy::Auto, &run.start_url, &[]);
    drive_with(bench, browser, run, planner, gate, &Unwatched, progress).await
}

/// [`drive`] under `gate` (live sites want a person's say on what is risky), ending also
/// when `watch` says the page's episode is over.
pub async fn drive_with(
    bench: &Bench,
    browser: &CdpBrowser,
    run: &RunSpec,
    planner: Planner,
    gate: GateRules,
    watch: &dyn EpisodeWatch,
    progress: &dyn Progress,
) -> Result<Driven, RunnerError> {
    let settings = &bench.settings;
    let start_url = run.start_url.as_str();
    let mut result = blank(run, planner);
    match planner {
        Planner::Tree => {
            // Inside the sandbox suites a site resets through its /__reset.
            let site = SandboxSite::new(browser, start_url)?;
            drive_tree(bench, browser, run, &gate, site, progress).await
        }
        Planner::Run(kind) => {
            let config = RunConfig {
                task: run.intent.clone(),
                start_url: start_url.to_string(),
                settings: Settings {
                    planner: kind,
                    candidates: settings.candidates as usize,
                    sims: settings.sims,
                    samples: settings.samples,
                    horizon: settings.horizon,
                    ..Settings::default()
                },
                gate,
                max_steps: settings.max_steps,
                task_images: run.images.clone(),
            };
            let meta =
                record::session_meta(config.gate.autonomy, &config, &bench.roles, browser).await;
            let parent = settings.session_dir.join(planner.name());
            let Recording {
                dir,
                events,
                recorder,
            } = record::start(&parent, &meta, bench.masker.for_run(), |_| {})?;
            let summary = run_watched(browser, &bench.roles, &config, watch, events, |_| {}).await;
            record::finish(recorder, progress).await;
            // The name the summary's JSON uses (`max_steps`, ...).
            result.status = serde_json::to_value(summary.status)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default();
            result.steps = summary.steps;
            result.requests = summary.llm.requests;
            result.input_tokens = summary.llm.input_tokens;
            result.output_tokens = summary.llm.output_tokens;
            result.cost_usd = summary.llm.cost_usd;
            result.session = Some(dir.display().to_string());
            result.error = summary.error.clone();
            Ok(Driven {
                result,
                answer: summary.answer,
            })
        }
    }
}

/// The tree search on one task, on `site` (reset the way its suite resets it), acting
/// within `gate`'s autonomy and domains; recorded under `<session_dir>/tree`.
pub async fn drive_tree(
    bench: &Bench,
    browser: &CdpBrowser,
    run: &RunSpec,
    gate: &GateRules,
    site: SandboxSite<'_>,
    progress: &dyn Progress,
) -> Result<Driven, RunnerError> {
    // The run's masker learns the password fields from the pages the site reaches.
    let masker = bench.masker.for_run();
    let site = site.masked_by(masker.clone());
    let planner = Planner::Tree;
    let mut result = blank(run, planner);
    let settings = bench.settings.tree;
    // The suite's kind decides the value rubric; a kind that is not one of the three
    // leaves it to the value model.
    let task_type = TaskType::parse(&run.kind);
    let task = TreeTask {
        intent: run.intent.clone(),
        task_type,
        task_type_from: if task_type.is_some() {
            TaskTypeSource::Suite
        } else {
            TaskTypeSource::Model
        },
        allowed_domains: gate.allowed_domains.clone(),
        autonomy: gate.autonomy,
    };
    let meta =
        record::tree_session_meta(&task, &run.start_url, &settings, &bench.roles, browser).await;
    let (outcome, dir) = record::recorded_tree(
        SessionPlace {
            parent: &bench.settings.session_dir.join(planner.name()),
            meta: &meta,
            masker,
        },
        &site,
        &bench.roles,
        &task,
        settings,
        |_| {},
        progress,
    )
    .await?;
    let summary = outcome.summary();
    result.status = outcome.status.name().into();
    result.steps = outcome.steps;
    result.requests = summary.llm.requests;
    result.input_tokens = summary.llm.input_tokens;
    result.output_tokens = summary.llm.output_tokens;
    result.cost_usd = summary.llm.cost_usd;
    let s = outcome.stats;
    result.search = Some(SearchReport {
        searches: s.searches,
        nodes_valued: s.nodes_valued,
        max_nodes_per_search: s.max_nodes_per_search,
        budget: s.budget,
        replays: s.replays,
        diverged: s.diverged,
    });
    result.session = Some(dir.display().to_string());
    result.error = outcome.error.clone();
    Ok(Driven {
        result,
        answer: outcome.answer,
    })
}
