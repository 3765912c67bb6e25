//! Deterministic, allocation-free random numbers for subject variability and noise.
//!
//! SplitMix64 for seeding/splitting and xoshiro256++ for draws (Blackman & Vigna 2018). A
//! study seed is split deterministically per subject and condition with [`Rng::split`].

/// xoshiro256++ generator. Same seed ⇒ same stream on every platform.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// Generator from a 64-bit seed.
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        Rng { s: [splitmix64(&mut x), splitmix64(&mut x), splitmix64(&mut x), splitmix64(&mut x)] }
    }

    /// Independent child generator for stream `stream` (e.g. subject index), derived from
    /// this generator's seed state without advancing it.
    pub fn split(&self, stream: u64) -> Self {
        let mut x = self.s[0] ^ self.s[3].rotate_left(17) ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
        Rng { s: [splitmix64(&mut x), splitmix64(&mut x), splitmix64(&mut x), splitmix64(&mut x)] }
    }

    /// Next raw 64-bit value.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[0].wrapping_add(self.s[3]).rotate_left(23).wrapping_add(self.s[0]);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform draw in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        // the value is below 2^53: converting through i64 is exact and one instruction (u64 → f64
        // is several on x86-64 without AVX-512)
        ((self.next_u64() >> 11) as i64) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform draw in [lo, hi).
    pub fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal draw (Box–Muller, one value per call).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        crate::math::sqrt(-2.0 * crate::math::log(u1)) * crate::math::cos(core::f64::consts::TAU * u2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn deterministic_and_uniform_moments() {
        let mut a = Rng::new(42);
        let mut b = Rng::new(42);
        for _ in 0..100 { assert_eq!(a.next_u64(), b.next_u64()); }
        let mut r = Rng::new(7);
        let n = 200_000;
        let (mut m, mut m2) = (0.0, 0.0);
        for _ in 0..n { let x = r.normal(); m += x; m2 += x * x; }
        m /= n as f64; m2 /= n as f64;
        assert!(m.abs() < 0.01 && (m2 - 1.0).abs() < 0.02, "mean {m} var {m2}");
        assert_ne!(Rng::new(1).split(0).next_u64(), Rng::new(1).split(1).next_u64());
    }
}
