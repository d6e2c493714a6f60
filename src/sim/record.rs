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
    }

    /// Makes room for the samples of a run of `steps` steps, so that recording every step does not
    /// regrow and copy the columns while the run goes on (at most 2²² samples per column are
    /// reserved; longer runs grow as usual).
    pub fn reserve_for(&mut self, steps: u64) {
        if self.names.is_empty() {
            return;
        }
        let samples = (steps / self.every + 2).min(1 << 22) as usize;
        self.t.reserve(samples.saturating_sub(self.t.len()));
        for c in &mut self.columns {
            c.reserve(samples.saturating_sub(c.len()));
        }
    }

    /// Whether step number `step` (1 for the first step after finitialize; 0 for finitialize) is
    /// sampled.
    pub fn due(&self, step: u64) -> bool {
        step.is_multiple_of(self.every)
    }

    #[inline]
    pub fn sample(&mut self, t: f64, get: impl Fn(VarRef) -> f64) {
        self.t.push(t);
        for (col, r) in self.columns.iter_mut().zip(&self.refs) {
            col.push(get(*r));
        }
    }

    /// [`Recorder::sample`] through the addresses of [`Recorder::bind`] (the caller checked
    /// [`Recorder::is_bound`]).
    #[inline]
    pub fn sample_bound(&mut self, t: f64) {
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
}
