//! Recordings: variables sampled after finitialize and every `record_interval` (as NEURON's
//! `Vector.record`, after the state update of a step).

use super::VarRef;

/// Not `Clone`: once bound it holds addresses into its simulation's arrays, which a copy would
/// keep reading.
#[derive(Debug, Default)]
pub struct Recorder {
    pub names: Vec<String>,
    pub refs: Vec<VarRef>,
    /// Sample every this many steps.
    pub every: u64,
    pub t: Vec<f64>,
    pub columns: Vec<Vec<f64>>,
    /// Where each variable of `refs` is stored (null for t), set by [`Recorder::bind`]; empty
    /// until then.
    sources: Vec<*const f64>,
    /// Samples that `t` and every column can take without growing.
    room: usize,
    /// Set when a column could not grow: the time of the sample not taken and the bytes the
    /// traces held. No sample is taken after it (see [`Recorder::out_of_memory`]).
    failed: Option<(f64, usize)>,
}

impl Recorder {
    pub fn new(every: u64) -> Recorder {
        Recorder {
            every: every.max(1),
            ..Recorder::default()
        }
    }

    pub fn add(&mut self, name: String, r: VarRef) {
        self.names.push(name);
        self.refs.push(r);
        self.columns.push(Vec::new());
        self.sources.clear();
        self.room = 0;
    }

    /// Binds every recorded variable to the address `address` gives (`None` for t); when some
    /// variable has none, none is bound.
    ///
    /// # Safety
    /// Every address must stay valid for reads until the next `bind` or `add`, for as long as
    /// [`Recorder::sample_bound`] is called.
    pub unsafe fn bind(&mut self, mut address: impl FnMut(VarRef) -> Option<*const f64>) {
        self.sources.clear();
        for &r in &self.refs {
            let p = if r == VarRef::Time {
                std::ptr::null()
            } else {
                match address(r) {
                    Some(p) => p,
                    None => {
                        self.sources.clear();
                        return;
                    }
                }
            };
            self.sources.push(p);
        }
    }

    /// Whether every variable is bound (or there are none).
    pub fn is_bound(&self) -> bool {
        self.sources.len() == self.refs.len()
    }

    pub fn clear(&mut self) {
        self.t.clear();
        for c in &mut self.columns {
            c.clear();
        }
        self.failed = None;
        self.room = self.free_room();
    }

    /// Makes room for the samples of a run of `steps` steps, so that recording every step does not
    /// regrow and copy the columns while the run goes on (at most 2²² samples per column are
    /// reserved; longer runs grow as they go). Memory that cannot be had now is not an error
    /// here: the columns then grow as they go, and a column that cannot grow stops the recording
    /// ([`Recorder::out_of_memory`]).
    pub fn reserve_for(&mut self, steps: u64) {
        if self.names.is_empty() {
            return;
        }
        let samples = (steps / self.every).saturating_add(2).min(1 << 22) as usize;
        for v in std::iter::once(&mut self.t).chain(&mut self.columns) {
            let _ = v.try_reserve_exact(samples.saturating_sub(v.len()));
        }
        self.room = self.free_room();
    }

    /// The fewest samples any column (or t) takes without growing.
    fn free_room(&self) -> usize {
        let free = |v: &Vec<f64>| v.capacity() - v.len();
        (self.columns.iter().map(free)).fold(free(&self.t), usize::min)
    }

    /// Makes room for at least one more sample in every column (doubling what they hold), or
    /// notes the failure and returns false.
    #[cold]
    fn grow(&mut self, t: f64) -> bool {
        if self.failed.is_some() {
            return false;
        }
        let more = self.t.len().max(1024);
        for v in std::iter::once(&mut self.t).chain(&mut self.columns) {
            if v.capacity() == v.len() && v.try_reserve(more).is_err() {
                let held = (self.columns.iter().map(Vec::capacity))
                    .fold(self.t.capacity(), usize::saturating_add);
                self.failed = Some((t, held.saturating_mul(8)));
                return false;
            }
        }
        self.room = self.free_room();
        true
    }

    /// Why the recording stopped early, if it did: a column that could not grow (out of memory).
    /// The run should then stop, since its traces are incomplete.
    pub fn out_of_memory(&self) -> Option<String> {
        let (t, bytes) = self.failed?;
        Some(format!(
            "out of memory while recording at t = {t} ms: the traces held {} ({} samples × {} columns) and could not grow",
            crate::out::limits::human_bytes(bytes as u128),
            self.t.len(),
            self.columns.len() + 1
        ))
    }

    /// Whether step number `step` (1 for the first step after finitialize; 0 for finitialize) is
    /// sampled.
    pub fn due(&self, step: u64) -> bool {
        step.is_multiple_of(self.every)
    }

    #[inline]
    pub fn sample(&mut self, t: f64, get: impl Fn(VarRef) -> f64) {
        if self.room == 0 && !self.grow(t) {
            return;
        }
        self.room -= 1;
        self.t.push(t);
        for (col, r) in self.columns.iter_mut().zip(&self.refs) {
            col.push(get(*r));
        }
    }

    /// [`Recorder::sample`] through the addresses of [`Recorder::bind`] (the caller checked
    /// [`Recorder::is_bound`]).
    #[inline]
    pub fn sample_bound(&mut self, t: f64) {
        if self.room == 0 && !self.grow(t) {
            return;
        }
        self.room -= 1;
        self.t.push(t);
        for (col, &p) in self.columns.iter_mut().zip(&self.sources) {
            // SAFETY: `bind`'s caller keeps every non-null address valid for reads.
            col.push(if p.is_null() { t } else { unsafe { *p } });
        }
    }

    pub fn traces(&self) -> crate::out::Traces {
        crate::out::Traces {
            names: self.names.clone(),
            t: self.t.clone(),
            columns: self.columns.clone(),
        }
    }

    /// The traces, moved out (no copy of a large recording at the end of a run); the recorder is
    /// left with its variables and no samples.
    pub fn take_traces(&mut self) -> crate::out::Traces {
        let columns = (self.columns.iter_mut()).map(std::mem::take).collect();
        self.room = 0;
        crate::out::Traces {
            names: self.names.clone(),
            t: std::mem::take(&mut self.t),
            columns,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_grow_as_they_go_and_stay_aligned() {
        let mut r = Recorder::new(1);
        r.add("a".into(), VarRef::Time);
        r.add("b".into(), VarRef::Time);
        r.reserve_for(10);
        for i in 0..5000 {
            r.sample(f64::from(i), |_| 2.0);
        }
        assert_eq!(r.t.len(), 5000);
        assert!(r.columns.iter().all(|c| c.len() == 5000 && c[4999] == 2.0));
        assert_eq!(r.out_of_memory(), None);
        let traces = r.take_traces();
        assert_eq!((traces.t.len(), traces.columns[1].len()), (5000, 5000));
        assert!(r.t.is_empty() && r.columns.iter().all(Vec::is_empty));
        r.sample(1.0, |_| 3.0);
        assert_eq!((r.t.len(), r.columns[0].len()), (1, 1));
    }

    #[test]
    fn a_column_that_cannot_grow_stops_the_recording() {
        let mut r = Recorder::new(1);
        r.add("a".into(), VarRef::Time);
        r.sample(0.0, |_| 1.0);
        // as if the allocator had refused to grow a column
        r.room = 0;
        r.failed = Some((0.5, 1 << 30));
        r.sample(0.5, |_| 1.0);
        r.sample(1.0, |_| 1.0);
        assert_eq!((r.t.len(), r.columns[0].len()), (1, 1));
        let why = r.out_of_memory().unwrap();
        assert!(
            why.starts_with("out of memory while recording at t = 0.5 ms: the traces held 1.1 GB"),
            "{why}"
        );
        r.clear();
        assert_eq!(r.out_of_memory(), None);
    }
}
