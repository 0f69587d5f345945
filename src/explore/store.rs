//! The output folder of `dreamscope explore`, written so that a killed run
//! continues where it stopped:
//!
//! - `explore.json`: the settings; a resumed run must use the same ones.
//! - `transitions.jsonl`: the journal, one transition per line (both
//!   observations, the action, the description, the instance's prompt),
//!   appended and flushed after its images are on disk.
//! - `walks.jsonl`: one line per finished walk (how it ended, what it dropped).
//! - `images/`: the screenshots before and after each transition.
//! - `train.jsonl`: the instances in the public Dreamer data's fields
//!   (`prompt`, `image`, `response`, `action`), `image` a path relative to
//!   the folder (or the PNG in base64 when asked). Rewritten from the
//!   journal at the end of every run.
//! - `summary.json`: the counts of [`Summary`](super::summary::Summary).
//!
//! A torn last line (the run was killed while writing it) is cut off when
//! the folder is opened again; its walk step is then done again.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::{File, OpenOptions};
use std::io::{BufRead as _, BufReader, BufWriter, Seek as _, SeekFrom, Write as _};
use std::path::{Path, PathBuf};

use base64::Engine as _;
use serde::{Deserialize, Serialize};

use super::describe::Description;
use super::outcome::{DropReason, WalkEnding};
use super::seeds::Seed;
use super::walk::{ActionMix, Interaction};
use crate::domain::Element;
use crate::domain::Observation;
use crate::domain::diff::ObservationDiff;
use crate::planner::report::LlmTotals;
use crate::shard::Shard;

pub const FORMAT: u32 = 1;

/// What must not change between a run and its resumption.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub steps: usize,
    pub walks: usize,
    pub max_per_site: usize,
    pub mix: ActionMix,
    pub rng_seed: u64,
    /// `I/N` when the run is one shard of a batch array.
    pub shard: String,
    /// The seed file's distinct URLs, in order (a seed's number indexes it).
    pub seeds: Vec<String>,
}

impl Manifest {
    /// The settings of a run over `seeds` (all of the file's, not only the shard's).
    pub fn of_run(settings: &super::ExploreSettings, shard: Shard, seeds: &[Seed]) -> Manifest {
        Manifest {
            format: FORMAT,
            steps: settings.steps,
            walks: settings.walks,
            max_per_site: settings.max_per_site,
            mix: settings.mix,
            rng_seed: settings.rng_seed,
            shard: shard.to_string(),
            seeds: seeds.iter().map(|s| s.url.clone()).collect(),
        }
    }
}

/// One side of a transition.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Side {
    /// The screenshot, relative to the output folder.
    pub image: String,
    pub observation: Observation,
}

/// One transition as the journal keeps it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Record {
    /// `s0003-w001-004`: seed, walk, step; unique in a folder and across shards.
    pub id: String,
    pub seed: usize,
    pub seed_url: String,
    pub walk: usize,
    /// The transition's position in its walk, from 0.
    pub step: usize,
    pub interaction: Interaction,
    /// The canonical action text (`click [12]`).
    pub action: String,
    /// The typed text or the chosen option.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub text: Option<String>,
    pub element: Element,
    pub description: Description,
    /// `model` (the describer role) or `observed` (offline, from the difference).
    pub described_by: String,
    pub phrasing: usize,
    pub prompt: String,
    pub response: String,
    pub before: Side,
    pub after: Side,
    pub diff: ObservationDiff,
}

/// A training instance with the fields of the public Dreamer data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Instance {
    pub prompt: String,
    /// The screenshot before the action, relative to the output folder.
    pub image: String,
    pub response: String,
    /// `CLICK`, `HOVER`, `TYPE` or `SELECT`.
    pub action: String,
}

/// How a walk ended.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WalkEnd {
    pub seed: usize,
    pub walk: usize,
    /// Transitions kept over all of the walk's runs.
    pub instances: usize,
    pub end: WalkEnding,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Interactions tried and dropped, by why (in this run of the walk).
    pub dropped: BTreeMap<DropReason, u64>,
    /// Scrolls to reach what is below the fold (not instances).
    #[serde(default)]
    pub scrolls: u64,
    pub llm: LlmTotals,
}

/// The fields of a journal line that resuming and the summary need; the
/// observations are skipped rather than kept in memory.
#[derive(Debug, Clone, Deserialize)]
pub struct RecordHead {
    pub id: String,
    pub seed: usize,
    pub seed_url: String,
    pub walk: usize,
    pub step: usize,
    pub interaction: Interaction,
    pub described_by: String,
    pub prompt: String,
    pub response: String,
    pub before: SideHead,
    pub after: SideHead,
}

#[derive(Debug, Clone, Deserialize)]
pub struct SideHead {
    pub image: String,
    pub observation: UrlOnly,
}

#[derive(Debug, Clone, Deserialize)]
pub struct UrlOnly {
    pub url: String,
}

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("cannot {what} {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}, line {line}: {reason}; the folder is damaged: move the line away or use another --out", path.display())]
    Corrupt {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{} was made with other settings ({differs}); run with the same ones to continue it, or choose another --out", path.display())]
    Mismatch { path: PathBuf, differs: String },
    #[error("another dreamscope explore (pid {pid}) is writing to {}; wait for it or choose another --out", path.display())]
    Busy { path: PathBuf, pid: u32 },
}

fn io<'p>(what: &'static str, path: &'p Path) -> impl FnOnce(std::io::Error) -> StoreError + 'p {
    move |source| StoreError::Io {
        what,
        path: path.to_path_buf(),
        source,
    }
}

/// Where a walk stands in the journal.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Progress {
    /// Transitions kept so far.
    pub instances: usize,
    /// The url after the last one: where a resumed walk goes on from.
    pub last_url: Option<String>,
    /// The screenshot after the last one.
    pub last_image: Option<String>,
}

/// What the folder already holds.
#[derive(Debug, Clone, Default)]
pub struct Resume {
    /// Walks that ended, by (seed, walk).
    pub ended: HashSet<(usize, usize)>,
    /// Walks with transitions, ended or not.
    pub walks: HashMap<(usize, usize), Progress>,
    /// Transitions per site ([`site_of`] the seed), for the per-site budget.
    pub per_host: HashMap<String, usize>,
}

pub struct Store {
    dir: PathBuf,
    transitions: File,
    walks: File,
    _lock: Lock,
}

/// `.lock` holds the writer's pid while a run writes the folder.
struct Lock(PathBuf);

impl Lock {
    fn take(dir: &Path) -> Result<Lock, StoreError> {
        let path = dir.join(".lock");
        loop {
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    let _ = write!(f, "{}", std::process::id());
                    return Ok(Lock(path));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let pid: Option<u32> = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| t.trim().parse().ok());
                    match pid {
                        // A live writer other than us (a stale lock of a
                        // killed run names a pid that is gone).
                        Some(pid)
                            if pid != std::process::id()
                                && Path::new(&format!("/proc/{pid}")).exists() =>
                        {
                            return Err(StoreError::Busy {
                                path: dir.to_path_buf(),
                                pid,
                            });
                        }
                        _ => std::fs::remove_file(&path).map_err(io("remove", &path))?,
                    }
                }
                Err(e) => return Err(io("create", &path)(e)),
            }
        }
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// A site as walks and budgets know it: the host, with the port when the
/// URL names one (the sandbox's three sites share 127.0.0.1).
pub fn site_of(url: &str) -> Option<String> {
    let u = url::Url::parse(url).ok()?;
    let host = u.host_str()?.to_lowercase();
    Some(match u.port() {
        Some(port) => format!("{host}:{port}"),
        None => host,
    })
}

/// Reads a JSONL file line by line; a torn last line (no newline) is cut
/// off the file, a bad line elsewhere is an error.
fn read_lines<T: serde::de::DeserializeOwned>(
    path: &Path,
    mut each: impl FnMut(T),
) -> Result<(), StoreError> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io("read", path)(e)),
    };
    let mut reader = BufReader::new(file);
    let mut line = String::new();
    let mut good_end = 0u64;
    let mut number = 0;
    loop {
        line.clear();
        let n = reader.read_line(&mut line).map_err(io("read", path))?;
        if n == 0 {
            break;
        }
        number += 1;
        if !line.ends_with('\n') {
            // Torn by a kill: the step it held is done again.
            tracing::warn!("{}: cutting off a torn last line {number}", path.display());
            let f = OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(io("repair", path))?;
            f.set_len(good_end).map_err(io("repair", path))?;
            break;
        }
        match serde_json::from_str::<T>(&line) {
            Ok(v) => each(v),
            Err(e) => {
                return Err(StoreError::Corrupt {
                    path: path.to_path_buf(),
                    line: number,
                    reason: e.to_string(),
                });
            }
        }
        good_end += n as u64;
    }
    Ok(())
}

fn append_file(path: &Path) -> Result<File, StoreError> {
    let mut f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io("open", path))?;
    f.seek(SeekFrom::End(0)).map_err(io("open", path))?;
    Ok(f)
}

impl Store {
    /// Opens (or starts) the folder for a run with `manifest`'s settings.
    pub fn open(dir: &Path, manifest: &Manifest) -> Result<(Store, Resume), StoreError> {
        std::fs::create_dir_all(dir.join("images")).map_err(io("create", dir))?;
        let lock = Lock::take(dir)?;
        let manifest_path = dir.join("explore.json");
        match std::fs::read_to_string(&manifest_path) {
            Ok(text) => {
                let old: Manifest =
                    serde_json::from_str(&text).map_err(|e| StoreError::Corrupt {
                        path: manifest_path.clone(),
                        line: e.line(),
                        reason: e.to_string(),
                    })?;
                if let Some(differs) = differences(&old, manifest) {
                    return Err(StoreError::Mismatch {
                        path: dir.to_path_buf(),
                        differs,
                    });
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let text = serde_json::to_string_pretty(manifest).unwrap_or_default();
                std::fs::write(&manifest_path, text).map_err(io("write", &manifest_path))?;
            }
            Err(e) => return Err(io("read", &manifest_path)(e)),
        }
        let mut resume = Resume::default();
        let transitions_path = dir.join("transitions.jsonl");
        let mut seen = HashSet::new();
        let mut duplicate = None;
        read_lines(&transitions_path, |r: RecordHead| {
            if !seen.insert(r.id.clone()) {
                duplicate.get_or_insert(r.id.clone());
            }
            let progress = resume.walks.entry((r.seed, r.walk)).or_default();
            progress.instances += 1;
            progress.last_url = Some(r.after.observation.url.clone());
            progress.last_image = Some(r.after.image);
            // Budgets count by the seed's host, as the walks do.
            if let Some(host) = site_of(&r.seed_url) {
                *resume.per_host.entry(host).or_default() += 1;
            }
        })?;
        if let Some(id) = duplicate {
            return Err(StoreError::Corrupt {
                path: transitions_path,
                line: 0,
                reason: format!("the transition {id} is there twice"),
            });
        }
        let walks_path = dir.join("walks.jsonl");
        read_lines(&walks_path, |w: WalkEnd| {
            resume.ended.insert((w.seed, w.walk));
        })?;
        let store = Store {
            transitions: append_file(&transitions_path)?,
            walks: append_file(&walks_path)?,
            dir: dir.to_path_buf(),
            _lock: lock,
        };
        Ok((store, resume))
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes a screenshot; returns its path relative to the folder.
    pub fn write_image(&self, name: &str, png: &[u8]) -> Result<String, StoreError> {
        let relative = format!("images/{name}.png");
        let path = self.dir.join(&relative);
        std::fs::write(&path, png).map_err(io("write", &path))?;
        Ok(relative)
    }

    /// Appends a transition whose images are already written.
    pub fn append(&mut self, record: &Record) -> Result<(), StoreError> {
        let path = self.dir.join("transitions.jsonl");
        let mut line = serde_json::to_string(record).map_err(|e| StoreError::Corrupt {
            path: path.clone(),
            line: 0,
            reason: e.to_string(),
        })?;
        line.push('\n');
        // One write, so a kill tears at most this line.
        self.transitions
            .write_all(line.as_bytes())
            .and_then(|_| self.transitions.flush())
            .map_err(io("append to", &path))
    }

    pub fn end_walk(&mut self, end: &WalkEnd) -> Result<(), StoreError> {
        let path = self.dir.join("walks.jsonl");
        let mut line = serde_json::to_string(end).unwrap_or_default();
        line.push('\n');
        self.walks
            .write_all(line.as_bytes())
            .and_then(|_| self.walks.flush())
            .map_err(io("append to", &path))
    }

    /// Rewrites `train.jsonl` from the journal, handing each transition's
    /// head to `each` on the way (one pass, however big the journal);
    /// returns the number of instances. `image` is the screenshot's path
    /// relative to the folder, or with `embed_images` the PNG itself in
    /// base64 (the public Dreamer data's form; one file to move, but large).
    pub fn write_training(
        &self,
        embed_images: bool,
        mut each: impl FnMut(&RecordHead),
    ) -> Result<usize, StoreError> {
        let path = self.dir.join("train.jsonl");
        let tmp = self.dir.join("train.jsonl.tmp");
        let file = File::create(&tmp).map_err(io("write", &tmp))?;
        let mut out = BufWriter::new(file);
        let mut count = 0;
        let mut failure = None;
        read_lines(&self.dir.join("transitions.jsonl"), |r: RecordHead| {
            each(&r);
            let image = if embed_images {
                let png = self.dir.join(&r.before.image);
                match std::fs::read(&png) {
                    Ok(bytes) => base64::engine::general_purpose::STANDARD.encode(bytes),
                    Err(e) => {
                        failure.get_or_insert(io("read", &png)(e));
                        return;
                    }
                }
            } else {
                r.before.image
            };
            let instance = Instance {
                prompt: r.prompt,
                image,
                response: r.response,
                action: r.interaction.upper().to_string(),
            };
            let written = serde_json::to_writer(&mut out, &instance)
                .map_err(std::io::Error::other)
                .and_then(|_| out.write_all(b"\n"));
            match written {
                Ok(()) => count += 1,
                Err(e) => {
                    failure.get_or_insert(io("write", &tmp)(e));
                }
            }
        })?;
        if let Some(e) = failure {
            return Err(e);
        }
        out.flush().map_err(io("write", &tmp))?;
        drop(out);
        std::fs::rename(&tmp, &path).map_err(io("write", &path))?;
        Ok(count)
    }
}

/// Reads every walk's end (for the summary).
pub fn read_walk_ends(dir: &Path, each: impl FnMut(WalkEnd)) -> Result<(), StoreError> {
    read_lines(&dir.join("walks.jsonl"), each)
}

fn differences(old: &Manifest, new: &Manifest) -> Option<String> {
    let mut out = Vec::new();
    if old.format != new.format {
        out.push(format!("format {} here, {} now", old.format, new.format));
    }
    if old.steps != new.steps {
        out.push(format!("--steps {} then, {} now", old.steps, new.steps));
    }
    if old.walks != new.walks {
        out.push(format!("--walks {} then, {} now", old.walks, new.walks));
    }
    if old.max_per_site != new.max_per_site {
        out.push(format!(
            "--max-per-site {} then, {} now",
            old.max_per_site, new.max_per_site
        ));
    }
    if old.mix != new.mix {
        out.push("another --mix".into());
    }
    if old.rng_seed != new.rng_seed {
        out.push(format!(
            "--rng-seed {} then, {} now",
            old.rng_seed, new.rng_seed
        ));
    }
    if old.shard != new.shard {
        out.push(format!("--shard {} then, {} now", old.shard, new.shard));
    }
    // Seed URLs may move (a sandbox on another port) but not change in number.
    if old.seeds.len() != new.seeds.len() {
        out.push(format!(
            "{} seeds then, {} now",
            old.seeds.len(),
            new.seeds.len()
        ));
    }
    (!out.is_empty()).then(|| out.join("; "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest() -> Manifest {
        Manifest {
            format: FORMAT,
            steps: 3,
            walks: 1,
            max_per_site: 100,
            mix: ActionMix::default(),
            rng_seed: 0,
            shard: "1/1".into(),
            seeds: vec!["http://127.0.0.1:9/".into()],
        }
    }

    fn record(id: &str, step: usize) -> Record {
        let side = |image: &str, url: &str| Side {
            image: image.into(),
            observation: Observation {
                url: url.into(),
                ..Observation::default()
            },
        };
        Record {
            id: id.into(),
            seed: 0,
            seed_url: "http://127.0.0.1:9/".into(),
            walk: 0,
            step,
            interaction: Interaction::Click,
            action: "click [1]".into(),
            text: None,
            element: Element::default(),
            description: Description {
                element: "the link".into(),
                change: "x".into(),
            },
            described_by: "observed".into(),
            phrasing: 0,
            prompt: "p <image>".into(),
            response: "r".into(),
            before: side("images/b.png", "http://127.0.0.1:9/"),
            after: side("images/a.png", &format!("http://127.0.0.1:9/p{step}")),
            diff: ObservationDiff::default(),
        }
    }

    #[test]
    fn a_torn_last_line_is_cut_and_the_rest_resumes() {
        let tmp = tempfile::tempdir().unwrap();
        {
            let (mut store, resume) = Store::open(tmp.path(), &manifest()).unwrap();
            assert!(resume.walks.is_empty());
            store.append(&record("s0000-w000-000", 0)).unwrap();
            store.append(&record("s0000-w000-001", 1)).unwrap();
        }
        let path = tmp.path().join("transitions.jsonl");
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(br#"{"id":"s0000-w000-002","se"#).unwrap();
        drop(f);
        let (mut store, resume) = Store::open(tmp.path(), &manifest()).unwrap();
        let p = &resume.walks[&(0, 0)];
        assert_eq!(p.instances, 2);
        assert_eq!(p.last_url.as_deref(), Some("http://127.0.0.1:9/p1"));
        assert_eq!(resume.per_host["127.0.0.1:9"], 2);
        store.append(&record("s0000-w000-002", 2)).unwrap();
        let mut steps = Vec::new();
        assert_eq!(
            store.write_training(false, |r| steps.push(r.step)).unwrap(),
            3
        );
        assert_eq!(steps, [0, 1, 2]);
        let train = std::fs::read_to_string(tmp.path().join("train.jsonl")).unwrap();
        let first: serde_json::Value = serde_json::from_str(train.lines().next().unwrap()).unwrap();
        let keys: Vec<&String> = first.as_object().unwrap().keys().collect();
        assert_eq!(keys, ["action", "image", "prompt", "response"]);
        assert_eq!(first["action"], "CLICK");
    }

    #[test]
    fn other_settings_or_a_live_writer_are_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let (store, _) = Store::open(tmp.path(), &manifest()).unwrap();
        drop(store);
        let other = Manifest {
            steps: 5,
            ..manifest()
        };
        let e = Store::open(tmp.path(), &other).err().unwrap();
        assert!(e.to_string().contains("--steps 3 then, 5 now"), "{e}");
        // pid 1 is always alive.
        std::fs::write(tmp.path().join(".lock"), "1").unwrap();
        let e = Store::open(tmp.path(), &manifest()).err().unwrap();
        assert!(matches!(e, StoreError::Busy { pid: 1, .. }), "{e}");
        // A lock of a process that is gone is taken over.
        std::fs::write(tmp.path().join(".lock"), "4000000000").unwrap();
        assert!(Store::open(tmp.path(), &manifest()).is_ok());
    }

    #[test]
    fn walk_lines_keep_their_names_and_unknown_ones_still_resume() {
        let tmp = tempfile::tempdir().unwrap();
        drop(Store::open(tmp.path(), &manifest()).unwrap());
        let llm = serde_json::to_string(&LlmTotals::default()).unwrap();
        // As this version writes them, and one from a version with other names.
        let known = format!(
            r#"{{"seed":0,"walk":0,"instances":2,"end":"site_budget","dropped":{{"no_change":3,"off_site":1}},"scrolls":1,"llm":{llm}}}"#
        );
        let unknown = format!(
            r#"{{"seed":0,"walk":1,"instances":0,"end":"out_of_time","dropped":{{"too_slow":2}},"llm":{llm}}}"#
        );
        std::fs::write(
            tmp.path().join("walks.jsonl"),
            format!("{known}\n{unknown}\n"),
        )
        .unwrap();
        let (_, resume) = Store::open(tmp.path(), &manifest()).unwrap();
        assert!(resume.ended.contains(&(0, 0)) && resume.ended.contains(&(0, 1)));
        let mut ends = Vec::new();
        read_walk_ends(tmp.path(), |w| ends.push(w)).unwrap();
        assert_eq!(ends[0].end, WalkEnding::SiteBudget);
        assert_eq!(ends[0].dropped[&DropReason::NoChange], 3);
        assert_eq!(serde_json::to_string(&ends[0]).unwrap(), known);
        assert_eq!(ends[1].end, WalkEnding::Other("out_of_time".into()));
        assert_eq!(ends[1].dropped[&DropReason::Other("too_slow".into())], 2);
    }

    #[test]
    fn a_damaged_middle_line_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        drop(Store::open(tmp.path(), &manifest()).unwrap());
        std::fs::write(
            tmp.path().join("walks.jsonl"),
            "{\"nonsense\":1}\n{\"also\":2}\n",
        )
        .unwrap();
        let e = Store::open(tmp.path(), &manifest()).err().unwrap();
        assert!(e.to_string().contains("walks.jsonl, line 1"), "{e}");
    }
}
