//! Which of a suite's units this bench runs: one shard of them (`I/N`, for a batch
//! array) and those whose id contains a text.

use crate::bench::report::parse_shard;

use super::RunnerError;

/// The selection the person asked for; nothing in it keeps every unit.
#[derive(Debug, Clone, Default)]
pub struct Selection {
    /// `I/N`, 1-based: shard I of N.
    pub shard: Option<String>,
    /// Only the units whose id contains this text.
    pub only: Option<String>,
}

impl Selection {
    /// The units selected, keeping their order unless sharding, which orders them by id
    /// first: which shard a unit is in then depends only on the suite, so machines of a
    /// batch array agree without talking. Every unit is in exactly one shard.
    pub fn apply<T>(&self, units: Vec<T>, id: impl Fn(&T) -> &str) -> Result<Vec<T>, RunnerError> {
        let mut units = units;
        if let Some(text) = &self.shard {
            let (i, n) = parse_shard(text)?;
            units.sort_by(|a, b| id(a).cmp(id(b)));
            units = units
                .into_iter()
                .enumerate()
                .filter(|(k, _)| k % n == i - 1)
                .map(|(_, u)| u)
                .collect();
        }
        if let Some(only) = &self.only {
            units.retain(|u| id(u).contains(only.as_str()));
        }
        Ok(units)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(units: &[&'static str]) -> Vec<&'static str> {
        units.to_vec()
    }

    #[test]
    fn no_selection_keeps_every_unit_in_its_order() {
        let all = ids(&["c", "a", "b"]);
        let kept = Selection::default().apply(all.clone(), |u| u).unwrap();
        assert_eq!(kept, all);
    }

    #[test]
    fn the_shards_of_a_suite_split_it_by_id_order_without_overlap() {
        let all = ids(&["e", "b", "d", "a", "c"]);
        let shard = |s: &str| {
            Selection {
                shard: Some(s.into()),
                only: None,
            }
            .apply(all.clone(), |u| u)
            .unwrap()
        };
        assert_eq!(shard("1/2"), ["a", "c", "e"]);
        assert_eq!(shard("2/2"), ["b", "d"]);
    }

    #[test]
    fn only_keeps_the_units_whose_id_contains_the_text_after_sharding() {
        let all = ids(&["click-button#1", "click-link#1", "click-button#2", "type#1"]);
        let selection = Selection {
            shard: Some("1/2".into()),
            only: Some("button".into()),
        };
        // In id order the shard holds click-button#1 and click-link#1; `only` keeps one.
        assert_eq!(selection.apply(all, |u| u).unwrap(), ["click-button#1"]);
    }

    #[test]
    fn a_shard_that_is_not_i_of_n_is_refused() {
        let err = Selection {
            shard: Some("3/2".into()),
            only: None,
        }
        .apply(ids(&["a"]), |u| u)
        .unwrap_err();
        assert!(err.to_string().contains("not a shard"), "{err}");
    }
}
