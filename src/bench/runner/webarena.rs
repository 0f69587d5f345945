//! WebArena and VisualWebArena tasks on the person's own deployment of the sites, logged
//! in from the tasks' storage-state files, the sites reset by the person's command before
//! tasks that need it, judged by the harnesses' evaluators after each run.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crate::bench::report::TaskResult;
use crate::bench::webarena::eval::{Context, Probe, ShopApi};
use crate::bench::webarena::probe::BrowserProbe;
use crate::bench::webarena::shop_api::MagentoApi;
use crate::bench::webarena::{self, Flavor, LoadOptions, WebTask};
use crate::browser::storage::StorageState;
use crate::browser::{Browser, CdpBrowser};
use crate::domain::Action;
use crate::planner::gate::{Autonomy, GateRules};
use crate::sandbox::reset::SandboxSite;

use super::{
    Bench, Planner, Progress, RunSpec, RunnerError, Selection, chain, drive, drive_tree, failed,
    pool,
};

/// The deployment the tasks run on, beyond the sites' addresses (which loading used).
#[derive(Debug, Clone)]
pub struct Deployment {
    pub flavor: Flavor,
    /// The task file's folder, which relative image paths start from.
    pub base: PathBuf,
    /// A shell command that puts every site back to its seed state: run before each task
    /// marked `require_reset`, and at every backtrack of tree search.
    pub reset_command: Option<String>,
    /// The shop's admin account, USER:PASSWORD, for evaluators that read orders and
    /// reviews from its REST API, and the shop's address.
    pub shop_admin: Option<String>,
    pub shop_url: Option<String>,
}

impl Deployment {
    /// The deployment of the task file at `path`: the shop's address is the `shopping`
    /// site of `options`.
    pub fn of(
        flavor: Flavor,
        path: &Path,
        options: &LoadOptions,
        reset_command: Option<String>,
        shop_admin: Option<String>,
    ) -> Deployment {
        Deployment {
            flavor,
            base: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            reset_command,
            shop_admin,
            shop_url: options.sites.get("shopping").map(str::to_string),
        }
    }
}

/// Loads the task file (telling `progress` how many tasks it holds and how many were
/// refused) and picks the tasks.
pub fn select(
    path: &Path,
    flavor: Flavor,
    options: &LoadOptions,
    selection: &Selection,
    progress: &dyn Progress,
) -> Result<Vec<WebTask>, RunnerError> {
    let loaded = webarena::load(path, flavor, options)?;
    let check = &loaded.check;
    progress.note(&format!(
        "{}: {} tasks, {} loaded, {} refused (`bench check` lists why)",
        path.display(),
        check.tasks,
        check.loaded,
        check.refused.len()
    ));
    let tasks = selection.apply(loaded.tasks, |t| t.id.as_str())?;
    if tasks.is_empty() {
        return Err(RunnerError::NothingSelected {
            units: "task",
            check: "--site, --auth-dir, --shard, --only; `bench check` says why tasks are refused",
        });
    }
    Ok(tasks)
}

/// Every task under every planner on `deployment`.
pub async fn run(
    bench: &Bench,
    deployment: &Deployment,
    tasks: &[WebTask],
    progress: &dyn Progress,
) -> Result<Vec<TaskResult>, RunnerError> {
    if bench.planners.contains(&Planner::Tree) && deployment.reset_command.is_none() {
        return Err(RunnerError::TreeUnfit(
            "tree search backtracks by resetting the sites and replaying actions: give --reset-command CMD (a shell command that puts every site back to its seed state), or choose other planners",
        ));
    }
    let queue: Vec<(&WebTask, Planner)> = tasks
        .iter()
        .flat_map(|t| bench.planners.iter().map(move |p| (t, *p)))
        .collect();
    let total = queue.len();
    progress.note(&bench.runs_note(tasks.len(), total));
    let units: Vec<_> = queue
        .into_iter()
        .map(|(task, planner)| one(bench, deployment, task, planner, progress))
        .collect();
    Ok(pool::run_all(units, bench.jobs, progress).await)
}

/// What the report says of a task's site, kind and start.
fn run_spec(task: &WebTask) -> RunSpec {
    RunSpec {
        id: task.id.clone(),
        // The papers' tables have a column per site and one for the tasks that span sites.
        site: match task.sites.as_slice() {
            [one] => one.clone(),
            _ => "multi-site".into(),
        },
        kind: task.evaluator_names().join("+"),
        intent: task.intent.clone(),
        start_url: task.start_urls.first().cloned().unwrap_or_default(),
        images: Arc::from([]),
    }
}

/// One task under one planner: its images, the run, the evaluators; an error becomes a
/// failed entry with the reason, so one task never stops the bench.
async fn one(
    bench: &Bench,
    deployment: &Deployment,
    task: &WebTask,
    planner: Planner,
    progress: &dyn Progress,
) -> TaskResult {
    let started = Instant::now();
    let mut spec = run_spec(task);
    let result = match with_images(deployment, task, &mut spec, planner).await {
        Ok(()) => match run_task(bench, deployment, task, &spec, planner, progress).await {
            Ok(r) => r,
            Err(e) => failed(&spec, planner, chain(&e)),
        },
        Err(e) => failed(&spec, planner, chain(&e)),
    };
    TaskResult {
        wall_ms: started.elapsed().as_millis() as u64,
        suite: Some(deployment.flavor.name().to_string()),
        ..result
    }
}

/// The task's input images read into `spec` (paths relative to the task file, URLs
/// fetched); a task whose image cannot be read fails, since its results would be read as
/// with it.
async fn with_images(
    deployment: &Deployment,
    task: &WebTask,
    spec: &mut RunSpec,
    planner: Planner,
) -> Result<(), RunnerError> {
    if task.images.is_empty() {
        return Ok(());
    }
    if planner == Planner::Tree {
        return Err(RunnerError::TreeWithImages);
    }
    spec.images = super::images::load(&task.images, &deployment.base).await?;
    Ok(())
}

/// Runs the person's reset command through the shell; its failure fails the task's run.
async fn reset(command: &str) -> Result<(), RunnerError> {
    let out = tokio::process::Command::new("sh")
        .arg("-c")
        .arg(command)
        .stdin(std::process::Stdio::null())
        .output()
        .await
        .map_err(|source| RunnerError::ResetUnstarted {
            command: command.to_string(),
            source,
        })?;
    if !out.status.success() {
        return Err(RunnerError::ResetFailed {
            command: command.to_string(),
            status: out.status,
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(())
}

/// The start's tabs: the first URL in the run's own tab, each further one in a new tab,
/// and the first tab active again, as the harness opens them.
async fn open_tabs(browser: &CdpBrowser, urls: &[String]) -> Result<(), RunnerError> {
    if urls.len() < 2 {
        return Ok(());
    }
    browser.goto(&urls[0]).await?;
    for url in &urls[1..] {
        browser.execute(&Action::NewTab).await?;
        browser.goto(url).await?;
    }
    browser.execute(&Action::TabFocus { index: 0 }).await?;
    Ok(())
}

/// One task under one planner: reset if it asks, a fresh browser logged in from the
/// task's state, the run, then every evaluator on the browser as the run left it.
async fn run_task(
    bench: &Bench,
    deployment: &Deployment,
    task: &WebTask,
    spec: &RunSpec,
    planner: Planner,
    progress: &dyn Progress,
) -> Result<TaskResult, RunnerError> {
    let reset_command = deployment.reset_command.as_deref();
    if task.require_reset {
        reset(reset_command.ok_or(RunnerError::NoResetCommand)?).await?;
    }
    let mut options = bench.options.clone();
    if let Some(path) = &task.storage_state {
        options.storage_state = Some(Arc::new(StorageState::read(path)?));
    }
    let browser = CdpBrowser::launch(&options).await?;
    let outcome = async {
        open_tabs(&browser, &task.start_urls).await?;
        match (planner, reset_command) {
            // Every backtrack runs the person's reset command, then the start page again.
            (Planner::Tree, Some(command)) => {
                let site = SandboxSite::with_command(&browser, &spec.start_url, command)?;
                let gate = GateRules::for_start(Autonomy::Auto, &spec.start_url, &[]);
                drive_tree(bench, &browser, spec, &gate, site, progress).await
            }
            _ => drive(bench, &browser, spec, planner, progress).await,
        }
    }
    .await;
    let mut driven = match outcome {
        Ok(d) => d,
        Err(e) => {
            let _ = browser.close().await;
            return Err(e);
        }
    };
    let probe = BrowserProbe(&browser);
    let verdict = {
        let final_url = match probe.current_url().await {
            Ok(u) => u,
            Err(e) => {
                tracing::warn!("bench: reading the final page's URL: {e}");
                String::new()
            }
        };
        let shop = match (&deployment.shop_admin, &deployment.shop_url) {
            (Some(account), Some(base)) => {
                Some(MagentoApi::new(base, account).map_err(RunnerError::ShopApi)?)
            }
            _ => None,
        };
        let answer = driven.answer.take().unwrap_or_default();
        let ctx = Context {
            flavor: deployment.flavor,
            intent: &task.intent,
            answer: &answer,
            string_note: &task.string_note,
            final_url: &final_url,
            probe: &probe,
            judge: bench.roles.judge.as_ref(),
            shop: shop.as_ref().map(|s| s as &dyn ShopApi),
        };
        webarena::evaluate(&task.evaluators, &ctx).await
    };
    let _ = browser.close().await;
    let mut result = driven.result;
    for call in &verdict.calls {
        result.requests += u64::from(call.requests);
        result.input_tokens += call.input_tokens;
        result.output_tokens += call.output_tokens;
        result.cost_usd += call.cost_usd.unwrap_or(0.0);
    }
    Ok(TaskResult {
        pass: verdict.pass,
        reason: verdict.reason,
        ..result
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::runner::testing::{Kept, offline_bench};
    use crate::planner::PlannerKind;

    fn task(id: &str) -> WebTask {
        WebTask {
            id: id.into(),
            task_id: 1,
            flavor: Flavor::WebArena,
            sites: vec!["shopping".into()],
            intent: "What is the price of the kettle?".into(),
            start_urls: vec!["http://127.0.0.1:9/".into()],
            storage_state: None,
            require_reset: false,
            images: Vec::new(),
            evaluators: Vec::new(),
            string_note: String::new(),
        }
    }

    fn deployment(reset_command: Option<&str>) -> Deployment {
        Deployment {
            flavor: Flavor::WebArena,
            base: PathBuf::new(),
            reset_command: reset_command.map(String::from),
            shop_admin: None,
            shop_url: None,
        }
    }

    #[tokio::test]
    async fn tree_search_without_a_reset_command_is_refused_before_any_run() {
        let sessions = tempfile::tempdir().unwrap();
        let bench = offline_bench(&[Planner::Tree], sessions.path());
        let kept = Kept::default();
        let err = run(&bench, &deployment(None), &[task("webarena.1")], &kept)
            .await
            .unwrap_err();
        assert!(
            err.to_string().contains("give --reset-command CMD"),
            "{err}"
        );
        assert!(kept.texts().is_empty());
    }

    #[tokio::test]
    async fn a_failing_reset_or_an_image_tree_search_cannot_see_fails_that_task_only() {
        let sessions = tempfile::tempdir().unwrap();
        let mut bench = offline_bench(
            &[Planner::Run(PlannerKind::Reactive), Planner::Tree],
            sessions.path(),
        );
        bench.options.executable = Some("/nonexistent/chromium".into());
        let needs_reset = WebTask {
            require_reset: true,
            ..task("webarena.1")
        };
        let with_image = WebTask {
            images: vec!["cat.png".into()],
            sites: vec!["shopping".into(), "reddit".into()],
            ..task("webarena.2")
        };
        let kept = Kept::default();
        let command = "echo the sites are down >&2; exit 3";
        let results = run(
            &bench,
            &deployment(Some(command)),
            &[needs_reset, with_image],
            &kept,
        )
        .await
        .unwrap();
        let errors: Vec<_> = results
            .iter()
            .map(|r| {
                (
                    r.task.as_str(),
                    r.planner.as_str(),
                    r.site.as_str(),
                    r.error.clone().unwrap_or_default(),
                )
            })
            .collect();
        let reset_failed =
            format!("the reset command `{command}` failed (exit status: 3): the sites are down");
        assert_eq!(errors[0].3, reset_failed);
        assert_eq!(errors[1].3, reset_failed);
        // The image is read (and missing) for the run planner; tree search refuses it first.
        assert_eq!(
            (
                errors[2].2,
                errors[2].3.starts_with("cannot read the task image")
            ),
            ("multi-site", true),
            "{errors:?}"
        );
        assert_eq!(
            errors[3].3,
            "the task comes with input images and tree search does not show them to its roles yet"
        );
        assert!(
            results
                .iter()
                .all(|r| r.suite.as_deref() == Some("webarena"))
        );
        assert_eq!(kept.texts().len(), 5);
    }
}
