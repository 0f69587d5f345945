//! A tree-search run read back from its events: every search with its
//! nodes (queued, valued, failed, dropped), its replays and its commit, and
//! the rows `replay --no-tui`, the inspector and the HTML report show.

use super::event::{TaskTypeSource, TreeEvent};
use super::{SearchStats, TreeSettings, TreeStatus};
use crate::domain::ScoreSample;
use crate::planner::event::PlanEvent;
use crate::planner::roles::TaskType;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeState {
    /// The search's starting page (never valued).
    Root,
    /// In the frontier when the search ended: never executed.
    Queued,
    Valued,
    /// Its action failed in the browser.
    Failed,
    /// A replay to it diverged: its branch was dropped.
    Dropped,
}

#[derive(Debug, Clone, PartialEq)]
pub struct NodeRecord {
    pub id: usize,
    pub parent: Option<usize>,
    /// Its own action (empty for a root).
    pub action: String,
    /// How many proposal samples named it.
    pub count: u32,
    /// The priority it entered the frontier with.
    pub priority: f64,
    pub state: NodeState,
    pub value: Option<f64>,
    pub samples: Vec<ScoreSample>,
    pub url: String,
    pub title: String,
    /// 1 for the first node valued in its search, 2 for the next, ...
    pub valued_as: Option<usize>,
    pub error: Option<String>,
    /// On the sequence the search committed.
    pub committed: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SearchRecord {
    pub number: u32,
    pub root: usize,
    /// Actions committed before it.
    pub after: usize,
    /// In the order they were created (the root first).
    pub nodes: Vec<NodeRecord>,
    pub replays: u32,
    pub diverged: u32,
    /// What it committed: the actions and their value.
    pub commit: Option<(Vec<String>, f64)>,
}

impl SearchRecord {
    pub fn valued(&self) -> usize {
        self.nodes.iter().filter(|n| n.valued_as.is_some()).count()
    }

    fn index(&self, id: usize) -> Option<usize> {
        self.nodes.iter().position(|n| n.id == id)
    }

    fn children(&self, id: usize) -> impl Iterator<Item = &NodeRecord> + '_ {
        self.nodes.iter().filter(move |n| n.parent == Some(id))
    }
}

/// How the run ended, as its `ended` event says.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeEnd {
    pub status: TreeStatus,
    pub steps: u32,
    pub answer: Option<String>,
    pub stats: SearchStats,
    pub error: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct TreeRecord {
    pub settings: Option<TreeSettings>,
    pub task_type: Option<TaskType>,
    pub task_type_from: Option<TaskTypeSource>,
    pub searches: Vec<SearchRecord>,
    pub end: Option<TreeEnd>,
}

/// What a row of the tree shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowKind {
    Heading,
    Search,
    Node(NodeState),
    Commit,
    End,
}

/// One line of the tree as shown: its depth under its search, its text.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub kind: RowKind,
    pub depth: usize,
    pub text: String,
    pub value: Option<f64>,
    pub committed: bool,
    /// What the inspector shows of the row when it is selected.
    pub detail: Vec<String>,
}

impl TreeRecord {
    /// The run's tree events, in order; None when there are none (the
    /// session is not a tree-search run).
    pub fn from_events<'a>(events: impl IntoIterator<Item = &'a PlanEvent>) -> Option<TreeRecord> {
        let mut record = TreeRecord::default();
        let mut seen = false;
        for event in events {
            if let PlanEvent::Tree { event } = event {
                seen = true;
                record.apply(event);
            }
        }
        seen.then_some(record)
    }

    fn search(&mut self, number: u32) -> Option<&mut SearchRecord> {
        self.searches.iter_mut().find(|s| s.number == number)
    }

    fn apply(&mut self, event: &TreeEvent) {
        match event {
            TreeEvent::Started {
                settings,
                task_type,
                task_type_from,
            } => {
                self.settings = Some(*settings);
                self.task_type = *task_type;
                self.task_type_from = Some(*task_type_from);
            }
            TreeEvent::SearchBegan {
                search,
                root,
                committed,
                url,
                title,
            } => self.searches.push(SearchRecord {
                number: *search,
                root: *root,
                after: *committed,
                nodes: vec![NodeRecord {
                    id: *root,
                    parent: None,
                    action: String::new(),
                    count: 0,
                    priority: 0.0,
                    state: NodeState::Root,
                    value: None,
                    samples: Vec::new(),
                    url: url.clone(),
                    title: title.clone(),
                    valued_as: None,
                    error: None,
                    committed: false,
                }],
                replays: 0,
                diverged: 0,
                commit: None,
            }),
            TreeEvent::Expanded {
                search,
                parent,
                priority,
                queued,
                ..
            } => {
                let Some(s) = self.search(*search) else {
                    return;
                };
                for q in queued {
                    s.nodes.push(NodeRecord {
                        id: q.node,
                        parent: Some(*parent),
                        action: q.action.clone(),
                        count: q.count,
                        priority: *priority,
                        state: NodeState::Queued,
                        value: None,
                        samples: Vec::new(),
                        url: String::new(),
                        title: String::new(),
                        valued_as: None,
                        error: None,
                        committed: false,
                    });
                }
            }
            TreeEvent::Replayed { search, .. } => {
                if let Some(s) = self.search(*search) {
                    s.replays += 1;
                }
            }
            TreeEvent::Diverged {
                search,
                node,
                reached,
                ..
            } => {
                let Some(s) = self.search(*search) else {
                    return;
                };
                s.diverged += 1;
                if let Some(i) = s.index(*node) {
                    let n = &mut s.nodes[i];
                    if n.state != NodeState::Root {
                        n.state = NodeState::Dropped;
                    }
                    n.error = Some(format!("the replay reached {reached}"));
                }
            }
            TreeEvent::Valued {
                search,
                node,
                url,
                title,
                samples,
                value,
                error,
                ..
            } => {
                let Some(s) = self.search(*search) else {
                    return;
                };
                let order = s.valued() + 1;
                if let Some(i) = s.index(*node) {
                    let n = &mut s.nodes[i];
                    n.state = NodeState::Valued;
                    n.value = Some(*value);
                    n.samples.clone_from(samples);
                    n.url.clone_from(url);
                    n.title.clone_from(title);
                    n.valued_as = Some(order);
                    n.error.clone_from(error);
                }
            }
            TreeEvent::Failed {
                search,
                node,
                error,
                ..
            } => {
                let Some(s) = self.search(*search) else {
                    return;
                };
                if let Some(i) = s.index(*node) {
                    s.nodes[i].state = NodeState::Failed;
                    s.nodes[i].error = Some(error.clone());
                }
            }
            TreeEvent::Committed {
                search,
                node,
                actions,
                value,
                ..
            } => {
                let Some(s) = self.search(*search) else {
                    return;
                };
                s.commit = Some((actions.clone(), *value));
                let mut at = s.index(*node);
                while let Some(i) = at {
                    s.nodes[i].committed = true;
                    at = s.nodes[i].parent.and_then(|p| s.index(p));
                }
            }
            TreeEvent::Ended {
                status,
                steps,
                answer,
                stats,
                error,
            } => {
                self.end = Some(TreeEnd {
                    status: *status,
                    steps: *steps,
                    answer: answer.clone(),
                    stats: *stats,
                    error: error.clone(),
                });
            }
        }
    }

    /// The whole run as rows: a heading, then each search's tree (children
    /// in the order they were proposed) and its commit, then the end.
    pub fn rows(&self) -> Vec<Row> {
        let mut rows = Vec::new();
        let row = |kind, depth, text: String| Row {
            kind,
            depth,
            detail: vec![text.clone()],
            text,
            value: None,
            committed: false,
        };
        let mut heading = "tree search".to_string();
        if let Some(s) = &self.settings {
            heading.push_str(&format!(
                ": budget {} valued nodes per search, depth {}, branching {} of {} proposals, {} value samples",
                s.budget, s.max_depth, s.branching, s.proposals, s.value_samples
            ));
        }
        let kind = match (self.task_type, self.task_type_from) {
            (Some(t), Some(TaskTypeSource::Suite)) => format!("{} (from the suite)", t.name()),
            (Some(t), _) => format!("{} (given)", t.name()),
            (None, _) => "read by the value model from the task".to_string(),
        };
        heading.push_str(&format!("; task type: {kind}"));
        rows.push(row(RowKind::Heading, 0, heading));
        for s in &self.searches {
            rows.push(row(
                RowKind::Search,
                0,
                format!(
                    "search {} after {} committed action(s): {} valued, {} replays, {} diverged",
                    s.number,
                    s.after,
                    s.valued(),
                    s.replays,
                    s.diverged
                ),
            ));
            let mut stack = vec![(s.root, 1usize)];
            while let Some((id, depth)) = stack.pop() {
                let Some(i) = s.index(id) else { continue };
                let n = &s.nodes[i];
                rows.push(Row {
                    kind: RowKind::Node(n.state),
                    depth,
                    text: node_text(n),
                    value: n.value,
                    committed: n.committed,
                    detail: node_detail(n),
                });
                let children: Vec<usize> = s.children(id).map(|c| c.id).collect();
                for c in children.into_iter().rev() {
                    stack.push((c, depth + 1));
                }
            }
            if let Some((actions, value)) = &s.commit {
                let text = format!("committed: {} (value {value:.2})", actions.join("; "));
                rows.push(Row {
                    kind: RowKind::Commit,
                    depth: 1,
                    detail: vec![text.clone()],
                    text,
                    value: Some(*value),
                    committed: true,
                });
            }
        }
        if let Some(end) = &self.end {
            let mut text = format!(
                "ended {} after {} executed action(s): {} searches, {} nodes valued (at most {} in one search of budget {}), {} replays, {} diverged",
                end.status.name(),
                end.steps,
                end.stats.searches,
                end.stats.nodes_valued,
                end.stats.max_nodes_per_search,
                end.stats.budget,
                end.stats.replays,
                end.stats.diverged
            );
            if let Some(a) = &end.answer {
                text.push_str(&format!("; answer: {a}"));
            }
            if let Some(e) = &end.error {
                text.push_str(&format!("; error: {e}"));
            }
            rows.push(row(RowKind::End, 0, text));
        }
        rows
    }

    /// The rows as plain text lines, indented by depth; committed nodes
    /// marked `*`.
    pub fn text(&self) -> Vec<String> {
        self.rows()
            .iter()
            .map(|r| {
                let mark = if r.committed && matches!(r.kind, RowKind::Node(_)) {
                    "* "
                } else {
                    "  "
                };
                format!("{}{mark}{}", "  ".repeat(r.depth), r.text)
            })
            .collect()
    }
}

/// A node's page, value and what its value samples said.
fn node_detail(n: &NodeRecord) -> Vec<String> {
    use crate::domain::Verdict;
    let mut lines = vec![
        if n.action.is_empty() {
            "the search's root (not valued)".to_string()
        } else {
            format!("action: {}", n.action)
        },
        format!("page: {}", n.url),
    ];
    if !n.title.is_empty() {
        lines.push(format!("title: {}", n.title));
    }
    lines.push(format!(
        "state: {:?}{}{}",
        n.state,
        n.value
            .map(|v| format!(", value {v:.2}"))
            .unwrap_or_default(),
        if n.committed { ", committed" } else { "" }
    ));
    if !n.samples.is_empty() {
        let count = |f: &dyn Fn(&ScoreSample) -> bool| n.samples.iter().filter(|s| f(s)).count();
        lines.push(format!(
            "{} samples: {} success, {} on the right track, {} failure, {} unreadable",
            n.samples.len(),
            count(&|s| s.verdict == Some(Verdict::Success)),
            count(&|s| s.verdict == Some(Verdict::Failure) && s.on_track == Some(true)),
            count(&|s| s.verdict == Some(Verdict::Failure) && s.on_track != Some(true)),
            count(&|s| !s.readable()),
        ));
        if let Some(first) = n.samples.iter().find(|s| !s.reasoning.is_empty()) {
            lines.push(format!("first sample's thoughts: {}", first.reasoning));
        }
    }
    if let Some(e) = &n.error {
        lines.push(format!("note: {e}"));
    }
    lines
}

fn node_text(n: &NodeRecord) -> String {
    let place = if n.title.is_empty() {
        n.url.clone()
    } else {
        format!("{} \"{}\"", n.url, n.title)
    };
    match n.state {
        NodeState::Root => format!("root: {place}"),
        NodeState::Queued => format!(
            "{}  queued at {:.2}, never valued ({}x proposed)",
            n.action, n.priority, n.count
        ),
        NodeState::Valued => format!(
            "{}  value {:.2} (#{} valued, {} samples) -> {place}{}",
            n.action,
            n.value.unwrap_or(0.0),
            n.valued_as.unwrap_or(0),
            n.samples.len(),
            n.error
                .as_deref()
                .map(|e| format!("; the value call failed: {e}"))
                .unwrap_or_default()
        ),
        NodeState::Failed => format!("{}  failed: {}", n.action, n.error.as_deref().unwrap_or("")),
        NodeState::Dropped => format!(
            "{}  dropped: {}",
            n.action,
            n.error.as_deref().unwrap_or("the replay diverged")
        ),
    }
}

/// The smallest tree a view draws, for the views' tests: one search from
/// `http://s/` (titled `home_title`) that queues `actions` under the root,
/// values the first at 1.0 (it reaches `reached`) and commits it.
#[cfg(test)]
pub(crate) fn one_committed_search(
    home_title: &str,
    actions: &[&str],
    reached: &str,
    reached_title: &str,
) -> TreeRecord {
    use crate::planner::tree::event::Queued;
    let first = actions.first().map(|a| a.to_string()).unwrap_or_default();
    let events = [
        TreeEvent::SearchBegan {
            search: 1,
            root: 0,
            committed: 0,
            url: "http://s/".into(),
            title: home_title.into(),
        },
        TreeEvent::Expanded {
            search: 1,
            parent: 0,
            priority: 0.5,
            queued: (1..)
                .zip(actions)
                .map(|(node, action)| Queued {
                    node,
                    action: action.to_string(),
                    count: 1,
                })
                .collect(),
            refused: vec![],
            unreadable: 0,
            error: None,
        },
        TreeEvent::Valued {
            search: 1,
            node: 1,
            parent: 0,
            actions: vec![first.clone()],
            url: reached.into(),
            title: reached_title.into(),
            samples: vec![],
            value: 1.0,
            error: None,
        },
        TreeEvent::Committed {
            search: 1,
            node: 1,
            actions: vec![first],
            value: 1.0,
            url: reached.into(),
        },
    ]
    .map(|event| PlanEvent::Tree { event });
    TreeRecord::from_events(&events).expect("the events hold a search")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::tree::event::Queued;

    fn tree(event: TreeEvent) -> PlanEvent {
        PlanEvent::Tree { event }
    }

    fn valued(node: usize, parent: usize, value: f64) -> PlanEvent {
        tree(TreeEvent::Valued {
            search: 1,
            node,
            parent,
            actions: vec![],
            url: format!("http://s/{node}"),
            title: String::new(),
            samples: vec![],
            value,
            error: None,
        })
    }

    #[test]
    fn the_events_give_the_tree_its_valuation_order_and_the_committed_path() {
        let q = |node, action: &str| Queued {
            node,
            action: action.into(),
            count: 1,
        };
        let events = vec![
            tree(TreeEvent::SearchBegan {
                search: 1,
                root: 0,
                committed: 0,
                url: "http://s/".into(),
                title: "Home".into(),
            }),
            tree(TreeEvent::Expanded {
                search: 1,
                parent: 0,
                priority: 0.5,
                queued: vec![q(1, "click [1]"), q(2, "click [2]")],
                refused: vec![],
                unreadable: 0,
                error: None,
            }),
            valued(1, 0, 0.5),
            tree(TreeEvent::Expanded {
                search: 1,
                parent: 1,
                priority: 0.5,
                queued: vec![q(3, "click [3]")],
                refused: vec![],
                unreadable: 0,
                error: None,
            }),
            valued(3, 1, 1.0),
            tree(TreeEvent::Committed {
                search: 1,
                node: 3,
                actions: vec!["click [1]".into(), "click [3]".into()],
                value: 1.0,
                url: "http://s/3".into(),
            }),
        ];
        let record = TreeRecord::from_events(&events).unwrap();
        let s = &record.searches[0];
        assert_eq!(s.valued(), 2);
        let by_id = |id| s.nodes.iter().find(|n| n.id == id).unwrap();
        assert_eq!(by_id(3).valued_as, Some(2));
        assert_eq!(by_id(2).state, NodeState::Queued);
        assert!(by_id(1).committed && by_id(3).committed && !by_id(2).committed);
        let text = record.text().join("\n");
        // Depth first, children in proposal order: 1, its child 3, then 2.
        let at = |needle: &str| {
            text.find(needle)
                .unwrap_or_else(|| panic!("{needle}: {text}"))
        };
        assert!(at("click [1]  value 0.50") < at("click [3]  value 1.00"));
        assert!(at("click [3]  value 1.00") < at("click [2]  queued at 0.50"));
        assert!(text.contains("* click [3]"), "{text}");
        assert!(
            text.contains("committed: click [1]; click [3] (value 1.00)"),
            "{text}"
        );
        assert_eq!(TreeRecord::from_events(&[]), None);
    }
}
