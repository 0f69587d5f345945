//! One episode of a MiniWoB++ task: the init script that starts it in the browser, and
//! what the page told the server about it (the instruction, the reward).
//!
//! The page reports by itself (see `episode.js`), so reading the outcome needs no
//! evaluation in the page and works the same in a browser dreamscope attached to.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use async_trait::async_trait;
use serde::Deserialize;

use crate::lock::lock;
use crate::planner::watch::EpisodeWatch;

const SCRIPT: &str = include_str!("episode.js");

/// The seed of episode `episode` (1-based) of a run whose first seed is `first`: one seed
/// per episode, the same for every task, so `--seed` and `--episodes` repeat a run.
pub fn seed_of(first: u64, episode: u32) -> u64 {
    first + u64::from(episode.saturating_sub(1))
}

/// A task's report id for one of its episodes: `click-button#2`. Episodes are separate
/// entries of a report, so shards and `bench merge` treat them as tasks.
pub fn episode_id(task: &str, episode: u32) -> String {
    format!("{task}#{episode}")
}

/// An episode's start as the page reported it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Started {
    /// The page's instruction (`#query`, as core reads it).
    pub utterance: String,
    /// The time limit the episode runs under, in ms.
    pub limit_ms: f64,
}

/// How the page scored the episode.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Ended {
    /// The reward core gave, -1..1 (time-discounted on the pages that discount).
    pub reward: f64,
    /// The reward before the time discount.
    pub raw_reward: f64,
    /// Core's reason, when the page gave one (`timed out`).
    #[serde(default)]
    pub reason: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Failed {
    pub reason: String,
}

/// Everything the page reported, across the documents the tab loaded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeLog {
    /// One per document that started the episode (a reload starts it again, same seed).
    pub starts: Vec<Started>,
    /// The first end reported; later ones belong to episodes nobody asked for.
    pub end: Option<Ended>,
    pub failed: Option<String>,
}

impl EpisodeLog {
    /// Files one report of the page's (`start`, `end`, `failed` with its JSON body).
    pub fn record(&mut self, what: &str, body: &[u8]) -> Result<(), String> {
        let bad = |e: serde_json::Error| format!("a malformed `{what}` report: {e}");
        match what {
            "start" => self.starts.push(serde_json::from_slice(body).map_err(bad)?),
            "end" => {
                let end: Ended = serde_json::from_slice(body).map_err(bad)?;
                self.end.get_or_insert(end);
            }
            "failed" => {
                let f: Failed = serde_json::from_slice(body).map_err(bad)?;
                self.failed.get_or_insert(f.reason);
            }
            other => return Err(format!("`{other}` is not an episode report")),
        }
        Ok(())
    }

    /// The reward for the report: the page's, or 0 for an episode the page never scored
    /// (the run stopped or ran out of steps first), as MiniWoB++ counts an unfinished one.
    pub fn reward(&self) -> f64 {
        self.end.as_ref().map_or(0.0, |e| e.reward)
    }

    /// The verdict's reason in words.
    pub fn reason(&self) -> String {
        match (&self.end, &self.failed) {
            (Some(e), _) => {
                let why = e
                    .reason
                    .as_deref()
                    .map(|r| format!(", {r}"))
                    .unwrap_or_default();
                format!(
                    "the page gave reward {:.3} (raw {:.3}{why})",
                    e.reward, e.raw_reward
                )
            }
            (None, Some(f)) => format!("the episode could not run: {f}"),
            (None, None) => "the episode did not end before the run did: reward 0".into(),
        }
    }
}

/// One episode's place on the server: its report path and what arrived there.
#[derive(Debug, Clone)]
pub struct Episode {
    pub(super) id: u64,
    pub(super) log: Arc<Mutex<EpisodeLog>>,
}

impl Episode {
    /// Where the page reports (`/__dreamscope/episode/ID`).
    pub fn report_path(&self) -> String {
        format!("{}/{}", super::serve::REPORT_PREFIX, self.id)
    }

    /// The init script that starts this episode with `seed` under a time limit of at
    /// least `limit` (the page's own when that is longer).
    pub fn init_script(&self, seed: u64, limit: Duration) -> String {
        let settings = serde_json::json!({
            "seed": seed,
            "limit_ms": limit.as_millis() as u64,
            "report": self.report_path(),
        });
        SCRIPT.replace("__DREAMSCOPE_EPISODE__", &settings.to_string())
    }

    pub fn log(&self) -> EpisodeLog {
        lock(&self.log).clone()
    }

    /// Waits until the page has started the episode `n` times or said it could not; the
    /// instruction of the latest start, or why there is none.
    pub async fn started(&self, n: usize, within: Duration) -> Result<String, String> {
        let deadline = tokio::time::Instant::now() + within;
        loop {
            let log = self.log();
            if let Some(f) = log.failed {
                return Err(f);
            }
            if log.starts.len() >= n
                && let Some(s) = log.starts.last()
            {
                return Ok(s.utterance.clone());
            }
            if tokio::time::Instant::now() >= deadline {
                return Err(format!(
                    "the page did not start its episode within {:.0} s",
                    within.as_secs_f64()
                ));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// The watch of a run on this episode whose task is `instruction`.
    pub fn watch(&self, instruction: &str) -> EpisodeEnd {
        EpisodeEnd {
            episode: self.clone(),
            instruction: instruction.to_string(),
        }
    }
}

/// Ends a run when the page scored its episode, could not run it, or (after a reload)
/// shows another instruction than the one the agent was given.
pub struct EpisodeEnd {
    episode: Episode,
    instruction: String,
}

impl EpisodeEnd {
    /// Whether the latest document asks for something else than the agent's task: the
    /// page's problem did not follow its seed, and acting on would score the wrong task.
    pub fn instruction_changed(&self) -> bool {
        self.episode
            .log()
            .starts
            .last()
            .is_some_and(|s| s.utterance != self.instruction)
    }
}

#[async_trait]
impl EpisodeWatch for EpisodeEnd {
    async fn ended(&self) -> bool {
        let log = self.episode.log();
        log.end.is_some() || log.failed.is_some() || self.instruction_changed()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode() -> Episode {
        Episode {
            id: 7,
            log: Arc::default(),
        }
    }

    #[test]
    fn seeds_count_up_from_the_first_per_episode_and_ids_name_the_episode() {
        assert_eq!(seed_of(100, 1), 100);
        assert_eq!(seed_of(100, 3), 102);
        assert_eq!(episode_id("click-button", 2), "click-button#2");
    }

    #[test]
    fn the_first_end_is_the_reward_and_an_unscored_episode_counts_zero() {
        let mut log = EpisodeLog::default();
        assert_eq!(log.reward(), 0.0);
        assert!(log.reason().contains("did not end"), "{}", log.reason());
        log.record(
            "start",
            br#"{"utterance":"Click on the \"ok\" button.","limit_ms":600000}"#,
        )
        .unwrap();
        log.record("end", br#"{"reward":0.75,"raw_reward":1,"reason":null}"#)
            .unwrap();
        log.record(
            "end",
            br#"{"reward":-1,"raw_reward":-1,"reason":"timed out"}"#,
        )
        .unwrap();
        assert_eq!(log.reward(), 0.75);
        assert_eq!(log.reason(), "the page gave reward 0.750 (raw 1.000)");
        assert!(log.record("end", b"{").is_err());
        assert!(log.record("restart", b"{}").is_err());
    }

    #[test]
    fn the_init_script_carries_the_seed_limit_and_report_path() {
        let s = episode().init_script(42, Duration::from_secs(600));
        assert!(
            s.contains(r#"{"limit_ms":600000,"report":"/__dreamscope/episode/7","seed":42}"#),
            "{s}"
        );
        assert!(!s.contains("__DREAMSCOPE_EPISODE__"));
    }

    #[tokio::test]
    async fn the_watch_ends_on_a_score_a_failure_or_another_instruction() {
        let e = episode();
        let watch = e.watch("Click on the \"ok\" button.");
        assert!(!watch.ended().await, "nothing reported yet");
        let start = |u: &str| format!(r#"{{"utterance":"{u}","limit_ms":1}}"#);
        e.log
            .lock()
            .unwrap()
            .record("start", start(r#"Click on the \"ok\" button."#).as_bytes())
            .unwrap();
        assert!(!watch.ended().await, "running");
        e.log
            .lock()
            .unwrap()
            .record("start", start("Click on the link.").as_bytes())
            .unwrap();
        assert!(watch.instruction_changed());
        assert!(watch.ended().await, "a reload showed another problem");

        let e = episode();
        let watch = e.watch("x");
        e.log
            .lock()
            .unwrap()
            .record("failed", br#"{"reason":"no start screen"}"#)
            .unwrap();
        assert!(watch.ended().await);
        assert_eq!(
            e.started(1, Duration::ZERO).await.unwrap_err(),
            "no start screen"
        );
    }
}
