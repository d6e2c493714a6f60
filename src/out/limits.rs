//! Before a run: how large its outputs will be, and whether its traces fit in memory at all.
//!
//! A run keeps its traces in memory until it ends (8 bytes a value), then writes traces.csv (about
//! 20 bytes a value as text) and traces.npy (8 bytes a value). [`check_traces`] turns a run whose
//! traces alone would not fit into the memory available into an error before the run starts, and
//! gives a note for one whose outputs will be large. See docs/outputs.md.

/// More steps than this are refused: beyond 2⁵² steps of dt, adding dt to t no longer reliably
/// advances t (dt is then about half the spacing of doubles near t), so the run would never end.
pub const MAX_STEPS: f64 = 4_503_599_627_370_496.0;

/// Outputs above this size (traces.csv's estimate) are announced with a note before the run.
pub const NOTE_BYTES: u128 = 1_000_000_000;

/// The size of a run's traces: `samples` rows of `columns` numbers (the time column included).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimate {
    pub samples: u128,
    pub columns: u128,
}

impl Estimate {
    /// The traces of a run of `steps` steps sampled every `every` steps (and once after the
    /// initialisation), with `recordings` recorded variables besides t. No recordings: nothing is
    /// kept (the time column is written only beside a recording).
    pub fn of_run(steps: u64, every: u64, recordings: usize) -> Estimate {
        if recordings == 0 {
            return Estimate {
                samples: 0,
                columns: 0,
            };
        }
        Estimate {
            samples: u128::from(steps / every.max(1)) + 1,
            columns: recordings as u128 + 1,
        }
    }

    pub fn values(&self) -> u128 {
        self.samples * self.columns
    }

    /// The traces in memory during the run.
    pub fn memory_bytes(&self) -> u128 {
        8 * self.values()
    }

    /// traces.csv, at about 20 characters a number with its separator.
    pub fn csv_bytes(&self) -> u128 {
        20 * self.values()
    }

    /// traces.npy (its 128-byte header aside).
    pub fn npy_bytes(&self) -> u128 {
        8 * self.values()
    }

    /// `"400000001 samples × 3 columns"`.
    pub fn shape(&self) -> String {
        format!("{} samples × {} columns", self.samples, self.columns)
    }
}

/// A size for people: `512 B`, `3.2 MB`, `1.6 TB` (powers of 1000).
pub fn human_bytes(bytes: u128) -> String {
    const UNITS: [&str; 6] = ["kB", "MB", "GB", "TB", "PB", "EB"];
    if bytes < 1000 {
        return format!("{bytes} B");
    }
    let mut x = bytes as f64 / 1000.0;
    let mut unit = 0;
    while x >= 999.95 && unit + 1 < UNITS.len() {
        x /= 1000.0;
        unit += 1;
    }
    format!("{x:.1} {}", UNITS[unit])
}

/// What the run may use: the memory available (`MemAvailable` in /proc/meminfo), or the
/// process's address-space limit (`ulimit -v`) if that is lower; `None` when neither is known.
pub fn available_memory() -> Option<(u128, &'static str)> {
    let mem = mem_available().map(|b| (b, "the memory available (MemAvailable in /proc/meminfo)"));
    let limit = address_space_limit().map(|b| (b, "the address-space limit (ulimit -v)"));
    match (mem, limit) {
        (Some(m), Some(l)) => Some(if l.0 < m.0 { l } else { m }),
        (m, l) => m.or(l),
    }
}

fn mem_available() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line.split_whitespace().skip(1);
    let n: u128 = words.next()?.parse().ok()?;
    match words.next() {
        Some("kB") => Some(n * 1024),
        None => Some(n),
        Some(_) => None,
    }
}

#[cfg(target_os = "linux")]
fn address_space_limit() -> Option<u128> {
    #[repr(C)]
    struct Rlimit {
        cur: u64,
        max: u64,
    }
    const RLIMIT_AS: i32 = 9;
    const RLIM_INFINITY: u64 = u64::MAX;
    unsafe extern "C" {
        // POSIX getrlimit(2)
        fn getrlimit(resource: i32, rlim: *mut Rlimit) -> i32;
    }
    let mut r = Rlimit { cur: 0, max: 0 };
    // SAFETY: getrlimit writes one struct rlimit (two 64-bit rlim_t on Linux) through the pointer.
    let ok = unsafe { getrlimit(RLIMIT_AS, &mut r) } == 0;
    (ok && r.cur != RLIM_INFINITY).then_some(u128::from(r.cur))
}

#[cfg(not(target_os = "linux"))]
fn address_space_limit() -> Option<u128> {
    None
}

/// The advice for a run whose outputs are too large; `key` names its stop time (`--tstop`,
/// `simulation.tstop`).
pub fn how_to_record_less(key: &str) -> String {
    format!(
        "record less often (simulation.record_interval), record fewer variables ([[record]]) or shorten the run ({key})"
    )
}

/// [`check_traces`] against [`available_memory`] for a run of `steps` steps, with its note (if
/// any) printed; `tstop_flag`: whether `--tstop` set the stop time (for the advice's key).
pub fn check_run_size(
    steps: f64,
    estimate: impl Fn(u64) -> Estimate,
    tstop_flag: bool,
) -> Result<(), String> {
    let key = if tstop_flag {
        "--tstop"
    } else {
        "simulation.tstop"
    };
    let note = check_traces(steps, estimate, available_memory(), key)?;
    // shown with --quiet too: it is about the machine's disk and memory, not the run's progress
    if let Some(note) = note {
        eprintln!("note: {note}");
    }
    Ok(())
}

/// Checks, before a run, the number of steps (`steps`, tstop / dt, unrounded) and the traces
/// `estimate` gives for it. `key` names the stop time where it was set (`--tstop` or
/// `simulation.tstop`), for the advice. Returns a note to print when the outputs will be large, or
/// the reason to refuse the run (for the caller to attach to the stop time): more than
/// [`MAX_STEPS`] steps, or traces that would not fit in [`available_memory`] (`memory`, passed in
/// so that tests can choose it).
pub fn check_traces(
    steps: f64,
    estimate: impl Fn(u64) -> Estimate,
    memory: Option<(u128, &str)>,
    key: &str,
) -> Result<Option<String>, String> {
    if steps.is_nan() || steps > MAX_STEPS {
        return Err(format!(
            "that is {steps:.3e} steps of dt, more than 2^52 ({MAX_STEPS:.3e}), after which t + dt no longer advances t; choose a shorter stop time"
        ));
    }
    let e = estimate(steps.round() as u64);
    let reduce = how_to_record_less(key);
    // the peak is at the end: the traces, and while writing, the text of traces.csv and the
    // bytes of traces.npy beside them
    let peak = e.memory_bytes() + e.csv_bytes() + e.npy_bytes();
    if let Some((bytes, what)) = memory
        && peak > bytes
    {
        return Err(format!(
            "the run would need about {} of memory at its end ({}: {} of traces, and {} and {} while writing traces.csv and traces.npy), more than {what}, {}; {reduce}",
            human_bytes(peak),
            e.shape(),
            human_bytes(e.memory_bytes()),
            human_bytes(e.csv_bytes()),
            human_bytes(e.npy_bytes()),
            human_bytes(bytes)
        ));
    }
    if e.csv_bytes() > NOTE_BYTES {
        return Ok(Some(format!(
            "this run's outputs will be large ({}): traces {} in memory, traces.csv about {}, traces.npy {}; to make them smaller, {reduce}",
            e.shape(),
            human_bytes(e.memory_bytes()),
            human_bytes(e.csv_bytes()),
            human_bytes(e.npy_bytes())
        )));
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_well() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(3_200_000), "3.2 MB");
        assert_eq!(human_bytes(999_990), "1.0 MB");
        assert_eq!(human_bytes(1_600_000_000_000), "1.6 TB");
    }

    #[test]
    fn refuses_too_many_steps_and_traces_that_do_not_fit() {
        let of = |steps| Estimate::of_run(steps, 1, 2);
        let gb = Some((1_000_000_000u128, "the memory available"));
        let e = check_traces(4e301, of, gb, "--tstop").unwrap_err();
        assert!(e.starts_with("that is 4.000e301 steps"), "{e}");
        assert!(check_traces(f64::INFINITY, of, gb, "k").is_err());
        assert!(check_traces(f64::NAN, of, gb, "k").is_err());
        // 4e8 steps × 3 columns × 8 bytes = 9.6 GB
        let e = check_traces(4e8, of, gb, "--tstop").unwrap_err();
        assert!(e.contains("shorten the run (--tstop)"), "{e}");
        assert!(
            e.contains("(400000001 samples × 3 columns: 9.6 GB of traces, and "),
            "{e}"
        );
        assert!(e.contains("more than the memory available, 1.0 GB"), "{e}");
        // 4e6 steps: 96 MB of traces, 240 MB of text and 96 MB of npy, together above 400 MB
        let small = Some((400_000_000u128, "the memory available"));
        let e = check_traces(4e6, of, small, "--tstop").unwrap_err();
        assert!(e.contains("of memory at its end"), "{e}");
        assert!(e.contains("simulation.record_interval"), "{e}");
        // 4e7 steps: 0.96 GB in memory, 2.4 GB of text: a note
        let plenty = Some((100_000_000_000u128, "the memory available"));
        let note = check_traces(4e7, of, plenty, "--tstop").unwrap().unwrap();
        assert!(note.contains("traces.csv about 2.4 GB"), "{note}");
        assert_eq!(check_traces(4e3, of, gb, "k"), Ok(None));
        // nothing recorded: any length of run is fine
        let none = |steps| Estimate::of_run(steps, 1, 0);
        assert_eq!(check_traces(4e12, none, gb, "k"), Ok(None));
    }
}
