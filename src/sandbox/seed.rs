//! Deterministic seeded data: a tiny PRNG of our own and the word lists the sites build from.
//!
//! Everything a site shows derives from one `u64` seed through [`Rng`], so the same seed gives
//! byte-identical pages on every run and every machine (no `HashMap` order, no clock).

use crate::splitmix::{SplitMix64, mix};

/// The seed every site uses unless a caller asks for another one.
pub const DEFAULT_SEED: u64 = 0x00d1_ea5c_09e5_eed5;

/// The sandbox world's "today": dates are fixed so pages never depend on the wall clock.
pub const TODAY: Date = Date {
    y: 2025,
    m: 6,
    d: 1,
};

/// splitmix64: tiny, fast, and good enough to make varied but reproducible test data.
#[derive(Debug, Clone)]
pub struct Rng(SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(SplitMix64::new(seed))
    }

    /// A generator for one named stream, so adding items to one site does not shift another.
    pub fn stream(seed: u64, name: &str) -> Rng {
        let mut h = seed;
        for b in name.bytes() {
            h = mix(h ^ u64::from(b));
        }
        Rng::new(h)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// A number in `0..n` (`n` > 0; returns 0 for `n == 0` rather than dividing by zero).
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 { 0 } else { self.next_u64() % n }
    }

    /// A number in `lo..=hi`.
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.below(hi.saturating_sub(lo) + 1)
    }

    pub fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }

    /// One element of a non-empty slice (the word lists below are all non-empty).
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        let i = self.below(items.len() as u64) as usize;
        &items[i.min(items.len().saturating_sub(1))]
    }

    /// `k` distinct elements, in the order they appear in `items`.
    pub fn sample<T: Clone>(&mut self, items: &[T], k: usize) -> Vec<T> {
        let mut idx: Vec<usize> = (0..items.len()).collect();
        for i in (1..idx.len()).rev() {
            let j = self.below(i as u64 + 1) as usize;
            idx.swap(i, j);
        }
        let mut chosen: Vec<usize> = idx.into_iter().take(k).collect();
        chosen.sort_unstable();
        chosen.into_iter().map(|i| items[i].clone()).collect()
    }
}

/// A calendar date, enough for "posted on" lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Date {
    pub y: i32,
    pub m: u32,
    pub d: u32,
}

impl Date {
    /// The date `days` before this one.
    pub fn minus_days(self, days: u32) -> Date {
        let mut date = self;
        for _ in 0..days {
            if date.d > 1 {
                date.d -= 1;
            } else {
                date.m = if date.m == 1 { 12 } else { date.m - 1 };
                if date.m == 12 {
                    date.y -= 1;
                }
                date.d = days_in_month(date.y, date.m);
            }
        }
        date
    }

    /// "Mar 4, 2025".
    pub fn pretty(self) -> String {
        const MONTHS: [&str; 12] = [
            "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
        ];
        let month = MONTHS[(self.m.clamp(1, 12) - 1) as usize];
        format!("{month} {}, {}", self.d, self.y)
    }
}

impl std::fmt::Display for Date {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:04}-{:02}-{:02}", self.y, self.m, self.d)
    }
}

fn days_in_month(y: i32, m: u32) -> u32 {
    match m {
        2 if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// User names shared by the sites' seeded people (sellers, reviewers, posters).
pub const USER_NAMES: &[&str] = &[
    "liam", "olivia", "noah", "ava", "mia", "lucas", "sofia", "mateo", "amelia", "ethan", "harper",
    "james", "isla", "leo", "chloe", "oscar", "nora", "felix", "ruby", "hugo", "zoe", "arjun",
    "priya", "kenji", "yuki", "omar", "layla", "diego", "lucia", "tomas", "ingrid", "sven", "anya",
    "marco", "elena", "kofi", "ama", "wei", "mei", "sam",
];

pub const FIRST_WORDS: &[&str] = &[
    "Honestly",
    "Overall",
    "After a month",
    "For the price",
    "Out of the box",
    "So far",
    "To be fair",
    "In short",
];

pub const PRAISE: &[&str] = &[
    "it works exactly as described",
    "the quality is better than I expected",
    "it arrived quickly and well packed",
    "it does the job without fuss",
    "my family uses it every day",
    "it feels sturdy and well made",
];

pub const COMPLAINTS: &[&str] = &[
    "the instructions were confusing",
    "the colour is a bit off from the photos",
    "it is smaller than I thought",
    "shipping took longer than promised",
    "it stopped working after two weeks",
    "the finish scratches easily",
];

/// Capitalise the first letter ("emma" -> "Emma").
pub fn capitalise(word: &str) -> String {
    let mut chars = word.chars();
    match chars.next() {
        Some(c) => c.to_uppercase().chain(chars).collect(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_gives_same_sequence() {
        let a: Vec<u64> = (0..5)
            .scan(Rng::new(7), |r, _| Some(r.next_u64()))
            .collect();
        let b: Vec<u64> = (0..5)
            .scan(Rng::new(7), |r, _| Some(r.next_u64()))
            .collect();
        assert_eq!(a, b);
        let c: Vec<u64> = (0..5)
            .scan(Rng::new(8), |r, _| Some(r.next_u64()))
            .collect();
        assert_ne!(a, c);
    }

    #[test]
    fn a_named_stream_draws_what_it_always_drew() {
        // Every seeded page derives from these: a change would change them all.
        let mut shop = Rng::stream(DEFAULT_SEED, "shop");
        assert_eq!(shop.next_u64(), 0x2cfe_815b_3a01_9549);
        assert_eq!(shop.next_u64(), 0x3d71_18f6_a0ce_8031);
    }

    #[test]
    fn named_streams_are_independent() {
        assert_ne!(
            Rng::stream(1, "shop").next_u64(),
            Rng::stream(1, "forum").next_u64()
        );
        assert_eq!(
            Rng::stream(1, "shop").next_u64(),
            Rng::stream(1, "shop").next_u64()
        );
    }

    #[test]
    fn range_and_below_stay_in_bounds() {
        let mut r = Rng::new(3);
        for _ in 0..1000 {
            let v = r.range(5, 9);
            assert!((5..=9).contains(&v));
            assert!(r.below(3) < 3);
        }
        assert_eq!(r.below(0), 0);
    }

    #[test]
    fn sample_returns_distinct_items_in_source_order() {
        let mut r = Rng::new(11);
        let items = [1, 2, 3, 4, 5, 6];
        let s = r.sample(&items, 3);
        assert_eq!(s.len(), 3);
        assert!(s.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(r.sample(&items, 10).len(), 6);
    }

    #[test]
    fn minus_days_crosses_months_and_years() {
        assert_eq!(TODAY.minus_days(1).to_string(), "2025-05-31");
        assert_eq!(
            Date {
                y: 2025,
                m: 1,
                d: 1
            }
            .minus_days(1)
            .to_string(),
            "2024-12-31"
        );
        assert_eq!(
            Date {
                y: 2024,
                m: 3,
                d: 1
            }
            .minus_days(1)
            .to_string(),
            "2024-02-29"
        );
        assert_eq!(TODAY.pretty(), "Jun 1, 2025");
    }

    #[test]
    fn capitalise_handles_empty_and_words() {
        assert_eq!(capitalise("emma"), "Emma");
        assert_eq!(capitalise(""), "");
    }
}
