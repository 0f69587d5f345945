//! `bench --suite miniwob:DIR`: every task page of a MiniWoB++ folder, `--episodes` times
//! each with recorded seeds, under every chosen planner; the reward is the page's own.
//! The flags; the episodes are run by `dreamscope::bench::runner::miniwob`.

use std::path::Path;
use std::process::ExitCode;

use clap::Args;

use dreamscope::bench::SuiteCheck;
use dreamscope::bench::miniwob;
use dreamscope::bench::runner::{self, miniwob::EpisodeOptions};

use super::BenchRunArgs;
use crate::cli::progress::Stderr;

#[derive(Debug, Clone, Args)]
pub(super) struct MiniwobArgs {
    /// MiniWoB++: episodes per task, each with its own seed.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    episodes: u32,
    /// MiniWoB++: the seed of the first episode; episode K uses SEED + K - 1, so the same
    /// --seed and --episodes give the same problems again.
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// MiniWoB++: the episode's time limit in seconds, set in the page before it starts (the
    /// pages' own 7 to 30 s are for policies that act at once; a longer one of a page stays).
    #[arg(long, value_name = "SECS", default_value_t = 600,
          value_parser = clap::value_parser!(u32).range(1..=86_400))]
    episode_time: u32,
}

pub(super) fn check(dir: &Path) -> anyhow::Result<SuiteCheck> {
    Ok(miniwob::load(dir)?.check)
}

pub(super) async fn bench(args: BenchRunArgs, dir: &Path) -> anyhow::Result<ExitCode> {
    let opts = &args.miniwob;
    let options = EpisodeOptions {
        episodes: opts.episodes,
        seed: opts.seed,
        episode_time: opts.episode_time,
    };
    let selected = runner::miniwob::select(dir, &options, &super::selection(&args), &Stderr)?;
    let (bench, models) = super::prepare(&args)?;
    let results = runner::miniwob::run(&bench, &selected, &options, &Stderr).await?;
    super::finish(&args, models, results)
}
