//! splitmix64: a tiny, fast generator and mixing function whose outputs are
//! the same on every run and machine. Seeded data (the sandbox sites) and
//! repeatable choices (an explore walk's steps) draw from it, so a seed gives
//! the same pages and the same walks forever: changing a constant here
//! changes every page and every resumed walk.

/// The golden-ratio increment of splitmix64.
const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// splitmix64's finalizer: every bit of `z` moves every bit of the result.
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// One 64-bit value from several, in order: `[a, b]` and `[b, a]` differ,
/// and so do `[a]` and `[a, 0]`.
pub fn combine(parts: &[u64]) -> u64 {
    parts
        .iter()
        .fold(GAMMA, |x, p| mix(x ^ p.wrapping_add(GAMMA)))
}

/// The generator: its state advances by [`GAMMA`] and each output is the
/// state mixed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(state: u64) -> SplitMix64 {
        SplitMix64(state)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GAMMA);
        mix(self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The values below were produced by the copies this module replaced
    // (explore's step seeds, the sandbox's generator); a change to them would
    // change every seeded page and every resumed walk.
    #[test]
    fn outputs_are_the_same_as_ever() {
        assert_eq!(combine(&[7, 3, 1, 4, 2]), 0xf5a4_0bdd_54e8_2d22);
        assert_eq!(combine(&[]), GAMMA);
        let mut g = SplitMix64::new(0x7dba_70eb_46a2_b571);
        assert_eq!(g.next_u64(), 0x2cfe_815b_3a01_9549);
        assert_eq!(g.next_u64(), 0x3d71_18f6_a0ce_8031);
    }

    #[test]
    fn combined_parts_are_ordered_and_counted() {
        assert_eq!(combine(&[0, 1, 2]), combine(&[0, 1, 2]));
        assert_ne!(combine(&[0, 1, 2]), combine(&[0, 2, 1]));
        assert_ne!(combine(&[0]), combine(&[0, 0]));
    }
}
