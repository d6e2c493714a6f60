//! A cheap clock for the co-simulation loop's time split (summary.json `time_split`) and the
//! simulator's time in kernels.
//!
//! The loop's split needs three clock reads per coupling interval, the kernel counters two per
//! kernel kind per step. `Instant::now()` costs ~25 ns here (a
//! vDSO call), as much as a third of the coupling itself, so on x86-64 with an invariant time-stamp
//! counter (constant rate, not stopped in sleep states: CPUID 0x8000_0007 EDX bit 8) the loop reads
//! the TSC instead (~8 ns, no call). Ticks are turned into seconds with the loop's own wall time: the
//! loop is timed with both `Instant` and the ticks, so no separate calibration pause is needed and
//! the parts add up to the wall time. Elsewhere the ticks are nanoseconds from `Instant`.

use std::time::Instant;

/// A tick counter. The TSC is not serialising and need not agree across cores or after a VM
/// migration, so a later reading may be smaller: differences are taken with `saturating_sub`.
#[derive(Debug, Clone)]
pub struct Ticks {
    epoch: Instant,
    epoch_tick: u64,
    tsc: bool,
}

impl Ticks {
    pub fn new() -> Ticks {
        let mut ticks = Ticks {
            epoch: Instant::now(),
            epoch_tick: 0,
            tsc: invariant_tsc(),
        };
        ticks.epoch_tick = ticks.now();
        ticks
    }

    /// `ticks` in seconds, at the rate measured since this clock was made (its wall time over its
    /// tick count; exact when the ticks are nanoseconds from `Instant`).
    pub fn seconds(&self, ticks: u64) -> f64 {
        let since = self.now().saturating_sub(self.epoch_tick);
        ticks as f64 * seconds_per_tick(since, self.epoch.elapsed().as_secs_f64())
    }

    /// Whether the ticks come from the time-stamp counter (else from `Instant`, in ns).
    pub fn uses_tsc(&self) -> bool {
        self.tsc
    }

    /// The current tick count.
    #[inline(always)]
    pub fn now(&self) -> u64 {
        #[cfg(target_arch = "x86_64")]
        if self.tsc {
            // SAFETY: RDTSC has no preconditions (it is present on every x86-64 CPU and does not
            // touch memory).
            return unsafe { core::arch::x86_64::_rdtsc() };
        }
        self.epoch.elapsed().as_nanos() as u64
    }
}

impl Default for Ticks {
    fn default() -> Self {
        Ticks::new()
    }
}

/// Seconds per tick, from one interval measured both in ticks and in wall seconds.
pub fn seconds_per_tick(ticks: u64, wall_s: f64) -> f64 {
    if ticks == 0 {
        0.0
    } else {
        wall_s / ticks as f64
    }
}

#[cfg(target_arch = "x86_64")]
fn invariant_tsc() -> bool {
    use core::arch::x86_64::__cpuid;
    // the extended leaf 0x8000_0007 exists only if leaf 0x8000_0000 says so
    __cpuid(0x8000_0000).eax >= 0x8000_0007 && __cpuid(0x8000_0007).edx & (1 << 8) != 0
}

#[cfg(not(target_arch = "x86_64"))]
fn invariant_tsc() -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_do_not_go_back_and_convert_with_the_wall_time() {
        let clock = Ticks::new();
        let mut last = clock.now();
        for _ in 0..10_000 {
            let t = clock.now();
            assert!(t >= last);
            last = t;
        }
        assert!((seconds_per_tick(2_000, 1e-6) - 5e-10).abs() < 1e-24);
        assert_eq!(seconds_per_tick(0, 1.0), 0.0);
    }
}
