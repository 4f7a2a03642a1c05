//! Seeds: every random draw of the workspace derives from a scenario's seed
//! through SplitMix64 (docs/model.md §12), so results are reproducible and
//! independent of the thread count. The random streams themselves are
//! ChaCha8 (in `sim`); SplitMix64 only spreads seeds apart.

/// The golden-ratio increment of SplitMix64.
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's finaliser (Stafford's mix 13): a bijection of `u64` that
/// sends neighbouring inputs to unrelated outputs.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One SplitMix64 output for state `x` (the state advanced once, then mixed).
pub fn splitmix64(x: u64) -> u64 {
    mix64(x.wrapping_add(GOLDEN_GAMMA))
}

/// A seed derived from `seed` and a `salt` (an exposure or case number).
pub fn derive_seed(seed: u64, salt: u64) -> u64 {
    mix64(
        seed ^ salt
            .wrapping_mul(GOLDEN_GAMMA)
            .wrapping_add(0x6A09_E667_F3BC_C909),
    )
}

/// The seed of stream `index` (an image row, say) under `seed`.
pub fn stream_seed(seed: u64, index: u64) -> u64 {
    mix64(seed ^ index.wrapping_mul(GOLDEN_GAMMA))
}

/// SplitMix64 as a generator: tiny and deterministic, for test images.
#[derive(Debug, Clone)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN_GAMMA);
        mix64(self.0)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_values() {
        // The first outputs of Vigna's splitmix64.c from state 0.
        let mut g = SplitMix(0);
        assert_eq!(g.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(g.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    }
}
