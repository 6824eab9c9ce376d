//! numpy's `Generator(PCG64(SeedSequence(seed)))`, bit for bit, so that `reset(seed)` draws the
//! very numbers Gymnasium's `np_random` draws for the same seed.
//!
//! Only the draws Gymnasium's environments use are implemented: `uniform`, `random` (doubles)
//! and small-range `integers` (Lemire's method on the buffered 32-bit stream).

use serde::{Deserialize, Serialize};

const PCG_MULTIPLIER: u128 = (0x2360_ED05_1FC6_5DA4u128 << 64) | 0x4385_DF64_9FCC_F645u128;

/// numpy's SeedSequence for an integer seed with no spawn key, expanded to `n_words` u32 words.
fn seed_sequence_words(seed: u128, n_words: usize) -> Vec<u32> {
    const INIT_A: u32 = 0x43b0_d7e5;
    const MULT_A: u32 = 0x931e_8875;
    const INIT_B: u32 = 0x8b51_f9dd;
    const MULT_B: u32 = 0x58f3_8ded;
    const MIX_MULT_L: u32 = 0xca01_f9dd;
    const MIX_MULT_R: u32 = 0x4973_f715;
    const POOL_SIZE: usize = 4;

    // The integer as little-endian 32-bit words ([0] for zero).
    let mut entropy = Vec::new();
    let mut rest = seed;
    loop {
        entropy.push(rest as u32);
        rest >>= 32;
        if rest == 0 {
            break;
        }
    }

    let mut hash_const = INIT_A;
    let mut hashmix = |value: u32| -> u32 {
        let mut value = value ^ hash_const;
        hash_const = hash_const.wrapping_mul(MULT_A);
        value = value.wrapping_mul(hash_const);
        value ^ (value >> 16)
    };
    let mix = |x: u32, y: u32| -> u32 {
        let r = MIX_MULT_L.wrapping_mul(x).wrapping_sub(MIX_MULT_R.wrapping_mul(y));
        r ^ (r >> 16)
    };

    let mut pool = [0u32; POOL_SIZE];
    for (i, slot) in pool.iter_mut().enumerate() {
        *slot = hashmix(entropy.get(i).copied().unwrap_or(0));
    }
    for i_src in 0..POOL_SIZE {
        for i_dst in 0..POOL_SIZE {
            if i_src != i_dst {
                let h = hashmix(pool[i_src]);
                pool[i_dst] = mix(pool[i_dst], h);
            }
        }
    }
    for &word in entropy.iter().skip(POOL_SIZE) {
        for i_dst in 0..POOL_SIZE {
            let h = hashmix(word);
            pool[i_dst] = mix(pool[i_dst], h);
        }
    }

    let mut hash_const = INIT_B;
    (0..n_words)
        .map(|i| {
            let mut v = pool[i % POOL_SIZE] ^ hash_const;
            hash_const = hash_const.wrapping_mul(MULT_B);
            v = v.wrapping_mul(hash_const);
            v ^ (v >> 16)
        })
        .collect()
}

/// The full state of the generator: enough to continue the stream exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    pub state: u128,
    pub inc: u128,
    /// numpy's 32-bit buffer: the high half of the last 64-bit output, waiting to be used.
    pub buffered_u32: Option<u32>,
}

/// numpy's `np.random.Generator(np.random.PCG64(seed))`, as Gymnasium's `np_random`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NumpyRng {
    s: RngState,
}

impl NumpyRng {
    /// `np.random.default_rng(seed)` (what `gymnasium.utils.seeding.np_random(seed)` builds).
    pub fn from_seed(seed: u64) -> Self {
        let w = seed_sequence_words(seed as u128, 8);
        let word64 = |i: usize| (w[2 * i] as u64) | ((w[2 * i + 1] as u64) << 32);
        let initstate = ((word64(0) as u128) << 64) | word64(1) as u128;
        let initseq = ((word64(2) as u128) << 64) | word64(3) as u128;
        let mut s = RngState { state: 0, inc: (initseq << 1) | 1, buffered_u32: None };
        s.state = s.state.wrapping_mul(PCG_MULTIPLIER).wrapping_add(s.inc);
        s.state = s.state.wrapping_add(initstate);
        s.state = s.state.wrapping_mul(PCG_MULTIPLIER).wrapping_add(s.inc);
        NumpyRng { s }
    }

    pub fn from_state(s: RngState) -> Self {
        NumpyRng { s }
    }

    pub fn state(&self) -> RngState {
        self.s
    }

    /// The next raw 64-bit output (PCG64 XSL-RR).
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.s.state = self.s.state.wrapping_mul(PCG_MULTIPLIER).wrapping_add(self.s.inc);
        let st = self.s.state;
        let xored = ((st >> 64) as u64) ^ (st as u64);
        xored.rotate_right((st >> 122) as u32)
    }

    /// numpy's buffered 32-bit output: one 64-bit draw serves two calls, low half first.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        if let Some(high) = self.s.buffered_u32.take() {
            return high;
        }
        let v = self.next_u64();
        self.s.buffered_u32 = Some((v >> 32) as u32);
        v as u32
    }

    /// `random()`: a double in [0, 1) from the top 53 bits.
    #[inline]
    pub fn random(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// `uniform(low, high)`.
    #[inline]
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.random()
    }

    /// `integers(low, high)` (high exclusive) for ranges below 2^32, as numpy draws them.
    ///
    /// Panics if `high <= low` or the range does not fit 32 bits: callers pass constants.
    pub fn integers(&mut self, low: i64, high: i64) -> i64 {
        assert!(high > low && high - low <= u32::MAX as i64, "integers({low}, {high})");
        let rng = (high - low - 1) as u32;
        if rng == 0 {
            return low;
        }
        let rng_excl = rng as u64 + 1;
        let mut m = self.next_u32() as u64 * rng_excl;
        let mut leftover = m as u32;
        if (leftover as u64) < rng_excl {
            let threshold = ((u32::MAX - rng) as u64 % rng_excl) as u32;
            while leftover < threshold {
                m = self.next_u32() as u64 * rng_excl;
                leftover = m as u32;
            }
        }
        low + (m >> 32) as i64
    }
}

#[cfg(test)]
mod tests {
    use super::NumpyRng;

    /// Vectors printed by numpy 2.4.6: `r = np.random.default_rng(seed)`;
    /// `r.bit_generator.random_raw(3)`, then `r.uniform(-1, 1)`, `r.integers(5, 10)`,
    /// `r.integers(-9999, 9999)`, `r.uniform(0, 5)`.
    #[test]
    fn matches_numpy_default_rng() {
        let cases: [(u64, [u64; 3], f64, i64, i64, f64); 5] = [
            (0, [11749869230777074271, 4976686463289251617, 755828109848996024], -9.66944728942941811e-01, 5, 6264, 4.56377788638860871e+00),
            (1, [9441442522235856127, 17532960557476522086, 2659275481604167885], 8.97298894274487724e-01, 6, -3763, 2.11663224486287849e+00),
            (42, [14276969152011380360, 8095878257575067585, 15838336090824644132], 3.94736058118727806e-01, 6, -8116, 4.87811175818377940e+00),
            (123456789, [511209809126027580, 16725663875132018381, 16258841331763118777], 2.49794550841817342e-01, 5, 5813, 4.12954007181547045e+00),
            (1 << 40, [6655761860222389633, 11588987068175201250, 18358741258079589334], -6.84556594903039661e-01, 8, 3806, 2.36129728895285318e+00),
        ];
        for (seed, raw, u, i1, i2, u2) in cases {
            let mut r = NumpyRng::from_seed(seed);
            assert_eq!([r.next_u64(), r.next_u64(), r.next_u64()], raw, "seed {seed}");
            assert_eq!(r.uniform(-1.0, 1.0), u, "seed {seed}");
            assert_eq!(r.integers(5, 10), i1, "seed {seed}");
            assert_eq!(r.integers(-9999, 9999), i2, "seed {seed}");
            assert_eq!(r.uniform(0.0, 5.0), u2, "seed {seed}");
        }
    }

    #[test]
    fn state_continues_the_stream() {
        let mut a = NumpyRng::from_seed(9);
        a.integers(0, 7); // leaves half a 64-bit draw in the buffer
        let mut b = NumpyRng::from_state(a.state());
        assert_eq!((a.integers(0, 1000), a.random()), (b.integers(0, 1000), b.random()));
    }
}
