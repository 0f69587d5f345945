//! The rules that end a run by counting across steps: the same action on
//! the same element too many times in a row, or too many steps in a row
//! without a readable proposal.

use crate::domain::Executed;
use crate::planner::report::RunStatus;

/// How many times in a row one action may run on one element. The run ends
/// `repeated` when it runs once more than this: an agent stuck on a control
/// that does nothing gets the first try and three repeats, then stops.
const REPEAT_LIMIT: u32 = 3;

/// Unreadable proposal steps in a row that end the run.
const PARSE_FAILURE_LIMIT: u32 = 3;

/// Tracks the termination rules across steps.
#[derive(Debug, Default)]
pub(super) struct Termination {
    last: Option<Executed>,
    /// How many times in a row `last` ran.
    runs: u32,
    parse_failures: u32,
}

impl Termination {
    pub(super) fn unparseable(&mut self) -> Option<RunStatus> {
        self.parse_failures += 1;
        (self.parse_failures >= PARSE_FAILURE_LIMIT).then_some(RunStatus::ParseFailures)
    }

    /// Counts an executed action. A repeat is the same kind and arguments on
    /// the same element (role, name and place), not the same text: ids are
    /// renumbered on every page, so `click [0]` on three pages is three
    /// different clicks.
    pub(super) fn executed(&mut self, executed: &Executed) -> Option<RunStatus> {
        self.parse_failures = 0;
        if self.last.as_ref().is_some_and(|l| l.repeats(executed)) {
            self.runs += 1;
        } else {
            self.runs = 1;
            self.last = Some(executed.clone());
        }
        (self.runs > REPEAT_LIMIT).then_some(RunStatus::Repeated)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::{Action, Element, ElementId, Observation};

    fn page(url: &str, id: u32, role: &str, name: &str) -> Observation {
        Observation {
            url: url.into(),
            elements: vec![Element {
                id: Some(ElementId(id)),
                role: role.into(),
                name: name.into(),
                ..Default::default()
            }],
            ..Observation::default()
        }
    }

    fn click(id: u32, on: &Observation) -> Executed {
        Executed::on(&Action::Click { id: ElementId(id) }, on)
    }

    #[test]
    fn the_fourth_same_action_on_the_same_element_in_a_row_ends_the_run() {
        let mut t = Termination::default();
        let here = page("http://shop/", 1, "button", "Apply");
        let other = page("http://shop/", 2, "button", "Reset");
        assert_eq!(t.executed(&click(1, &here)), None);
        assert_eq!(t.executed(&click(1, &here)), None);
        assert_eq!(
            t.executed(&click(2, &other)),
            None,
            "a different action resets the count"
        );
        assert_eq!(t.executed(&click(2, &other)), None);
        assert_eq!(t.executed(&click(2, &other)), None, "three in a row go on");
        assert_eq!(t.executed(&click(2, &other)), Some(RunStatus::Repeated));
    }

    #[test]
    fn the_same_id_on_renumbered_pages_is_never_a_repeat() {
        let mut t = Termination::default();
        for (n, name) in ["Phones", "Laptops", "Tablets", "Cameras", "Audio"]
            .iter()
            .enumerate()
        {
            let obs = page(&format!("http://shop/{n}"), 0, "link", name);
            assert_eq!(t.executed(&click(0, &obs)), None, "page {n}");
        }
    }

    #[test]
    fn the_same_element_under_new_ids_is_a_repeat() {
        let mut t = Termination::default();
        let statuses: Vec<_> = (0..4)
            .map(|id| t.executed(&click(id, &page("http://shop/", id, "button", "Apply"))))
            .collect();
        assert_eq!(statuses, [None, None, None, Some(RunStatus::Repeated)]);
    }

    #[test]
    fn three_unreadable_proposals_in_a_row_end_the_run() {
        let mut t = Termination::default();
        assert_eq!(t.unparseable(), None);
        assert_eq!(t.unparseable(), None);
        t.executed(&Executed::on(&Action::GoBack, &Observation::default()));
        assert_eq!(
            t.unparseable(),
            None,
            "a readable step in between resets it"
        );
        assert_eq!(t.unparseable(), None);
        assert_eq!(t.unparseable(), Some(RunStatus::ParseFailures));
    }
}
