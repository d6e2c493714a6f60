//! The older NMODL random functions (`scop_random`, `normrand`, `exprand`, `poisrand`,
//! `set_seed`) as NEURON 9.0.2 computes them by default: one stream for the whole process, a
//! 32-bit linear congruential generator, whatever instance calls it next takes the next number.
//!
//! Measured against NEURON 9.0.2 (draws printed with 17 digits from a test mechanism):
//! - the state is a 32-bit unsigned integer, 1 in a fresh process; `finitialize` leaves it alone;
//! - a uniform draw steps the state to `2147437301 · state + 453816981 (mod 2³²)` and answers
//!   the new state divided by 2³² − 1 (so 0 and 1 are both possible);
//! - `set_seed(x)` sets the state to `x` truncated toward zero, modulo 2³² (−1 gives 2³² − 1);
//! - `exprand(mean)` is `−mean · ln(u)` of one uniform;
//! - `normrand(mean, sd)` is the polar method: `v1 = 2u − 1`, `v2 = 2u′ − 1` from two uniforms
//!   until `w = v1² + v2² < 1`, then `mean + sd · (v1 · √(−2 ln w / w))`; the second normal of
//!   the pair is thrown away;
//! - `poisrand(mean)` counts uniforms: multiply uniforms until the product is no longer above
//!   `e^(−mean)`; the answer is the number of uniforms taken less one (for every mean; NEURON does
//!   not switch to another method for large means).

/// The process-wide state of [`scop_random`](ScopRandom::uniform) and its transforms.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScopRandom {
    state: u32,
}

impl Default for ScopRandom {
    fn default() -> ScopRandom {
        ScopRandom { state: 1 }
    }
}

const MULTIPLIER: u32 = 2_147_437_301;
const INCREMENT: u32 = 453_816_981;

impl ScopRandom {
    /// `scop_random()`: uniform on [0, 1].
    pub fn uniform(&mut self) -> f64 {
        self.state = self.state.wrapping_mul(MULTIPLIER).wrapping_add(INCREMENT);
        f64::from(self.state) / 4_294_967_295.0
    }

    /// `set_seed(seed)`. A seed that is not a number restarts at 0.
    pub fn set_seed(&mut self, seed: f64) {
        // `as i64` truncates toward zero (saturating far outside the range, 0 for NaN).
        self.state = (seed as i64) as u32;
    }

    /// `exprand(mean)`.
    pub fn exponential(&mut self, mean: f64) -> f64 {
        -mean * self.uniform().ln()
    }

    /// `normrand(mean, sd)`.
    pub fn normal(&mut self, mean: f64, sd: f64) -> f64 {
        loop {
            let v1 = 2.0 * self.uniform() - 1.0;
            let v2 = 2.0 * self.uniform() - 1.0;
            let w = v1 * v1 + v2 * v2;
            if w < 1.0 && w != 0.0 {
                return mean + sd * (v1 * (-2.0 * w.ln() / w).sqrt());
            }
        }
    }

    /// `poisrand(mean)`. Ends for every mean: once `e^(−mean)` is 0 the product reaches 0 (a
    /// uniform of exactly 0 ends it too).
    pub fn poisson(&mut self, mean: f64) -> f64 {
        let limit = (-mean).exp();
        let mut count = 0.0;
        let mut product = self.uniform();
        while product > limit {
            count += 1.0;
            product *= self.uniform();
        }
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What NEURON 9.0.2 printed in a fresh process (and again after `set_seed(1)`).
    #[test]
    fn draws_are_neuron_9s() {
        let mut r = ScopRandom::default();
        let first: Vec<f64> = (0..5).map(|_| r.uniform()).collect();
        assert_eq!(
            first,
            [
                0.6056517089264588,
                0.9659154210160289,
                0.3236550931641029,
                0.6630631158275211,
                0.6194403969262355
            ]
        );
        r.set_seed(1.0);
        let normals: Vec<f64> = (0..4).map(|_| r.normal(0.0, 1.0)).collect();
        assert_eq!(
            normals,
            [
                0.09437853773094537,
                -1.257386526325626,
                0.239727172004955,
                -0.0323434850606363
            ]
        );
        r.set_seed(1.0);
        let exps: Vec<f64> = (0..4).map(|_| r.exponential(1.0)).collect();
        assert_eq!(
            exps,
            [
                0.5014501958829883,
                0.03467900448688728,
                1.1280768574726858,
                0.4108850960006747
            ]
        );
        r.set_seed(1.0);
        let counts: Vec<f64> = (0..4).map(|_| r.poisson(3.0)).collect();
        assert_eq!(counts, [6.0, 1.0, 2.0, 2.0]);
        for (seed, want) in [
            (2.0, 0.10564091780819951),
            (2.7, 0.10564091780819951),
            (-1.0, 0.6056732909301467),
            (-2.5, 0.10568408181557527),
            (1e10, 0.08724824085069081),
            (4294967301.0, 0.605608544919083),
            (0.5, 0.1056624998118874),
        ] {
            r.set_seed(seed);
            assert_eq!(r.uniform(), want, "set_seed({seed})");
        }
    }

    #[test]
    fn poisson_ends_for_huge_means() {
        let mut r = ScopRandom::default();
        assert!(r.poisson(1e6) > 0.0);
        assert!(r.poisson(f64::INFINITY).is_finite());
    }
}
