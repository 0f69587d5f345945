//! What an explore folder holds, counted from its journal: instances per
//! interaction type and per position within walks (the paper reports both),
//! per site, how walks ended, what was dropped and what the models cost.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::outcome::{DropReason, WalkEnding};
use super::store::{RecordHead, StoreError, read_walk_ends, site_of};
use super::walk::Interaction;
use crate::planner::report::LlmTotals;

/// Instances at one position of their walks, by interaction.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Position {
    pub step: usize,
    pub total: u64,
    pub by_interaction: BTreeMap<Interaction, u64>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Summary {
    pub instances: u64,
    pub walks_ended: u64,
    pub by_interaction: BTreeMap<Interaction, u64>,
    pub positions: Vec<Position>,
    pub by_site: BTreeMap<String, u64>,
    /// `model` or `observed`.
    pub described_by: BTreeMap<String, u64>,
    pub walk_ends: BTreeMap<WalkEnding, u64>,
    pub dropped: BTreeMap<DropReason, u64>,
    /// Scrolls between interactions (not instances).
    pub scrolls: u64,
    pub llm: LlmTotals,
}

impl Summary {
    /// Counts one transition.
    pub fn count(&mut self, r: &RecordHead) {
        self.instances += 1;
        *self.by_interaction.entry(r.interaction).or_default() += 1;
        if self.positions.len() <= r.step {
            let from = self.positions.len();
            self.positions.extend((from..=r.step).map(|step| Position {
                step,
                ..Position::default()
            }));
        }
        let p = &mut self.positions[r.step];
        p.total += 1;
        *p.by_interaction.entry(r.interaction).or_default() += 1;
        let site = site_of(&r.before.observation.url).unwrap_or_default();
        *self.by_site.entry(site).or_default() += 1;
        *self.described_by.entry(r.described_by.clone()).or_default() += 1;
    }

    /// Counts the folder's walk ends (`walks.jsonl`).
    pub fn count_walk_ends(&mut self, dir: &Path) -> Result<(), StoreError> {
        read_walk_ends(dir, |w| {
            self.walks_ended += 1;
            *self.walk_ends.entry(w.end).or_default() += 1;
            for (why, n) in w.dropped {
                *self.dropped.entry(why).or_default() += n;
            }
            self.scrolls += w.scrolls;
            self.llm.add(&w.llm);
        })
    }

    /// The table printed at the end of a run.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let share = |n: u64| {
            if self.instances == 0 {
                0.0
            } else {
                n as f64 * 100.0 / self.instances as f64
            }
        };
        let _ = writeln!(
            out,
            "{} instances from {} finished walks",
            self.instances, self.walks_ended
        );
        out.push_str("by interaction:");
        for i in Interaction::ALL {
            let n = self.by_interaction.get(&i).copied().unwrap_or(0);
            let _ = write!(out, "  {i} {n} ({:.0} %)", share(n));
        }
        out.push('\n');
        out.push_str("by position in the walk (step: total = click/hover/type/select):\n");
        for p in &self.positions {
            let by_interaction: Vec<String> = Interaction::ALL
                .iter()
                .map(|i| p.by_interaction.get(i).copied().unwrap_or(0).to_string())
                .collect();
            let _ = writeln!(
                out,
                "  {:>3}: {:>5} = {}",
                p.step + 1,
                p.total,
                by_interaction.join("/")
            );
        }
        let _ = writeln!(out, "by site: {}", counts(&self.by_site, "none"));
        let _ = writeln!(out, "described by: {}", counts(&self.described_by, "none"));
        let _ = writeln!(out, "walks ended: {}", counts(&self.walk_ends, "none"));
        let _ = writeln!(out, "dropped: {}", counts(&self.dropped, "none"));
        let _ = writeln!(out, "scrolls between interactions: {}", self.scrolls);
        if self.llm.requests > 0 {
            let _ = writeln!(
                out,
                "models: {} requests, {} input and {} output tokens, ${:.4}{}",
                self.llm.requests,
                self.llm.input_tokens,
                self.llm.output_tokens,
                self.llm.cost_usd,
                if self.llm.unpriced_calls > 0 {
                    " or more (some prices unknown)"
                } else {
                    ""
                }
            );
        }
        out
    }
}

/// Named counts as one line (`no_change 3, off_site 1`), or `empty` when
/// there are none: for the summary's table and a walk's progress line.
pub fn counts<K: std::fmt::Display>(m: &BTreeMap<K, u64>, empty: &str) -> String {
    if m.is_empty() {
        return empty.to_string();
    }
    m.iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}
