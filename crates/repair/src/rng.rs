//! A small seeded random number generator (SplitMix64 seeding a xorshift64*) for PatchMatch's
//! random initialisation and random search. Each band of work gets its own stream derived from
//! the seed and the band's identity, so the result does not depend on how many threads ran it.

/// xorshift64* generator.
#[derive(Clone, Debug)]
pub(crate) struct Rng(u64);

#[inline]
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A stream for `seed` and the work item identified by `ids`.
    pub(crate) fn new(seed: u64, ids: &[u64]) -> Self {
        let mut s = splitmix(seed);
        for &id in ids {
            s = splitmix(s ^ id.wrapping_mul(0xD6E8_FEB8_6659_FD93));
        }
        Rng(if s == 0 { 0x2545_F491_4F6C_DD1D } else { s })
    }

    #[inline]
    pub(crate) fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `0..n` (n > 0).
    #[inline]
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() >> 32) as usize * n) >> 32
    }

    /// Uniform in `-r..=r`.
    #[inline]
    pub(crate) fn offset(&mut self, r: i64) -> i64 {
        self.below((2 * r + 1) as usize) as i64 - r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_deterministic_and_distinct() {
        let a: Vec<u64> = {
            let mut r = Rng::new(7, &[1, 2]);
            (0..4).map(|_| r.next_u64()).collect()
        };
        let b: Vec<u64> = {
            let mut r = Rng::new(7, &[1, 2]);
            (0..4).map(|_| r.next_u64()).collect()
        };
        let c: Vec<u64> = {
            let mut r = Rng::new(7, &[1, 3]);
            (0..4).map(|_| r.next_u64()).collect()
        };
        assert_eq!(a, b);
        assert_ne!(a, c);
        let mut r = Rng::new(1, &[]);
        let mut hist = [0usize; 5];
        for _ in 0..5000 {
            hist[r.below(5)] += 1;
        }
        assert!(hist.iter().all(|&h| (850..1150).contains(&h)), "{hist:?}");
    }
}
