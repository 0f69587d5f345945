//! Task suites: what to do on which sandbox site, and how success is decided.
//!
//! A suite is a folder of JSON files, each an array of tasks; the built-in suite is
//! `bench/tasks/{shop,classifieds,forum}.json` compiled into the binary. Every task runs on a
//! freshly reset site (`POST /__reset`), so tasks never depend on each other.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::evaluate::Evaluator;
use crate::sandbox::Site;

/// One benchmark task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Unique within a suite: lower-case letters, digits and dashes.
    pub id: String,
    #[serde(with = "site_name")]
    pub site: Site,
    /// The path the run starts on, e.g. "/" or "/category/shoes".
    pub start: String,
    /// The task as the agent is told it.
    pub intent: String,
    pub kind: TaskKind,
    /// How many actions a careful agent needs, so results can be read by difficulty.
    pub steps_hint: u32,
    pub evaluator: Evaluator,
    /// A known-good way to finish the task over plain HTTP, so a suite can check itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solution: Option<Solution>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// Information seeking: the `stop` answer is checked.
    Info,
    /// Navigation: the final page's URL is checked.
    Navigation,
    /// State changing: the site's `/__state` is checked.
    State,
}

impl TaskKind {
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Info => "info",
            TaskKind::Navigation => "navigation",
            TaskKind::State => "state",
        }
    }

    /// Whether `evaluator` judges what this kind of task produces.
    fn fits(self, evaluator: &Evaluator) -> bool {
        matches!(
            (self, evaluator),
            (
                TaskKind::Info,
                Evaluator::AnswerExact { .. } | Evaluator::AnswerContains { .. }
            ) | (TaskKind::Navigation, Evaluator::UrlMatches { .. })
                | (TaskKind::State, Evaluator::State { .. })
        )
    }
}

/// A scripted correct run and what a wrong one looks like.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Solution {
    /// HTTP requests, in order, from a fresh site with no session; the last GET is the final page.
    #[serde(default)]
    pub steps: Vec<HttpStep>,
    /// Info tasks: the right answer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub answer: Option<String>,
    /// Info tasks: text the final page shows that proves the answer is true of the seed data.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub evidence: Vec<String>,
    /// Info tasks: a plausible wrong answer that must fail.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wrong_answer: Option<String>,
    /// Navigation tasks: a sibling page that must fail.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wrong_path: Option<String>,
    /// State tasks: a near miss (from a fresh site) that must fail; without it, the untouched
    /// seed state must fail.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wrong_steps: Vec<HttpStep>,
}

/// One request of a scripted run: `{"get": PATH}` or `{"post": PATH, "form": {..}}`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HttpStep {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub get: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub post: Option<String>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub form: BTreeMap<String, String>,
}

#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    #[error("cannot read the task suite {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("no task files (*.json) in {0}; a suite is a folder of JSON arrays of tasks")]
    Empty(PathBuf),
    #[error("{file}: not a JSON array of tasks: {source}")]
    NotAnArray {
        file: String,
        #[source]
        source: serde_json::Error,
    },
    #[error("{file}: task {task}: {source}")]
    BadTask {
        file: String,
        /// The task's id, or its position when it has none.
        task: String,
        #[source]
        source: serde_json::Error,
    },
    #[error("{file}: task {id}: {reason}")]
    Invalid {
        file: String,
        id: String,
        reason: String,
    },
    #[error("task id {id:?} is used twice: in {first} and in {second}; ids must be unique")]
    DuplicateId {
        id: String,
        first: String,
        second: String,
    },
}

/// Tasks in file order, ids unique.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Suite {
    tasks: Vec<Task>,
}

/// The built-in task files, by name; the names appear in error messages.
const BUILTIN: &[(&str, &str)] = &[
    (
        "bench/tasks/shop.json",
        include_str!("../../bench/tasks/shop.json"),
    ),
    (
        "bench/tasks/classifieds.json",
        include_str!("../../bench/tasks/classifieds.json"),
    ),
    (
        "bench/tasks/forum.json",
        include_str!("../../bench/tasks/forum.json"),
    ),
];

impl Suite {
    /// The suite compiled into dreamscope.
    pub fn builtin() -> Result<Suite, SuiteError> {
        Suite::from_files(BUILTIN.iter().map(|(n, t)| (n.to_string(), t.to_string())))
    }

    /// Every `*.json` file of `dir`, in name order (so ids and order are reproducible).
    pub fn load_dir(dir: &Path) -> Result<Suite, SuiteError> {
        let read_err = |source| SuiteError::Read {
            path: dir.to_path_buf(),
            source,
        };
        let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(read_err)?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "json") && p.is_file())
            .collect();
        paths.sort();
        if paths.is_empty() {
            return Err(SuiteError::Empty(dir.to_path_buf()));
        }
        let mut files = Vec::with_capacity(paths.len());
        for path in paths {
            let text = std::fs::read_to_string(&path).map_err(|source| SuiteError::Read {
                path: path.clone(),
                source,
            })?;
            files.push((path.display().to_string(), text));
        }
        Suite::from_files(files)
    }

    /// Parse and check named JSON texts, each an array of tasks.
    pub fn from_files(
        files: impl IntoIterator<Item = (String, String)>,
    ) -> Result<Suite, SuiteError> {
        let mut tasks = Vec::new();
        let mut seen: BTreeMap<String, String> = BTreeMap::new();
        for (file, text) in files {
            for task in parse_file(&file, &text)? {
                if let Some(first) = seen.get(&task.id) {
                    return Err(SuiteError::DuplicateId {
                        id: task.id,
                        first: first.clone(),
                        second: file,
                    });
                }
                seen.insert(task.id.clone(), file.clone());
                tasks.push(task);
            }
        }
        Ok(Suite { tasks })
    }

    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    pub fn get(&self, id: &str) -> Option<&Task> {
        self.tasks.iter().find(|t| t.id == id)
    }

    pub fn for_site(&self, site: Site) -> impl Iterator<Item = &Task> {
        self.tasks.iter().filter(move |t| t.site == site)
    }

    pub fn len(&self) -> usize {
        self.tasks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tasks.is_empty()
    }
}

fn parse_file(file: &str, text: &str) -> Result<Vec<Task>, SuiteError> {
    // Parse as loose values first so an error in one task can name that task's id.
    let raw: Vec<serde_json::Value> =
        serde_json::from_str(text).map_err(|source| SuiteError::NotAnArray {
            file: file.to_string(),
            source,
        })?;
    raw.into_iter()
        .enumerate()
        .map(|(i, value)| {
            let name = value
                .get("id")
                .and_then(serde_json::Value::as_str)
                .map_or_else(|| format!("#{} (no id)", i + 1), |id| format!("{id:?}"));
            let task: Task =
                serde_json::from_value(value).map_err(|source| SuiteError::BadTask {
                    file: file.to_string(),
                    task: name,
                    source,
                })?;
            validate(&task).map_err(|reason| SuiteError::Invalid {
                file: file.to_string(),
                id: task.id.clone(),
                reason,
            })?;
            Ok(task)
        })
        .collect()
}

/// What serde cannot check: the rules that make a task runnable and its evaluator meaningful.
fn validate(task: &Task) -> Result<(), String> {
    let id_ok = !task.id.is_empty()
        && task
            .id
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
    if !id_ok {
        return Err("the id must be lower-case letters, digits and dashes".to_string());
    }
    // A path opens on the sandbox site's own origin; anything else is judged
    // as the URL it is, so a refused scheme is named as such.
    if !task.start.starts_with('/')
        && let Some(reason) = crate::planner::gate::refused_start(&task.start)
    {
        return Err(format!("start {:?} is refused: {reason}", task.start));
    }
    if !task.start.starts_with('/') || task.start.starts_with("//") {
        return Err(format!(
            "start {:?} must be a path on the site, such as \"/\"",
            task.start
        ));
    }
    if task.intent.trim().is_empty() {
        return Err("the intent is empty".to_string());
    }
    if task.steps_hint == 0 {
        return Err("steps_hint must be at least 1".to_string());
    }
    if !task.kind.fits(&task.evaluator) {
        return Err(format!(
            "a {} task needs {} evaluator",
            task.kind.name(),
            match task.kind {
                TaskKind::Info => "an answer_exact or answer_contains",
                TaskKind::Navigation => "a url_matches",
                TaskKind::State => "a state",
            }
        ));
    }
    match &task.evaluator {
        Evaluator::AnswerExact { any_of } if any_of.is_empty() => {
            return Err("answer_exact lists no answer".to_string());
        }
        Evaluator::AnswerContains { all_of, .. } if all_of.is_empty() => {
            return Err("answer_contains lists no phrase".to_string());
        }
        Evaluator::UrlMatches { path, .. } if !path.starts_with('/') => {
            return Err(format!("url_matches path {path:?} must start with /"));
        }
        Evaluator::State { checks } if checks.is_empty() => {
            return Err("the state evaluator has no checks".to_string());
        }
        _ => {}
    }
    if let Some(solution) = &task.solution {
        for step in solution.steps.iter().chain(&solution.wrong_steps) {
            match (&step.get, &step.post) {
                (Some(p), None) | (None, Some(p)) if p.starts_with('/') => {}
                _ => {
                    return Err(
                        "each solution step needs exactly one of \"get\" or \"post\", a path"
                            .to_string(),
                    );
                }
            }
            if step.get.is_some() && !step.form.is_empty() {
                return Err("a \"get\" step takes no form; put fields in the query".to_string());
            }
        }
    }
    Ok(())
}

/// `Site` as its name ("shop"), the way users write it on the command line.
mod site_name {
    use serde::{Deserialize, Deserializer, Serializer};

    use crate::sandbox::Site;

    pub fn serialize<S: Serializer>(site: &Site, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(site.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Site, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ONE: &str = r#"[{"id": "shop-nav-shoes", "site": "shop", "start": "/", "intent": "Open the Shoes category", "kind": "navigation", "steps_hint": 1, "evaluator": {"type": "url_matches", "path": "/category/shoes"}}]"#;

    fn file(name: &str, text: &str) -> (String, String) {
        (name.to_string(), text.to_string())
    }

    fn one_with(field: &str, value: &str) -> String {
        let mut v: serde_json::Value = serde_json::from_str(ONE).expect("parses");
        v[0][field] = serde_json::from_str(value).expect("value parses");
        v.to_string()
    }

    #[test]
    fn a_task_round_trips_through_json() {
        let suite = Suite::from_files([file("a.json", ONE)]).expect("loads");
        let task = &suite.tasks()[0];
        assert_eq!(task.site, Site::Shop);
        assert_eq!(task.kind, TaskKind::Navigation);
        let text = serde_json::to_string(task).expect("serialises");
        assert!(text.contains(r#""site":"shop""#));
        let back: Task = serde_json::from_str(&text).expect("parses");
        assert_eq!(&back, task);
    }

    #[test]
    fn duplicate_ids_are_refused_naming_both_files() {
        let err =
            Suite::from_files([file("a.json", ONE), file("b.json", ONE)]).expect_err("duplicate");
        let msg = err.to_string();
        assert!(matches!(err, SuiteError::DuplicateId { .. }));
        assert!(msg.contains("shop-nav-shoes") && msg.contains("a.json") && msg.contains("b.json"));
    }

    #[test]
    fn a_bad_task_names_the_file_and_the_task_id() {
        let err = Suite::from_files([file("t.json", &one_with("site", r#""mall""#))])
            .expect_err("unknown site");
        let msg = err.to_string();
        assert!(
            msg.contains("t.json") && msg.contains("shop-nav-shoes") && msg.contains("mall"),
            "{msg}"
        );
        let err = Suite::from_files([file("t.json", &one_with("steps", "3"))])
            .expect_err("unknown field");
        assert!(err.to_string().contains("steps"), "{err}");
        let err = Suite::from_files([file("t.json", r#"[{"site": "shop"}]"#)]).expect_err("no id");
        assert!(err.to_string().contains("#1"), "{err}");
        let err = Suite::from_files([file("t.json", r#"{"id": "x"}"#)]).expect_err("object");
        assert!(matches!(err, SuiteError::NotAnArray { .. }));
    }

    #[test]
    fn a_task_whose_kind_does_not_fit_its_evaluator_is_invalid() {
        let err = Suite::from_files([file("t.json", &one_with("kind", r#""info""#))])
            .expect_err("info with url evaluator");
        assert!(matches!(err, SuiteError::Invalid { .. }));
        assert!(err.to_string().contains("answer_exact"), "{err}");
        for (field, value) in [
            ("steps_hint", "0"),
            ("start", r#""category""#),
            ("id", r#""Shop Nav""#),
            ("intent", r#""  ""#),
        ] {
            let err =
                Suite::from_files([file("t.json", &one_with(field, value))]).expect_err(field);
            assert!(matches!(err, SuiteError::Invalid { .. }), "{field}: {err}");
        }
        let bad_step = one_with("solution", r#"{"steps": [{"get": "/a", "post": "/b"}]}"#);
        assert!(Suite::from_files([file("t.json", &bad_step)]).is_err());
    }

    #[test]
    fn load_dir_reads_json_files_in_name_order_and_reports_an_empty_folder() {
        let dir = tempfile::tempdir().expect("tempdir");
        assert!(matches!(
            Suite::load_dir(dir.path()),
            Err(SuiteError::Empty(_))
        ));
        let second = ONE.replace("shop-nav-shoes", "shop-nav-books");
        std::fs::write(dir.path().join("b.json"), ONE).expect("write");
        std::fs::write(dir.path().join("a.json"), second).expect("write");
        std::fs::write(dir.path().join("notes.txt"), "ignored").expect("write");
        let suite = Suite::load_dir(dir.path()).expect("loads");
        let ids: Vec<&str> = suite.tasks().iter().map(|t| t.id.as_str()).collect();
        assert_eq!(ids, ["shop-nav-books", "shop-nav-shoes"]);
        assert!(matches!(
            Suite::load_dir(&dir.path().join("missing")),
            Err(SuiteError::Read { .. })
        ));
    }

    #[test]
    fn the_builtin_suite_has_fifteen_tasks_per_site_unique_ids_and_one_to_eight_plus_steps() {
        let suite = Suite::builtin().expect("the built-in suite loads");
        for site in Site::ALL {
            let n = suite.for_site(site).count();
            assert!(n >= 15, "{site} has {n} tasks");
            for kind in [TaskKind::Info, TaskKind::Navigation, TaskKind::State] {
                assert!(
                    suite.for_site(site).any(|t| t.kind == kind),
                    "{site} has no {} task",
                    kind.name()
                );
            }
        }
        assert!(suite.len() >= 45);
        let hints: Vec<u32> = suite.tasks().iter().map(|t| t.steps_hint).collect();
        assert_eq!(hints.iter().min(), Some(&1));
        assert!(hints.iter().max().is_some_and(|m| *m >= 8));
        assert!(
            suite.tasks().iter().all(|t| t.solution.is_some()),
            "every built-in task carries its scripted solution"
        );
        // from_files already refuses duplicates; this guards the rule itself.
        let mut ids: Vec<&str> = suite.tasks().iter().map(|t| t.id.as_str()).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), suite.len());
    }
}
