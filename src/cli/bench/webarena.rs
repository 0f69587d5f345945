//! `bench --suite webarena:FILE` / `visualwebarena:FILE`: the published tasks on the user's
//! own deployment of the sites (`--site NAME=URL`, `--sites FILE`), logged in from the
//! tasks' storage-state files (`--auth-dir`), the sites reset by the user's command before
//! tasks that need it, judged by the harnesses' evaluators after each run. The flags; the
//! runs are `dreamscope::bench::runner::webarena`'s.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;

use dreamscope::bench::SuiteCheck;
use dreamscope::bench::SuiteKind;
use dreamscope::bench::runner::{self, webarena::Deployment};
use dreamscope::bench::webarena::{self, Flavor, LoadOptions, SiteMap};

use super::BenchRunArgs;
use crate::cli::progress::Stderr;

#[derive(Debug, Clone, Default, Args)]
pub(super) struct WebArenaArgs {
    /// WebArena / VisualWebArena: where a site is, NAME=URL (shopping, shopping_admin,
    /// reddit, gitlab, map, wikipedia, classifieds, homepage); repeatable. Tasks on sites
    /// not given are skipped and counted.
    #[arg(long = "site", value_name = "NAME=URL")]
    sites: Vec<String>,
    /// WebArena / VisualWebArena: a TOML file of `name = "URL"` lines (--site wins).
    #[arg(long = "sites", value_name = "FILE")]
    sites_file: Option<PathBuf>,
    /// WebArena / VisualWebArena: the folder holding the tasks' storage_state files
    /// (shopping_state.json, ...: Playwright's cookies and local storage).
    #[arg(long, value_name = "DIR")]
    auth_dir: Option<PathBuf>,
    /// WebArena / VisualWebArena: a shell command that resets the sites, run before each
    /// task marked require_reset (without it those tasks are refused).
    #[arg(long, value_name = "CMD")]
    reset_command: Option<String>,
    /// WebArena / VisualWebArena: the shop's admin account, USER:PASSWORD, for evaluators
    /// that read orders and reviews from its REST API (without it those tasks are refused).
    #[arg(
        long,
        value_name = "USER:PASSWORD",
        env = "DREAMSCOPE_SHOP_ADMIN",
        hide_env_values = true
    )]
    shop_admin: Option<String>,
}

impl WebArenaArgs {
    fn load_options(&self) -> anyhow::Result<LoadOptions> {
        let mut sites = match &self.sites_file {
            Some(path) => SiteMap::read_toml(path)?,
            None => SiteMap::default(),
        };
        for pair in &self.sites {
            sites.insert_pair(pair)?;
        }
        if let Some(dir) = &self.auth_dir {
            anyhow::ensure!(dir.is_dir(), "--auth-dir {} is not a folder", dir.display());
        }
        Ok(LoadOptions {
            shop_api: self.shop_admin.is_some() && sites.get("shopping").is_some(),
            sites,
            auth_dir: self.auth_dir.clone(),
            can_reset: self.reset_command.is_some(),
        })
    }
}

fn flavor(kind: SuiteKind) -> anyhow::Result<Flavor> {
    Flavor::of(kind).ok_or_else(|| anyhow::anyhow!("{kind} is not WebArena or VisualWebArena"))
}

/// `bench check` of a WebArena or VisualWebArena file.
pub(super) fn check(
    kind: SuiteKind,
    path: &Path,
    args: &WebArenaArgs,
) -> anyhow::Result<SuiteCheck> {
    let loaded = webarena::load(path, flavor(kind)?, &args.load_options()?)?;
    Ok(loaded.check)
}

pub(super) async fn bench(
    args: BenchRunArgs,
    kind: SuiteKind,
    path: &Path,
) -> anyhow::Result<ExitCode> {
    let flavor = flavor(kind)?;
    let load = args.webarena.load_options()?;
    let tasks = runner::webarena::select(path, flavor, &load, &super::selection(&args), &Stderr)?;
    let (bench, models) = super::prepare(&args)?;
    let deployment = Deployment::of(
        flavor,
        path,
        &load,
        args.webarena.reset_command.clone(),
        args.webarena.shop_admin.clone(),
    );
    let results = runner::webarena::run(&bench, &deployment, &tasks, &Stderr).await?;
    super::finish(&args, models, results)
}
