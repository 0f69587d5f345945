//! `dreamscope explore`: the paper's data synthesis for world models
//! (WebDreamer §3.2, appendix C). Random walks from seed URLs interact
//! with real pages (click, hover, type, select; nothing irreversible, never
//! off the seed's site); each interaction's page before and after is
//! observed, described (a referring expression for the element, a
//! functional description of the change) and written as a training
//! instance. The output folder resumes after a kill ([`store`]).

pub mod blocked;
pub mod describe;
pub mod mark;
pub mod outcome;
pub mod phrasing;
pub mod query;
pub mod seeds;
pub mod store;
pub mod summary;
pub mod walk;

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU32, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard};

use crate::browser::{Browser, BrowserError, ObserveOptions};
use crate::domain::diff::diff;
use crate::domain::{Action, Observation};
use crate::lock::lock;
use crate::planner::gate::{Autonomy, GateRules};
use crate::splitmix;

use describe::{DescribeError, Describer, Transition};
use outcome::{DropReason, WalkEnding};
use query::QueryWriter;
use seeds::Seed;
use store::{Progress, Record, Resume, Side, Store, StoreError, WalkEnd, site_of};
use walk::{ActionMix, Interaction, Preferences, WalkMemory, choose};

#[derive(Debug, Clone)]
pub struct ExploreSettings {
    /// Instances a walk collects.
    pub steps: usize,
    /// Walks from each seed.
    pub walks: usize,
    /// Instances per site (host), over all of its seeds' walks.
    pub max_per_site: usize,
    pub mix: ActionMix,
    pub preferences: Preferences,
    /// Makes the walks' choices repeatable.
    pub rng_seed: u64,
    /// Interactions a walk may try per instance before it gives up.
    pub attempts_per_step: usize,
    /// Describer failures in a row that end the run (a model that is down).
    pub max_describer_failures: u32,
    /// The chance that a step scrolls down first, when the page goes on
    /// below the viewport (walks otherwise see only the top of each page).
    pub scroll_chance: f64,
}

impl Default for ExploreSettings {
    fn default() -> ExploreSettings {
        ExploreSettings {
            steps: 10,
            walks: 1,
            max_per_site: 1000,
            mix: ActionMix::default(),
            preferences: Preferences::default(),
            rng_seed: 0,
            attempts_per_step: 3,
            max_describer_failures: 3,
            scroll_chance: 0.1,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ExploreError {
    #[error("the browser closed or crashed")]
    BrowserLost,
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("the describer failed {count} times in a row, the last time: {last}")]
    Describer { count: u32, last: DescribeError },
}

/// What the run reports as it goes.
#[derive(Debug, Clone)]
pub enum ExploreEvent {
    /// A transition was kept.
    Instance {
        done: usize,
        total: usize,
        id: String,
        action: String,
    },
    /// A walk ended: walks `done` of `total`, and the instances so far.
    WalkEnded {
        done: usize,
        total: usize,
        instances: usize,
        instances_total: usize,
        end: WalkEnd,
    },
}

/// The id of a transition: seed, walk and step.
pub fn instance_id(seed: usize, walk: usize, step: usize) -> String {
    format!("s{seed:04}-w{walk:03}-{step:03}")
}

/// `url`'s path and query on `seed`'s origin: a resumed walk goes on where
/// it was even when the site now listens elsewhere (a sandbox's new port).
fn rebase(url: &str, seed: &str) -> String {
    match (url::Url::parse(url), url::Url::parse(seed)) {
        (Ok(u), Ok(mut s)) => {
            s.set_path(u.path());
            s.set_query(u.query());
            s.to_string()
        }
        _ => seed.to_string(),
    }
}

fn lost(e: &BrowserError) -> bool {
    matches!(e, BrowserError::Closed)
}

/// Whether `url` stays on `site` (or one of its subdomains).
fn on_site(url: &str, site: &str) -> bool {
    site_of(url).is_some_and(|s| s == site || s.ends_with(&format!(".{site}")))
}

pub struct Explorer<'a> {
    pub browser: &'a dyn Browser,
    pub describer: &'a dyn Describer,
    pub queries: &'a dyn QueryWriter,
    pub settings: &'a ExploreSettings,
}

/// The state of one walk while it runs.
struct WalkRun<'s> {
    seed: &'s Seed,
    walk: usize,
    host: String,
    gate: GateRules,
    step: usize,
    end: WalkEnd,
    before: Observation,
    /// The before screenshot's file, once written (the previous transition's after).
    before_image: Option<String>,
    memory: WalkMemory,
}

impl WalkRun<'_> {
    fn drop_one(&mut self, why: DropReason) {
        *self.end.dropped.entry(why).or_default() += 1;
    }
}

/// What the workers of one run share: the folder, the walks still to do
/// and the counts. Locks are held only for file writes and counters, never
/// across a browser or model call.
pub struct Run {
    store: Mutex<Store>,
    resume: Mutex<Resume>,
    queue: Mutex<VecDeque<(Seed, usize)>>,
    done: AtomicUsize,
    total: usize,
    walks_done: AtomicUsize,
    walks_total: usize,
    describer_failures: AtomicU32,
}

impl Run {
    /// The walks of `seeds` the folder has not ended, in seed order.
    pub fn new(seeds: &[Seed], settings: &ExploreSettings, store: Store, resume: Resume) -> Run {
        let walks: Vec<(Seed, usize)> = seeds
            .iter()
            .flat_map(|s| (0..settings.walks).map(move |w| (s.clone(), w)))
            .collect();
        let done = walks
            .iter()
            .map(|(s, w)| {
                resume
                    .walks
                    .get(&(s.index, *w))
                    .map_or(0, |p| p.instances)
                    .min(settings.steps)
            })
            .sum();
        let ended = walks
            .iter()
            .filter(|(s, w)| resume.ended.contains(&(s.index, *w)))
            .count();
        let walks_total = walks.len();
        let queue = walks
            .into_iter()
            .filter(|(s, w)| !resume.ended.contains(&(s.index, *w)))
            .collect();
        Run {
            store: Mutex::new(store),
            resume: Mutex::new(resume),
            queue: Mutex::new(queue),
            done: AtomicUsize::new(done),
            total: walks_total * settings.steps,
            walks_done: AtomicUsize::new(ended),
            walks_total,
            describer_failures: AtomicU32::new(0),
        }
    }

    /// The folder, for writing what is derived from it at the end.
    pub fn store(&self) -> MutexGuard<'_, Store> {
        lock(&self.store)
    }

    /// Walks not yet taken by a worker.
    pub fn walks_left(&self) -> usize {
        lock(&self.queue).len()
    }

    fn instances_on(&self, host: &str) -> usize {
        lock(&self.resume).per_host.get(host).copied().unwrap_or(0)
    }
}

impl Explorer<'_> {
    /// Takes walks from the run until none is left: walks the folder holds
    /// part of go on where they stopped. Several explorers (each with its
    /// own browser) may work on one run at once. A lost browser ends the
    /// call early and puts its walk back: call again with a new browser.
    pub async fn work(
        &self,
        run: &Run,
        on_event: &(dyn Fn(ExploreEvent) + Sync),
    ) -> Result<(), ExploreError> {
        loop {
            let next = lock(&run.queue).pop_front();
            let Some((seed, walk)) = next else {
                return Ok(());
            };
            let progress = lock(&run.resume)
                .walks
                .get(&(seed.index, walk))
                .cloned()
                .unwrap_or_default();
            let end = match self.walk(&seed, walk, progress, run, on_event).await {
                Ok(end) => end,
                Err(e) => {
                    if matches!(e, ExploreError::BrowserLost) {
                        lock(&run.queue).push_front((seed, walk));
                    }
                    return Err(e);
                }
            };
            lock(&run.store).end_walk(&end)?;
            lock(&run.resume).ended.insert((seed.index, walk));
            let done = run.walks_done.fetch_add(1, Ordering::SeqCst) + 1;
            on_event(ExploreEvent::WalkEnded {
                done,
                total: run.walks_total,
                instances: run.done.load(Ordering::SeqCst),
                instances_total: run.total,
                end,
            });
        }
    }

    async fn observe(&self) -> Result<Observation, BrowserError> {
        Ok(self.observe_dismissing().await?.0)
    }

    /// Observes the page, first answering with Cancel any dialog that holds
    /// it (a walk never accepts one: OK may delete, send or leave, and
    /// nobody is there to ask); also says how many it dismissed.
    async fn observe_dismissing(&self) -> Result<(Observation, usize), BrowserError> {
        let mut dismissed = 0;
        loop {
            let obs = self
                .browser
                .observe(ObserveOptions::with_screenshot())
                .await?
                .0;
            // A page that asks again after every Cancel is observed as it is.
            let Some(dialog) = obs.dialog.as_ref().filter(|_| dismissed < 3) else {
                return Ok((obs, dismissed));
            };
            tracing::info!("explore: dismissing the {} on {}", dialog.short(), obs.url);
            self.browser.execute(&Action::DismissDialog).await?;
            dismissed += 1;
        }
    }

    /// Opens `url` and observes it; `Ok(None)` when that failed for a
    /// reason the walk survives (it is recorded in `run.end`).
    async fn open(&self, url: &str) -> Result<Option<Observation>, ExploreError> {
        let opened = match self.browser.goto(url).await {
            Ok(_) => self.observe().await,
            Err(e) => Err(e),
        };
        match opened {
            Ok(obs) => Ok(Some(obs)),
            Err(e) if lost(&e) => Err(ExploreError::BrowserLost),
            Err(e) => {
                tracing::warn!("explore: opening {url}: {e}");
                Ok(None)
            }
        }
    }

    async fn walk(
        &self,
        seed: &Seed,
        walk: usize,
        progress: Progress,
        shared: &Run,
        on_event: &(dyn Fn(ExploreEvent) + Sync),
    ) -> Result<WalkEnd, ExploreError> {
        let settings = self.settings;
        let host = site_of(&seed.url).unwrap_or_default();
        let mut end = WalkEnd {
            seed: seed.index,
            walk,
            instances: progress.instances,
            ..WalkEnd::default()
        };
        if progress.instances >= settings.steps {
            end.end = WalkEnding::Done;
            return Ok(end);
        }
        let start = match &progress.last_url {
            Some(url) => rebase(url, &seed.url),
            None => seed.url.clone(),
        };
        let Some(before) = self.open(&start).await? else {
            end.end = WalkEnding::Failed;
            end.reason = Some(format!("{start} could not be opened"));
            return Ok(end);
        };
        let mut run = WalkRun {
            seed,
            walk,
            gate: GateRules::for_start(Autonomy::Auto, &seed.url, &[]),
            host,
            step: progress.instances,
            end,
            before,
            before_image: None,
            memory: WalkMemory::default(),
        };
        if let Some(why) = blocked::blocked(&run.before) {
            run.end.end = WalkEnding::Blocked;
            run.end.reason = Some(why);
            return Ok(run.end);
        }
        let budget = settings.steps * settings.attempts_per_step.max(1);
        // Scrolls are not interactions, but even an endless page ends.
        let scroll_budget = budget * 4;
        let mut attempts = 0;
        // Every try, scrolls included, draws from its own stream.
        let mut tries = 0;
        while run.step < settings.steps {
            if attempts >= budget {
                run.end.end = WalkEnding::Attempts;
                run.end.reason = Some(format!(
                    "{attempts} interactions gave {} instances",
                    run.step
                ));
                break;
            }
            // Workers check and count apart: at most one instance per
            // worker over the budget.
            if shared.instances_on(&run.host) >= settings.max_per_site {
                run.end.end = WalkEnding::SiteBudget;
                break;
            }
            tries += 1;
            let scrolls = run.end.scrolls;
            let kept = self.interact(&mut run, tries, shared).await?;
            if run.end.scrolls == scrolls || run.end.scrolls > scroll_budget as u64 {
                attempts += 1;
            }
            if let Some((id, action)) = kept {
                *lock(&shared.resume)
                    .per_host
                    .entry(run.host.clone())
                    .or_default() += 1;
                let done = shared.done.fetch_add(1, Ordering::SeqCst) + 1;
                on_event(ExploreEvent::Instance {
                    done,
                    total: shared.total,
                    id,
                    action,
                });
            }
            if matches!(run.end.end, WalkEnding::Blocked | WalkEnding::Failed) {
                break;
            }
        }
        run.end.instances = run.step;
        Ok(run.end)
    }

    /// One interaction of a walk; returns the kept instance's id and action.
    async fn interact(
        &self,
        run: &mut WalkRun<'_>,
        attempt: usize,
        shared: &Run,
    ) -> Result<Option<(String, String)>, ExploreError> {
        let settings = self.settings;
        // Every step of every walk draws from its own repeatable stream.
        let mut rng = fastrand::Rng::with_seed(splitmix::combine(&[
            settings.rng_seed,
            run.seed.index as u64,
            run.walk as u64,
            run.step as u64,
            attempt as u64,
        ]));
        let more_below = run.before.scroll.percent_seen() < 100;
        if more_below && rng.f64() < settings.scroll_chance {
            self.scroll_down(run).await?;
            return Ok(None);
        }
        let Some(choice) = choose(
            &run.before,
            &run.memory,
            &settings.mix,
            settings.preferences,
            &run.gate,
            &mut rng,
        ) else {
            if more_below {
                // Nothing safe in view; the rest of the page may have it.
                self.scroll_down(run).await?;
                return Ok(None);
            }
            // A dead end: nothing here is safe to touch. Back to the seed.
            run.drop_one(DropReason::NoSafeControl);
            let seed = run.seed;
            self.restart(run, &seed.url).await?;
            return Ok(None);
        };
        let Some(element) = run.before.element(choice.id).cloned() else {
            return Ok(None);
        };
        let text = match choice.interaction {
            Interaction::Type => {
                let seed = rng.u64(..);
                let text = match self.queries.query(&run.before, &element, seed).await {
                    Ok((text, cost)) => {
                        run.end.llm.add(&cost);
                        text
                    }
                    Err(e) => {
                        tracing::warn!(
                            "explore: the query writer failed ({e}); page words instead"
                        );
                        query::page_words(&run.before, seed)
                    }
                };
                // A model that repeats itself would stall the walk on one page.
                let text = if run.memory.repeats(&element, &text) {
                    query::page_words(&run.before, seed ^ attempt as u64)
                } else {
                    text
                };
                run.memory.typed.insert(text.clone());
                Some(text)
            }
            Interaction::Select => choice.option.clone(),
            Interaction::Click | Interaction::Hover => None,
        };
        let action = choice.action(text.as_deref().unwrap_or(""));
        if let Err(e) = self.browser.execute(&action).await {
            if lost(&e) {
                return Err(ExploreError::BrowserLost);
            }
            tracing::info!("explore: `{action}` failed: {e}");
            run.drop_one(DropReason::Failed);
            self.reobserve(run).await?;
            return Ok(None);
        }
        let after = match self.observe_dismissing().await {
            // What follows a dismissed dialog is not what the action did.
            Ok((obs, dismissed)) if dismissed > 0 => {
                run.drop_one(DropReason::Dialog);
                run.before = obs;
                run.before_image = None;
                return Ok(None);
            }
            Ok((obs, _)) => obs,
            Err(e) if lost(&e) => return Err(ExploreError::BrowserLost),
            Err(e) => {
                tracing::info!("explore: observing after `{action}`: {e}");
                run.drop_one(DropReason::Failed);
                let url = run.before.url.clone();
                self.restart(run, &url).await?;
                return Ok(None);
            }
        };
        if let Some(why) = blocked::blocked(&after) {
            run.drop_one(DropReason::Blocked);
            run.end.end = WalkEnding::Blocked;
            run.end.reason = Some(why);
            return Ok(None);
        }
        if !on_site(&after.url, &run.host) {
            run.drop_one(DropReason::OffSite);
            let url = run.before.url.clone();
            self.restart(run, &url).await?;
            return Ok(None);
        }
        let change = diff(&run.before, &after);
        // A change only the pixels show is kept for a describer that sees them.
        let same_picture =
            !self.describer.sees_pixels() || run.before.screenshot == after.screenshot;
        if change.is_empty() && same_picture {
            run.drop_one(DropReason::NoChange);
            // The picture on disk is still the page's when no pixel moved.
            if run.before.screenshot != after.screenshot {
                run.before_image = None;
            }
            run.before = after;
            return Ok(None);
        }
        let transition = Transition {
            before: &run.before,
            after: &after,
            action: &action,
            element: &element,
            diff: &change,
        };
        let description = match self.describer.describe(&transition).await {
            Ok((d, cost)) => {
                run.end.llm.add(&cost);
                shared.describer_failures.store(0, Ordering::SeqCst);
                d
            }
            Err(e) => {
                let failures = shared.describer_failures.fetch_add(1, Ordering::SeqCst) + 1;
                if failures >= settings.max_describer_failures {
                    return Err(ExploreError::Describer {
                        count: failures,
                        last: e,
                    });
                }
                tracing::warn!("explore: describing `{action}`: {e}");
                run.drop_one(DropReason::DescriberFailed);
                run.before = after;
                run.before_image = None;
                return Ok(None);
            }
        };
        let id = instance_id(run.seed.index, run.walk, run.step);
        let png = |obs: &Observation| {
            obs.screenshot
                .as_ref()
                .map(|s| s.png.clone())
                .unwrap_or_default()
        };
        let before_image = match run.before_image.take() {
            Some(path) => path,
            None => lock(&shared.store).write_image(&format!("{id}-before"), &png(&run.before))?,
        };
        let after_image = lock(&shared.store).write_image(&format!("{id}-after"), &png(&after))?;
        let phrasing = rng.usize(..phrasing::PHRASINGS.len());
        let prompt = phrasing::prompt(
            phrasing,
            &phrasing::action_phrase(choice.interaction, &description.element, text.as_deref()),
        );
        let record = Record {
            id: id.clone(),
            seed: run.seed.index,
            seed_url: run.seed.url.clone(),
            walk: run.walk,
            step: run.step,
            interaction: choice.interaction,
            action: action.to_string(),
            text,
            element: element.clone(),
            response: description.change.clone(),
            description,
            described_by: self.describer.source().to_string(),
            phrasing,
            prompt,
            before: Side {
                image: before_image,
                observation: run.before.clone(),
            },
            after: Side {
                image: after_image.clone(),
                observation: after.clone(),
            },
            diff: change,
        };
        lock(&shared.store).append(&record)?;
        run.step += 1;
        run.memory.remember(&element, &run.before, &after);
        run.before = after;
        run.before_image = Some(after_image);
        self.leave_extra_tabs(run).await?;
        Ok(Some((id, record.action)))
    }

    /// Scrolls down to reach what is below the fold. Not an instance: the
    /// training data's actions are click, hover, type and select.
    async fn scroll_down(&self, run: &mut WalkRun<'_>) -> Result<(), ExploreError> {
        let down = Action::Scroll {
            direction: crate::domain::ScrollDirection::Down,
        };
        match self.browser.execute(&down).await {
            Err(e) if lost(&e) => return Err(ExploreError::BrowserLost),
            Err(e) => tracing::info!("explore: scrolling: {e}"),
            Ok(_) => run.end.scrolls += 1,
        }
        // What scrolling brings into view did not appear because of an action.
        run.memory.fresh.clear();
        self.reobserve(run).await
    }

    /// Observes the page again (after a failed interaction it may differ).
    async fn reobserve(&self, run: &mut WalkRun<'_>) -> Result<(), ExploreError> {
        match self.observe().await {
            Ok(obs) => {
                run.before = obs;
                run.before_image = None;
                Ok(())
            }
            Err(e) if lost(&e) => Err(ExploreError::BrowserLost),
            Err(_) => {
                let seed = run.seed;
                self.restart(run, &seed.url).await
            }
        }
    }

    /// Goes to `url` (or, failing that, the seed) and starts remembering anew.
    async fn restart(&self, run: &mut WalkRun<'_>, url: &str) -> Result<(), ExploreError> {
        let obs = match self.open(url).await? {
            Some(obs) => Some(obs),
            None if url != run.seed.url => self.open(&run.seed.url).await?,
            None => None,
        };
        match obs {
            Some(obs) => {
                run.before = obs;
                run.before_image = None;
                // What was typed stays remembered: the walk goes on.
                run.memory.fresh.clear();
                run.memory.visited.clear();
            }
            None => {
                run.end.end = WalkEnding::Failed;
                run.end.reason = Some(format!("{} could not be opened again", run.seed.url));
            }
        }
        Ok(())
    }

    /// A link that opened a tab was followed into it; close the others so
    /// the walk never holds more than one tab.
    async fn leave_extra_tabs(&self, run: &mut WalkRun<'_>) -> Result<(), ExploreError> {
        if run.before.tabs.len() <= 1 {
            return Ok(());
        }
        for _ in 1..run.before.tabs.len() {
            if let Err(e) = self.browser.execute(&Action::CloseTab).await {
                if lost(&e) {
                    return Err(ExploreError::BrowserLost);
                }
                break;
            }
        }
        self.reobserve(run).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resumed_walks_go_on_at_the_same_path_on_the_seeds_origin() {
        assert_eq!(
            rebase("http://127.0.0.1:4000/p/12?x=1", "http://127.0.0.1:5000/"),
            "http://127.0.0.1:5000/p/12?x=1"
        );
        assert_eq!(rebase("nonsense", "http://h.example/"), "http://h.example/");
    }

    #[test]
    fn the_site_includes_its_subdomains_only() {
        assert!(on_site("http://shop.example/a", "shop.example"));
        assert!(on_site("https://www.shop.example/", "shop.example"));
        assert!(!on_site("https://evilshop.example/", "shop.example"));
        assert!(!on_site("about:blank", "shop.example"));
        // On one host, the port tells sites apart.
        assert!(on_site("http://127.0.0.1:4000/p", "127.0.0.1:4000"));
        assert!(!on_site("http://127.0.0.1:4001/", "127.0.0.1:4000"));
        assert_eq!(instance_id(3, 1, 4), "s0003-w001-004");
    }
}
