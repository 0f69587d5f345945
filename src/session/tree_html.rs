//! A tree-search session in the HTML report: each search as a nested list
//! of its nodes (values, the committed path marked), every text escaped.

use std::fmt::Write as _;

use super::html::escape;
use crate::planner::tree::record::{NodeState, RowKind, TreeRecord};

/// Appends the searched trees to the report.
pub fn section(h: &mut String, tree: &TreeRecord) {
    h.push_str("<section id=\"tree\"><h2>Tree search</h2>");
    let mut depth = 0usize;
    let close = |h: &mut String, depth: &mut usize, to: usize| {
        while *depth > to {
            h.push_str("</ul>");
            *depth -= 1;
        }
    };
    for row in tree.rows() {
        match row.kind {
            RowKind::Heading | RowKind::Search | RowKind::End => {
                close(h, &mut depth, 0);
                let tag = if row.kind == RowKind::Search {
                    "h3"
                } else {
                    "p"
                };
                let _ = write!(h, "<{tag}>{}</{tag}>", escape(&row.text));
            }
            RowKind::Node(_) | RowKind::Commit => {
                let state = match row.kind {
                    RowKind::Node(s) => Some(s),
                    _ => None,
                };
                while depth < row.depth {
                    h.push_str("<ul>");
                    depth += 1;
                }
                close(h, &mut depth, row.depth);
                let class = match (state, row.committed) {
                    (_, true) => " class=\"chosen\"",
                    (Some(NodeState::Queued), _) => " class=\"out\"",
                    (Some(NodeState::Failed | NodeState::Dropped), _) => " class=\"removed\"",
                    _ => "",
                };
                let _ = write!(
                    h,
                    "<li{class}>{}{}</li>",
                    if row.committed && state.is_some() {
                        "<b>*</b> "
                    } else {
                        ""
                    },
                    escape(&row.text)
                );
            }
        }
    }
    close(h, &mut depth, 0);
    h.push_str("</section>");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::tree::record::one_committed_search;

    #[test]
    fn the_report_lists_each_search_with_its_nodes_escaped_and_the_committed_path_marked() {
        let tree = one_committed_search(
            "<Home>",
            &["type [2] [<b>] [1]", "click [3]"],
            "http://s/search",
            "Results",
        );
        let mut h = String::new();
        section(&mut h, &tree);
        assert!(
            h.contains("<h3>search 1 after 0 committed action(s)"),
            "{h}"
        );
        assert!(h.contains("&lt;Home&gt;") && !h.contains("<Home>"), "{h}");
        assert!(
            h.contains("<li class=\"chosen\"><b>*</b> type [2] [&lt;b&gt;] [1]  value 1.00"),
            "{h}"
        );
        assert!(
            h.contains("<li class=\"out\">click [3]  queued at 0.50"),
            "{h}"
        );
        assert_eq!(h.matches("<ul>").count(), h.matches("</ul>").count());
    }
}
