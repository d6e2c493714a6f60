//! Side-by-side timing: repetitions of the two sides alternate, and the order flips every repetition
//! (A B, B A, A B, …) so neither side always runs on a cache or a CPU warmed by the other.

use std::time::Instant;

/// The seconds of each repetition of the two sides, in the order they ran.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Paired {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
}

impl Paired {
    pub fn median_a(&self) -> f64 {
        super::median(&self.a)
    }

    pub fn median_b(&self) -> f64 {
        super::median(&self.b)
    }

    /// median(b) / median(a): how many times longer B takes than A.
    pub fn ratio_b_over_a(&self) -> f64 {
        self.median_b() / self.median_a()
    }

    /// The smallest and largest b/a of the repetitions taken in pairs (round r of each side): how
    /// much the ratio moved while the benchmark ran.
    pub fn pair_ratio_range(&self) -> (f64, f64) {
        let ratios = self.a.iter().zip(&self.b).map(|(a, b)| b / a);
        ratios.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
            (lo.min(r), hi.max(r))
        })
    }

    /// "ratio per repetition 0.95–1.10×", with the ratio inverted when `inverse` (a/b).
    pub fn spread(&self, inverse: bool) -> String {
        let (lo, hi) = self.pair_ratio_range();
        let (lo, hi) = if inverse {
            (1.0 / hi, 1.0 / lo)
        } else {
            (lo, hi)
        };
        format!("ratio per repetition {lo:.2}–{hi:.2}×")
    }
}

/// Runs `warmup` untimed rounds of both sides, then `reps` rounds in alternating order. Each closure
/// returns the seconds it measured itself (so start-up work can be left out), or an error that stops
/// the benchmark.
pub fn interleave<A, B>(reps: usize, warmup: usize, mut a: A, mut b: B) -> Result<Paired, String>
where
    A: FnMut() -> Result<f64, String>,
    B: FnMut() -> Result<f64, String>,
{
    for _ in 0..warmup {
        a()?;
        b()?;
    }
    let mut out = Paired::default();
    for rep in 0..reps {
        if rep % 2 == 0 {
            out.a.push(a()?);
            out.b.push(b()?);
        } else {
            out.b.push(b()?);
            out.a.push(a()?);
        }
    }
    Ok(out)
}

/// Like [`interleave`] for any number of sides: round `r` starts with side `r mod n` and goes round
/// (A B C, B C A, C A B, …). Returns the seconds of each side.
pub fn interleave_many(
    reps: usize,
    warmup: usize,
    sides: &mut [&mut dyn FnMut() -> Result<f64, String>],
) -> Result<Vec<Vec<f64>>, String> {
    let n = sides.len();
    for _ in 0..warmup {
        for side in sides.iter_mut() {
            side()?;
        }
    }
    let mut out = vec![Vec::with_capacity(reps); n];
    for rep in 0..reps {
        for k in 0..n {
            let which = (rep + k) % n;
            out[which].push(sides[which]()?);
        }
    }
    Ok(out)
}

/// Seconds `f` takes.
pub fn time<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let start = Instant::now();
    let value = f();
    (value, start.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;

    #[test]
    fn order_alternates_and_warmup_is_not_counted() {
        let log = RefCell::new(Vec::new());
        let paired = interleave(
            3,
            1,
            || {
                log.borrow_mut().push('a');
                Ok(1.0)
            },
            || {
                log.borrow_mut().push('b');
                Ok(3.0)
            },
        )
        .unwrap();
        assert_eq!(log.into_inner().into_iter().collect::<String>(), "ababbaab");
        assert_eq!(paired.a.len(), 3);
        assert_eq!(paired.b.len(), 3);
        assert_eq!(paired.ratio_b_over_a(), 3.0);
        assert_eq!(paired.pair_ratio_range(), (3.0, 3.0));
        let p = Paired {
            a: vec![1.0, 2.0],
            b: vec![2.0, 2.0],
        };
        assert_eq!(p.pair_ratio_range(), (1.0, 2.0));
        assert_eq!(p.spread(false), "ratio per repetition 1.00–2.00×");
        assert_eq!(p.spread(true), "ratio per repetition 0.50–1.00×");
    }

    #[test]
    fn many_sides_rotate() {
        let log = RefCell::new(String::new());
        let mut a = || {
            log.borrow_mut().push('a');
            Ok(1.0)
        };
        let mut b = || {
            log.borrow_mut().push('b');
            Ok(2.0)
        };
        let mut c = || {
            log.borrow_mut().push('c');
            Ok(3.0)
        };
        let out = interleave_many(3, 0, &mut [&mut a, &mut b, &mut c]).unwrap();
        assert_eq!(log.into_inner(), "abcbcacab");
        assert_eq!(out, vec![vec![1.0; 3], vec![2.0; 3], vec![3.0; 3]]);
    }

    #[test]
    fn an_error_stops_the_rounds() {
        let mut calls = 0;
        let r = interleave(
            5,
            0,
            || {
                calls += 1;
                if calls == 2 {
                    Err("broke".to_string())
                } else {
                    Ok(1.0)
                }
            },
            || Ok(1.0),
        );
        assert_eq!(r, Err("broke".to_string()));
    }
}
