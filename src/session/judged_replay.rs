//! The inspector's view of a judged session: judgements are appended at the
//! journal's end, after the run, but belong beside the comparison of the
//! step they judge. This journal presents the session's events with each
//! judgement moved there, so a replay that stops at that step meets it.

use std::ops::Range;

use super::reader::Session;
use crate::app::replay::Journal;
use crate::planner::StepEvent;

pub struct JudgedBeside {
    session: Session,
    /// Real line indices in the order the inspector sees them.
    order: Vec<usize>,
}

impl JudgedBeside {
    pub fn new(session: Session) -> JudgedBeside {
        let heads = session.heads();
        let of_kind = |kind: &str| -> Vec<(usize, u32)> {
            heads
                .iter()
                .enumerate()
                .filter(|(_, h)| &*h.kind == kind)
                .map(|(i, h)| (i, h.step))
                .collect()
        };
        // A judgement's step is the step it judges, a comparison's the step
        // it compares.
        let judged = of_kind("judged");
        if judged.is_empty() {
            let order = (0..heads.len()).collect();
            return JudgedBeside { session, order };
        }
        let compared_at: Vec<(u32, usize)> = of_kind("compared")
            .into_iter()
            .map(|(i, s)| (s, i))
            .collect();
        let mut after: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
        let mut orphans = Vec::new();
        for (i, step) in &judged {
            match compared_at.iter().find(|(s, _)| s == step) {
                Some((_, c)) => after.entry(*c).or_default().push(*i),
                None => orphans.push(*i),
            }
        }
        let mut order = Vec::with_capacity(heads.len());
        for (i, h) in heads.iter().enumerate() {
            if &*h.kind == "judged" {
                continue;
            }
            order.push(i);
            if let Some(js) = after.get(&i) {
                order.extend(js);
            }
        }
        order.extend(orphans);
        JudgedBeside { session, order }
    }

    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The real line indices shown at positions `range`.
    pub fn order(&self) -> &[usize] {
        &self.order
    }
}

impl Journal for JudgedBeside {
    fn len(&self) -> usize {
        self.order.len()
    }

    fn pages(&self) -> Vec<(usize, u32)> {
        let heads = self.session.heads();
        self.order
            .iter()
            .enumerate()
            .filter_map(|(v, &i)| {
                let h = &heads[i];
                (&*h.kind == "observed").then_some((v, h.step))
            })
            .collect()
    }

    fn events(&self, range: Range<usize>, carried: bool) -> Vec<(usize, StepEvent)> {
        let range = range.start.min(self.order.len())..range.end.min(self.order.len());
        let mut out = Vec::new();
        // Contiguous runs of real lines are decoded together.
        let mut v = range.start;
        while v < range.end {
            let start = self.order[v];
            let mut len = 1;
            while v + len < range.end && self.order[v + len] == start + len {
                len += 1;
            }
            for (real, e) in self.session.events(start..start + len, carried) {
                out.push((v + (real - start), e));
            }
            v += len;
        }
        out
    }
}
