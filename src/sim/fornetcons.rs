//! FOR_NETCONS: NET_RECEIVE's loop over every NetCon that targets the receiving instance
//! (NEURON's typical use: STDP, where each event updates the weights of all the cell's inputs).
//!
//! The lowering turns the loop body into the `ForNetcons` kernel and makes NET_RECEIVE set the
//! instance's `_fornetcons_pending` column instead (`KernelKind::ForNetcons`). Right after each
//! NET_RECEIVE call of such a mechanism, when the flag is set, the simulator runs the kernel once per
//! NetCon targeting the instance, in the order of the model file's `[[netcon]]` entries, with that
//! NetCon's argument vector as `net_args` and the event's `t` and `flag`, and then clears the flag.
//! A model without FOR_NETCONS pays one branch per delivered event.

use super::MechSet;
use super::events::{NetCon, Target};
use super::step::Call;
use super::{SimError, Simulation};
use crate::mech::ir::KernelKind;

/// For a mechanism with a ForNetcons kernel: its pending-flag column and each instance's NetCons.
#[derive(Debug, Clone)]
struct Loops {
    pending: usize,
    netcons_of: Vec<Vec<u32>>,
}

/// The FOR_NETCONS bookkeeping, built once the NetCons exist.
#[derive(Debug, Clone, Default)]
pub(crate) struct ForNetcons {
    /// Indexed by mechanism; `None` for mechanisms without FOR_NETCONS.
    mechs: Vec<Option<Loops>>,
    used: bool,
}

impl ForNetcons {
    pub(crate) fn new(mechs: &[MechSet], netcons: &[NetCon]) -> ForNetcons {
        let mut out = ForNetcons::default();
        for set in mechs {
            let ir = set.exe.ir();
            let loops = match ir.column("_fornetcons_pending") {
                Some(c) if set.exe.has(KernelKind::ForNetcons) => Some(Loops {
                    pending: c as usize,
                    netcons_of: vec![Vec::new(); set.count],
                }),
                _ => None,
            };
            out.used |= loops.is_some();
            out.mechs.push(loops);
        }
        for (k, nc) in netcons.iter().enumerate() {
            if let Some(t) = nc.target
                && let Some(Some(loops)) = out.mechs.get_mut(t.mech as usize)
            {
                loops.netcons_of[t.instance as usize].push(k as u32);
            }
        }
        out
    }

    /// Whether any mechanism in use has a FOR_NETCONS loop (checked once per event).
    pub(crate) fn used(&self) -> bool {
        self.used
    }

    /// The NetCons targeting an instance (empty when its mechanism has no FOR_NETCONS).
    pub(crate) fn netcons_of(&self, target: Target) -> &[u32] {
        match self.mechs.get(target.mech as usize) {
            Some(Some(loops)) => &loops.netcons_of[target.instance as usize],
            _ => &[],
        }
    }
}

impl Simulation {
    /// After NET_RECEIVE delivered an event (`t`, `flag`) to `target`: when it asked for its
    /// FOR_NETCONS loop, the loop body once per NetCon of the instance, then the flag cleared.
    pub(super) fn run_for_netcons(
        &mut self,
        target: Target,
        t: f64,
        flag: f64,
    ) -> Result<(), SimError> {
        let m = target.mech as usize;
        let i = target.instance as usize;
        let Some(Some(loops)) = self.for_netcons.mechs.get(m) else {
            return Ok(());
        };
        let pending = loops.pending;
        if self.mechs[m].columns[pending][i] == 0.0 {
            return Ok(());
        }
        for k in 0..self.for_netcons.netcons_of(target).len() {
            let nc = self.for_netcons.netcons_of(target)[k];
            let call = Call {
                kind: KernelKind::ForNetcons,
                t,
                dt: self.dt,
                instance: target.instance as u64,
                flag,
                netcon: Some(nc),
            };
            self.kernel(m, call)?;
        }
        self.mechs[m].columns[pending][i] = 0.0;
        Ok(())
    }
}
