//! What `dreamscope bench` reports: one result per task and planner, the
//! summary per site and planner (success rate, mean steps, wall time,
//! requests, tokens, cost) as a terminal table and as a Markdown table in
//! the style of the paper's, shards of a suite, and joining shard reports.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use super::suite::Task;

/// The report format; `bench merge` refuses reports of another.
pub const REPORT_FORMAT: u32 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskResult {
    pub task: String,
    pub site: String,
    pub kind: String,
    pub planner: String,
    /// The evaluator's verdict.
    pub pass: bool,
    pub reason: String,
    /// How the run ended (stopped, max_steps, ..., or for tree search also
    /// `solved` and `no_progress`; `error` when it could not run).
    pub status: String,
    /// Actions executed (tree search: those of the committed path).
    pub steps: u32,
    pub wall_ms: u64,
    pub requests: u64,
    pub input_tokens: u64,
    pub output_tokens: u64,
    pub cost_usd: f64,
    /// The run's session folder, to replay a failure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The suite's kind (`dreamscope`, `miniwob`, `webarena`, ...); absent in reports of
    /// the built-in suite written before suites had kinds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub suite: Option<String>,
    /// MiniWoB++: which episode of the task this was, and the seed that repeats it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// MiniWoB++: the reward the page's core gave (-1..1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward: Option<f64>,
    /// Tree search: what its searches cost.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<SearchReport>,
}

/// A tree-search run's searches: how many, the nodes they valued (no search
/// values more than `budget`), the resets and replays it took. The report
/// keeps the planner's own counts, field for field.
pub use crate::planner::tree::SearchStats as SearchReport;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    pub format: u32,
    /// The models of each role, in one line.
    pub models: String,
    /// `I/N` for one shard, absent for a whole suite (or a merge of all).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
    pub tasks: Vec<TaskResult>,
}

/// One row of the summary: a planner on a site (site "all" for the total).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    pub planner: String,
    pub site: String,
    pub tasks: usize,
    pub passed: usize,
    pub success_rate: f64,
    pub mean_steps: f64,
    pub mean_wall_s: f64,
    pub requests: u64,
    pub requests_per_task: f64,
    pub tokens: u64,
    pub cost_usd: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReportError {
    #[error("`{0}` is not a shard: write I/N with 1 <= I <= N, e.g. 2/4")]
    BadShard(String),
    #[error("{file}: not a bench report: {reason}")]
    Unreadable { file: String, reason: String },
    #[error("{file}: report format {found}, this dreamscope reads {REPORT_FORMAT}")]
    Format { file: String, found: u32 },
    #[error(
        "task {task} under {planner} is in more than one report ({file}); shards must not overlap"
    )]
    Duplicate {
        task: String,
        planner: String,
        file: String,
    },
    #[error("the reports were made with different models: `{0}` and `{1}`")]
    Models(String, String),
}

/// `I/N`, 1-based.
pub fn parse_shard(text: &str) -> Result<(usize, usize), ReportError> {
    let shard: crate::shard::Shard = text
        .parse()
        .map_err(|_| ReportError::BadShard(text.to_string()))?;
    Ok((shard.index, shard.count))
}

/// Shard `i` of `n`: the tasks whose position in id order is i-1 modulo n.
/// Every task is in exactly one shard, and which one depends only on the
/// suite, so machines of a batch array agree without talking.
pub fn shard(tasks: &[Task], i: usize, n: usize) -> Vec<Task> {
    let mut sorted: Vec<&Task> = tasks.iter().collect();
    sorted.sort_by(|a, b| a.id.cmp(&b.id));
    sorted
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % n == i - 1)
        .map(|(_, t)| t.clone())
        .collect()
}

impl BenchReport {
    /// Rows per planner and site, then per planner over all sites.
    pub fn rows(&self) -> Vec<Row> {
        let mut groups: BTreeMap<(String, String), Vec<&TaskResult>> = BTreeMap::new();
        for r in &self.tasks {
            groups
                .entry((r.planner.clone(), r.site.clone()))
                .or_default()
                .push(r);
            groups
                .entry((r.planner.clone(), "~all".into()))
                .or_default()
                .push(r);
        }
        groups
            .into_iter()
            .map(|((planner, site), results)| {
                let n = results.len();
                let passed = results.iter().filter(|r| r.pass).count();
                let per = |f: &dyn Fn(&TaskResult) -> f64| {
                    results.iter().map(|r| f(r)).sum::<f64>() / n.max(1) as f64
                };
                Row {
                    planner,
                    site: site.trim_start_matches('~').to_string(),
                    tasks: n,
                    passed,
                    success_rate: passed as f64 / n.max(1) as f64,
                    mean_steps: per(&|r| f64::from(r.steps)),
                    mean_wall_s: per(&|r| r.wall_ms as f64 / 1000.0),
                    requests: results.iter().map(|r| r.requests).sum(),
                    requests_per_task: per(&|r| r.requests as f64),
                    tokens: results
                        .iter()
                        .map(|r| r.input_tokens + r.output_tokens)
                        .sum(),
                    cost_usd: results.iter().map(|r| r.cost_usd).sum(),
                }
            })
            .collect()
    }

    /// The report of each suite kind, when it holds more than one (`bench merge` of a
    /// WebArena and a VisualWebArena run): their numbers are not comparable, so each gets
    /// a table of its own. Results without a kind are the built-in suite's.
    pub fn per_suite(&self) -> Option<Vec<(String, BenchReport)>> {
        let mut groups: BTreeMap<String, Vec<TaskResult>> = BTreeMap::new();
        for r in &self.tasks {
            let name = r.suite.clone().unwrap_or_else(|| "dreamscope".into());
            groups.entry(name).or_default().push(r.clone());
        }
        (groups.len() > 1).then(|| {
            groups
                .into_iter()
                .map(|(name, tasks)| {
                    let part = BenchReport {
                        tasks,
                        ..self.clone()
                    };
                    (name, part)
                })
                .collect()
        })
    }

    /// The summary for a terminal: aligned columns, a table per suite kind.
    pub fn table(&self) -> String {
        if let Some(parts) = self.per_suite() {
            let tables: Vec<String> = parts
                .iter()
                .map(|(name, part)| format!("{name}:\n{}", part.table()))
                .collect();
            return tables.join("\n");
        }
        let mut out = format!(
            "{:<10} {:<12} {:>5} {:>8} {:>6} {:>7} {:>8} {:>8} {:>10} {:>9}\n",
            "planner",
            "site",
            "tasks",
            "success",
            "steps",
            "wall s",
            "requests",
            "req/task",
            "tokens",
            "cost $"
        );
        for r in self.rows() {
            out.push_str(&format!(
                "{:<10} {:<12} {:>5} {:>7.1}% {:>6.1} {:>7.1} {:>8} {:>8.1} {:>10} {:>9.3}\n",
                r.planner,
                r.site,
                r.tasks,
                r.success_rate * 100.0,
                r.mean_steps,
                r.mean_wall_s,
                r.requests,
                r.requests_per_task,
                r.tokens,
                r.cost_usd
            ));
        }
        if let Some(lines) = self.mean_rewards() {
            out.push('\n');
            out.push_str(&lines.join("\n"));
            out.push('\n');
        }
        if let Some(pairs) = self.tree_beside_dreamer() {
            out.push('\n');
            out.push_str(&pairs.join("\n"));
            out.push('\n');
        }
        out
    }

    /// MiniWoB++'s measure beside the success rate: per planner, the mean of the rewards
    /// the pages gave over the episodes that have one. None when no result has a reward.
    pub fn mean_rewards(&self) -> Option<Vec<String>> {
        let mut by: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
        for r in &self.tasks {
            if let Some(v) = r.reward {
                by.entry(&r.planner).or_default().push(v);
            }
        }
        if by.is_empty() {
            return None;
        }
        let mut lines = vec![format!(
            "{:<10} {:>8} {:>11}",
            "planner", "episodes", "mean reward"
        )];
        for (planner, rewards) in by {
            let mean = rewards.iter().sum::<f64>() / rewards.len() as f64;
            lines.push(format!("{planner:<10} {:>8} {mean:>11.3}", rewards.len()));
        }
        Some(lines)
    }

    /// Tree search and the dreamer on the same tasks, side by side: wall
    /// time and requests per task and their ratio (the paper reports tree
    /// search at several times the dreamer's wall time). None unless both
    /// ran some task.
    pub fn tree_beside_dreamer(&self) -> Option<Vec<String>> {
        let find = |task: &str, planner: &str| {
            self.tasks
                .iter()
                .find(|r| r.task == task && r.planner == planner)
        };
        let tasks: BTreeSet<&str> = self.tasks.iter().map(|r| r.task.as_str()).collect();
        let pairs: Vec<(&TaskResult, &TaskResult)> = tasks
            .into_iter()
            .filter_map(|t| Some((find(t, "tree")?, find(t, "dreamer")?)))
            .collect();
        if pairs.is_empty() {
            return None;
        }
        let ratio = |a: f64, b: f64| {
            if b > 0.0 {
                format!("{:.1}x", a / b)
            } else {
                "-".into()
            }
        };
        let mut lines = vec![format!(
            "{:<28} {:>10} {:>10} {:>6} {:>9} {:>9} {:>6}",
            "tree vs dreamer", "tree s", "dreamer s", "ratio", "tree req", "drm req", "ratio"
        )];
        let (mut wt, mut wd, mut rt, mut rd) = (0.0, 0.0, 0.0, 0.0);
        for (t, d) in &pairs {
            let (ts, ds) = (t.wall_ms as f64 / 1000.0, d.wall_ms as f64 / 1000.0);
            let (tr, dr) = (t.requests as f64, d.requests as f64);
            wt += ts;
            wd += ds;
            rt += tr;
            rd += dr;
            lines.push(format!(
                "{:<28} {:>10.1} {:>10.1} {:>6} {:>9} {:>9} {:>6}",
                t.task,
                ts,
                ds,
                ratio(ts, ds),
                t.requests,
                d.requests,
                ratio(tr, dr)
            ));
        }
        let n = pairs.len() as f64;
        lines.push(format!(
            "{:<28} {:>10.1} {:>10.1} {:>6} {:>9.1} {:>9.1} {:>6}",
            "mean per task",
            wt / n,
            wd / n,
            ratio(wt, wd),
            rt / n,
            rd / n,
            ratio(rt, rd)
        ));
        Some(lines)
    }

    /// Success rate per site with planners as rows, like the paper's tables; a table per
    /// suite kind under its name, the models once.
    pub fn markdown(&self) -> String {
        if let Some(parts) = self.per_suite() {
            let mut out = String::new();
            for (name, part) in parts {
                let md = part.markdown();
                let body = md.rsplit_once("\nModels: ").map_or(md.as_str(), |(b, _)| b);
                out.push_str(&format!("### {name}\n\n{body}\n"));
            }
            out.push_str(&format!("Models: {}\n", self.models));
            return out;
        }
        let rows = self.rows();
        let sites: BTreeSet<&str> = rows
            .iter()
            .map(|r| r.site.as_str())
            .filter(|s| *s != "all")
            .collect();
        let planners: BTreeSet<&str> = rows.iter().map(|r| r.planner.as_str()).collect();
        let mut out = String::from("| planner |");
        for s in &sites {
            out.push_str(&format!(" {s} |"));
        }
        out.push_str(" overall | mean steps | requests | cost ($) |\n|---|");
        for _ in &sites {
            out.push_str("---:|");
        }
        out.push_str("---:|---:|---:|---:|\n");
        for p in planners {
            let cell = |site: &str| rows.iter().find(|r| r.planner == p && r.site == site);
            out.push_str(&format!("| {p} |"));
            for s in &sites {
                match cell(s) {
                    Some(r) => out.push_str(&format!(
                        " {:.1} % ({}/{}) |",
                        r.success_rate * 100.0,
                        r.passed,
                        r.tasks
                    )),
                    None => out.push_str(" – |"),
                }
            }
            if let Some(all) = cell("all") {
                out.push_str(&format!(
                    " **{:.1} %** | {:.1} | {} | {:.2} |\n",
                    all.success_rate * 100.0,
                    all.mean_steps,
                    all.requests,
                    all.cost_usd
                ));
            }
        }
        if let Some(pairs) = self.tree_beside_dreamer() {
            out.push_str("\nTree search beside the dreamer, per task:\n\n```\n");
            out.push_str(&pairs.join("\n"));
            out.push_str("\n```\n");
        }
        if let Some(lines) = self.mean_rewards() {
            out.push_str("\nMean reward (MiniWoB++: the pages' own, -1..1):\n\n```\n");
            out.push_str(&lines.join("\n"));
            out.push_str("\n```\n");
        }
        out.push_str(&format!("\nModels: {}\n", self.models));
        out
    }
}

/// Joins shard reports (file name, text) into one; overlapping shards or
/// different models are refused.
pub fn merge(reports: &[(String, String)]) -> Result<BenchReport, ReportError> {
    let mut merged: Option<BenchReport> = None;
    let mut seen: BTreeSet<(String, String)> = BTreeSet::new();
    for (file, text) in reports {
        let report: BenchReport =
            serde_json::from_str(text).map_err(|e| ReportError::Unreadable {
                file: file.clone(),
                reason: e.to_string(),
            })?;
        if report.format != REPORT_FORMAT {
            return Err(ReportError::Format {
                file: file.clone(),
                found: report.format,
            });
        }
        for t in &report.tasks {
            if !seen.insert((t.task.clone(), t.planner.clone())) {
                return Err(ReportError::Duplicate {
                    task: t.task.clone(),
                    planner: t.planner.clone(),
                    file: file.clone(),
                });
            }
        }
        match &mut merged {
            None => {
                merged = Some(BenchReport {
                    shard: None,
                    ..report
                })
            }
            Some(m) => {
                if m.models != report.models {
                    return Err(ReportError::Models(m.models.clone(), report.models));
                }
                m.tasks.extend(report.tasks);
            }
        }
    }
    let mut merged = merged.unwrap_or(BenchReport {
        format: REPORT_FORMAT,
        models: String::new(),
        shard: None,
        tasks: Vec::new(),
    });
    merged
        .tasks
        .sort_by(|a, b| (&a.task, &a.planner).cmp(&(&b.task, &b.planner)));
    Ok(merged)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::Suite;

    fn result(task: &str, site: &str, planner: &str, pass: bool, steps: u32) -> TaskResult {
        TaskResult {
            task: task.into(),
            site: site.into(),
            kind: "navigation".into(),
            planner: planner.into(),
            pass,
            reason: String::new(),
            status: "stopped".into(),
            steps,
            wall_ms: 2000,
            requests: 10,
            input_tokens: 100,
            output_tokens: 10,
            cost_usd: 0.01,
            session: None,
            error: None,
            suite: None,
            episode: None,
            seed: None,
            reward: None,
            search: None,
        }
    }

    fn report(tasks: Vec<TaskResult>) -> BenchReport {
        BenchReport {
            format: REPORT_FORMAT,
            models: "offline".into(),
            shard: None,
            tasks,
        }
    }

    #[test]
    fn shards_partition_the_suite_exactly() {
        let suite = Suite::builtin().unwrap();
        for n in [1, 2, 3, 7, 45, 60] {
            let mut ids: Vec<String> = (1..=n)
                .flat_map(|i| shard(suite.tasks(), i, n))
                .map(|t| t.id)
                .collect();
            let total = ids.len();
            ids.sort();
            ids.dedup();
            assert_eq!(total, suite.len(), "n = {n}: every task once");
            assert_eq!(ids.len(), suite.len());
        }
        // Deterministic: the same shard twice is the same tasks.
        let a: Vec<String> = shard(suite.tasks(), 2, 4)
            .into_iter()
            .map(|t| t.id)
            .collect();
        let b: Vec<String> = shard(suite.tasks(), 2, 4)
            .into_iter()
            .map(|t| t.id)
            .collect();
        assert_eq!(a, b);
    }

    #[test]
    fn a_shard_is_written_i_of_n() {
        assert_eq!(parse_shard("2/4"), Ok((2, 4)));
        for bad in ["0/4", "5/4", "2", "a/b", "1/0", ""] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn rows_give_success_rate_and_means_per_site_and_overall() {
        let r = report(vec![
            result("a", "shop", "dreamer", true, 2),
            result("b", "shop", "dreamer", false, 4),
            result("c", "forum", "dreamer", true, 6),
            result("a", "shop", "reactive", false, 1),
        ]);
        let rows = r.rows();
        let find = |p: &str, s: &str| rows.iter().find(|r| r.planner == p && r.site == s).unwrap();
        assert_eq!(find("dreamer", "shop").success_rate, 0.5);
        assert_eq!(find("dreamer", "shop").mean_steps, 3.0);
        let all = find("dreamer", "all");
        assert_eq!((all.tasks, all.passed), (3, 2));
        assert_eq!(all.requests, 30);
        let md = r.markdown();
        assert!(
            md.starts_with("| planner | forum | shop | overall |"),
            "{md}"
        );
        assert!(
            md.contains("| dreamer | 100.0 % (1/1) | 50.0 % (1/2) | **66.7 %** |"),
            "{md}"
        );
        assert!(md.contains("| reactive | – | 0.0 % (0/1) |"), "{md}");
        assert!(r.table().lines().count() == 1 + rows.len());
    }

    #[test]
    fn each_suite_kind_gets_its_own_table_and_one_kind_keeps_the_plain_one() {
        let mut wa = result("webarena.1", "shopping", "dreamer", true, 3);
        wa.suite = Some("webarena".into());
        let mut vwa = result("visualwebarena.1", "classifieds", "dreamer", false, 5);
        vwa.suite = Some("visualwebarena".into());
        let both = report(vec![wa.clone(), vwa]);
        let md = both.markdown();
        assert!(
            md.starts_with("### visualwebarena\n\n| planner | classifieds | overall |"),
            "{md}"
        );
        assert!(
            md.contains("### webarena\n\n| planner | shopping | overall |"),
            "{md}"
        );
        assert!(
            md.contains("| dreamer | 100.0 % (1/1) | **100.0 %** |"),
            "{md}"
        );
        assert_eq!(md.matches("Models: offline").count(), 1, "{md}");
        let table = both.table();
        assert!(
            table.starts_with("visualwebarena:\nplanner") && table.contains("\nwebarena:\nplanner"),
            "{table}"
        );
        let one = report(vec![wa]);
        assert!(one.per_suite().is_none());
        assert!(one.markdown().starts_with("| planner | shopping |"));
    }

    #[test]
    fn merging_joins_shards_and_refuses_overlaps() {
        let a =
            serde_json::to_string(&report(vec![result("a", "shop", "dreamer", true, 1)])).unwrap();
        let b =
            serde_json::to_string(&report(vec![result("b", "shop", "dreamer", false, 1)])).unwrap();
        let m = merge(&[("a.json".into(), a.clone()), ("b.json".into(), b)]).unwrap();
        assert_eq!(m.tasks.len(), 2);
        let err = merge(&[("a.json".into(), a.clone()), ("again.json".into(), a)]).unwrap_err();
        assert!(
            err.to_string()
                .contains("more than one report (again.json)"),
            "{err}"
        );
        let err = merge(&[("x.json".into(), "{".into())]).unwrap_err();
        assert!(
            err.to_string().starts_with("x.json: not a bench report"),
            "{err}"
        );
    }

    #[test]
    fn tree_and_dreamer_are_shown_side_by_side_per_task_with_the_ratio() {
        let mut tree = result("a", "shop", "tree", true, 2);
        tree.wall_ms = 9000;
        tree.requests = 40;
        tree.search = Some(SearchReport {
            searches: 2,
            nodes_valued: 25,
            max_nodes_per_search: 20,
            budget: 20,
            replays: 7,
            diverged: 0,
        });
        let mut dreamer = result("a", "shop", "dreamer", true, 2);
        dreamer.wall_ms = 2000;
        dreamer.requests = 8;
        let r = report(vec![
            tree,
            dreamer,
            result("b", "shop", "reactive", true, 1),
        ]);
        let table = r.table();
        assert!(
            table.lines().next().unwrap().contains("req/task"),
            "{table}"
        );
        let line = table
            .lines()
            .find(|l| l.starts_with("a "))
            .unwrap_or_else(|| panic!("{table}"));
        assert!(
            line.contains("9.0") && line.contains("2.0") && line.contains("4.5x"),
            "{line}"
        );
        assert!(line.contains("40") && line.contains("5.0x"), "{line}");
        assert!(r.markdown().contains("Tree search beside the dreamer"));
        // The search entry goes through JSON and back.
        let json = serde_json::to_string(&r).unwrap();
        assert!(json.contains("\"max_nodes_per_search\":20"), "{json}");
        let back: BenchReport = serde_json::from_str(&json).unwrap();
        assert_eq!(back, r);
        assert_eq!(
            report(vec![result("b", "shop", "reactive", true, 1)]).tree_beside_dreamer(),
            None
        );
    }
}
