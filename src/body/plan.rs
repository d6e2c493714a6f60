//! The coupling path of the loop, resolved once at start-up: flat lists of raw reads and writes.
//!
//! Every coupled value is a number at a fixed address: a mechanism variable in the neural
//! simulator's arrays ([`NeuralSide::address`]) and a tendon length, joint angle, actuator force,
//! sensor value or actuator control in MuJoCo's mjData ([`Body::address`]). The loop reads and writes
//! them there, with the scale, offset, sign and clamp folded into a few numbers per entry: no name
//! lookups, no matching on the kind of quantity and no allocation per step. A neural side without
//! fixed addresses (the tests' fakes) is reached through `get`/`set` instead, entry by entry.
//!
//! The arithmetic is exactly that of [`Drive::ctrl`] and [`Mapped::value`], so a run gives the same
//! numbers bit for bit. The path comes in a neural half and a body half, joined by one number per
//! drive and per sense; the one-thread loop ([`Plan::drive`], [`Plan::sense`]) and the two-thread
//! loop (each half on its own thread) run the same two halves.

use std::ops::Range;
use std::ptr::NonNull;

use super::cosim::{CosimError, NeuralSide};
use super::link::{Drive, Link, Mapped, Reading, Record, clip};
use super::mujoco::{Body, BodyError};

/// A number at a fixed address.
///
/// Built only from [`Body::address`] / [`Body::ctrl_address`] and [`NeuralSide::address`], whose
/// addresses stay valid while the body and the neural side live; a [`Plan`] is used only inside
/// `cosimulate`, which holds both mutably borrowed for the plan's whole life, so neither can be
/// dropped or moved meanwhile. Nothing else holds a Rust reference to these numbers while the loop
/// reads or writes them (MuJoCo and the JIT kernels reach them through raw pointers too).
#[derive(Debug, Clone, Copy)]
struct Slot(NonNull<f64>);

impl Slot {
    #[inline(always)]
    fn get(self) -> f64 {
        // SAFETY: see the type's comment: the address is valid and not borrowed elsewhere now.
        unsafe { self.0.read() }
    }

    #[inline(always)]
    fn set(self, value: f64) {
        // SAFETY: as for `get`.
        unsafe { self.0.write(value) }
    }
}

/// A mechanism variable: in place, or through the neural side's `get`/`set`.
#[derive(Debug, Clone, Copy)]
enum NeuralSlot<V> {
    Direct(Slot),
    Call(V),
}

impl<V: Copy> NeuralSlot<V> {
    fn new<N: NeuralSide<Var = V>>(neural: &mut N, var: V) -> NeuralSlot<V> {
        match neural.address(var) {
            Some(p) => NeuralSlot::Direct(Slot(p)),
            None => NeuralSlot::Call(var),
        }
    }

    #[inline(always)]
    fn get<N: NeuralSide<Var = V>>(self, neural: &N) -> f64 {
        match self {
            NeuralSlot::Direct(s) => s.get(),
            NeuralSlot::Call(v) => neural.get(v),
        }
    }

    #[inline(always)]
    fn set<N: NeuralSide<Var = V>>(self, neural: &mut N, value: f64) {
        match self {
            NeuralSlot::Direct(s) => s.set(value),
            NeuralSlot::Call(v) => neural.set(v, value),
        }
    }
}

/// `[[drive]]`'s arithmetic: `ctrl = clamp(gain · value + offset, lo, hi)` with gain = sign · scale
/// (the product [`Drive::ctrl`] forms first) and lo, hi = ±∞ without a clamp (`clamp` then returns
/// its input unchanged, NaN and −0 included).
#[derive(Debug, Clone, Copy)]
struct DriveMap {
    gain: f64,
    offset: f64,
    lo: f64,
    hi: f64,
}

impl DriveMap {
    fn new<V>(d: &Drive<V>) -> DriveMap {
        let (lo, hi) = d.clamp.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        DriveMap {
            gain: d.sign * d.scale,
            offset: d.offset,
            lo,
            hi,
        }
    }

    #[inline(always)]
    fn ctrl(&self, value: f64) -> f64 {
        (self.gain * value + self.offset).clamp(self.lo, self.hi)
    }
}

/// A body quantity mapped as `scale · (value − reference) + offset` ([`Mapped::value`]).
#[derive(Debug, Clone, Copy)]
struct MappedOp {
    at: Slot,
    scale: f64,
    reference: f64,
    offset: f64,
}

impl MappedOp {
    #[inline(always)]
    fn value(&self) -> f64 {
        self.scale * (self.at.get() - self.reference) + self.offset
    }
}

/// A recorded body quantity: a [`MappedOp`] whose reading is first clipped to `[lo, hi]` (an
/// actuator's ctrlrange for a `ctrl` record, ±∞ otherwise, where [`clip`] returns its input as it
/// is, NaN and −0 included).
#[derive(Debug, Clone, Copy)]
struct RecordOp {
    op: MappedOp,
    lo: f64,
    hi: f64,
}

impl RecordOp {
    #[inline(always)]
    fn value(&self) -> f64 {
        let m = &self.op;
        m.scale * (clip(m.at.get(), self.lo, self.hi) - m.reference) + m.offset
    }
}

/// The neural half of the coupling path: the variables the drives read and the senses write.
///
/// The two halves exist so the parallel loop can keep each on the thread of its own simulator:
/// values cross between them as plain numbers (one per drive, one per sense).
pub struct NeuralOps<V> {
    /// The variable each drive reads, drive after drive.
    drive_from: Vec<NeuralSlot<V>>,
    /// Every sense's target variables, sense after sense, in the linking file's order.
    targets: Vec<NeuralSlot<V>>,
    /// Which `targets` each sense writes.
    sense_targets: Vec<Range<usize>>,
}

// SAFETY: the addresses of a NeuralOps are slots of one neural side's arrays (see `Slot`). The loop
// moves a NeuralOps only to the thread that then holds that neural side (`&mut N`, with N: Send) and
// uses it only there, so its reads and writes are that thread's own accesses to the neural side.
unsafe impl<V: Send> Send for NeuralOps<V> {}

impl<V: Copy> NeuralOps<V> {
    /// Step 1, neural half: each drive's value, into `out` (one per drive).
    #[inline]
    pub fn read_drives<N: NeuralSide<Var = V>>(&self, neural: &N, out: &mut [f64]) {
        for (x, from) in out.iter_mut().zip(&self.drive_from) {
            *x = from.get(neural);
        }
    }

    /// Step 2, neural half: each sense's value (one per sense) into its target variables.
    #[inline]
    pub fn write_senses<N: NeuralSide<Var = V>>(&self, neural: &mut N, values: &[f64]) {
        for (&v, range) in values.iter().zip(&self.sense_targets) {
            for t in &self.targets[range.clone()] {
                t.set(neural, v);
            }
        }
    }

    pub fn drives(&self) -> usize {
        self.drive_from.len()
    }

    pub fn senses(&self) -> usize {
        self.sense_targets.len()
    }
}

/// The body half of the coupling path: the controls the drives write, the quantities the senses
/// read, and the body recordings.
pub struct BodyOps {
    /// Each drive's control and its arithmetic, drive after drive.
    drive_ctrl: Vec<(Slot, DriveMap)>,
    /// Each sense's body quantity, sense after sense.
    sense_source: Vec<MappedOp>,
    /// The body recordings, in column order: the mapped records, then the raw actuator controls.
    records: Vec<RecordOp>,
    ctrls: Vec<Slot>,
    /// Whether every sensed quantity is final after `mj_step1` ([`Body::final_after_step1`]).
    senses_final_after_step1: bool,
}

impl BodyOps {
    /// Step 1, body half: the drives' values (one per drive) become the actuator controls.
    #[inline]
    pub fn apply_drives(&self, values: &[f64]) {
        for (&v, (ctrl, map)) in values.iter().zip(&self.drive_ctrl) {
            ctrl.set(map.ctrl(v));
        }
    }

    /// Step 2, body half: each sensed body quantity, mapped, into `out` (one per sense).
    #[inline]
    pub fn read_senses(&self, out: &mut [f64]) {
        for (x, s) in out.iter_mut().zip(&self.sense_source) {
            *x = s.value();
        }
    }

    /// The number of recorded body columns.
    pub fn columns(&self) -> usize {
        self.records.len() + self.ctrls.len()
    }

    /// Whether [`BodyOps::read_senses`] may run between `mj_step1` and `mj_step2`: every sensed
    /// quantity then already has the value the whole `mj_step` leaves.
    pub fn senses_final_after_step1(&self) -> bool {
        self.senses_final_after_step1
    }

    /// The body recordings now, one value per column, into `row`.
    #[inline]
    pub fn sample(&self, row: &mut [f64]) {
        let (mapped, raw) = row.split_at_mut(self.records.len());
        for (x, r) in mapped.iter_mut().zip(&self.records) {
            *x = r.value();
        }
        for (x, c) in raw.iter_mut().zip(&self.ctrls) {
            *x = c.get();
        }
    }
}

/// The resolved coupling path of one run, in its neural and its body half.
pub struct Plan<V> {
    pub neural: NeuralOps<V>,
    pub body: BodyOps,
}

fn no_address(what: &str) -> CosimError {
    CosimError::Body(BodyError::Unsupported(format!(
        "{what}: the index is outside the MuJoCo model's arrays"
    )))
}

/// A sensed quantity (a sense never reads a control: the linking file refuses that).
fn mapped(body: &Body, m: &Mapped, what: &str) -> Result<MappedOp, CosimError> {
    let Reading::Probe(probe) = m.read else {
        return Err(CosimError::Body(BodyError::Unsupported(format!(
            "{what}: a sense cannot read an actuator's control"
        ))));
    };
    Ok(MappedOp {
        at: Slot(body.address(probe).ok_or_else(|| no_address(what))?),
        scale: m.scale,
        reference: m.reference,
        offset: m.offset,
    })
}

/// A recorded quantity: a body quantity, or a control as MuJoCo clips it ([`Reading::Ctrl`]).
fn recorded(body: &mut Body, m: &Mapped, what: &str) -> Result<RecordOp, CosimError> {
    let (at, (lo, hi)) = match m.read {
        Reading::Probe(probe) => (body.address(probe), (f64::NEG_INFINITY, f64::INFINITY)),
        Reading::Ctrl { actuator, range } => (
            body.ctrl_address(actuator),
            range.unwrap_or((f64::NEG_INFINITY, f64::INFINITY)),
        ),
    };
    Ok(RecordOp {
        op: MappedOp {
            at: Slot(at.ok_or_else(|| no_address(what))?),
            scale: m.scale,
            reference: m.reference,
            offset: m.offset,
        },
        lo,
        hi,
    })
}

fn drive_ctrl<V>(body: &mut Body, d: &Drive<V>) -> Result<(Slot, DriveMap), CosimError> {
    let ctrl = body
        .ctrl_address(d.actuator)
        .ok_or_else(|| no_address(&d.actuator_name))?;
    Ok((Slot(ctrl), DriveMap::new(d)))
}

impl<V: Copy> Plan<V> {
    /// Resolves the link's drives and senses and the body recordings (`records`, then the raw
    /// controls of the actuators `ctrls`).
    pub fn new<N: NeuralSide<Var = V>>(
        neural: &mut N,
        body: &mut Body,
        link: &Link<V>,
        records: &[Record],
        ctrls: &[usize],
    ) -> Result<Plan<V>, CosimError> {
        let mut n = NeuralOps {
            drive_from: Vec::with_capacity(link.drives.len()),
            targets: Vec::new(),
            sense_targets: Vec::with_capacity(link.senses.len()),
        };
        let mut b = BodyOps {
            drive_ctrl: Vec::with_capacity(link.drives.len()),
            sense_source: Vec::with_capacity(link.senses.len()),
            records: Vec::with_capacity(records.len()),
            ctrls: Vec::with_capacity(ctrls.len()),
            senses_final_after_step1: link.senses.iter().all(|s| match s.source.read {
                Reading::Probe(p) => body.final_after_step1(p),
                Reading::Ctrl { .. } => true,
            }),
        };
        for d in &link.drives {
            n.drive_from.push(NeuralSlot::new(neural, d.var));
            b.drive_ctrl.push(drive_ctrl(body, d)?);
        }
        for s in &link.senses {
            let start = n.targets.len();
            for &var in &s.targets {
                n.targets.push(NeuralSlot::new(neural, var));
            }
            n.sense_targets.push(start..n.targets.len());
            b.sense_source.push(mapped(body, &s.source, &s.label)?);
        }
        for r in records {
            b.records.push(recorded(body, &r.source, &r.name)?);
        }
        for &a in ctrls {
            let at = body
                .ctrl_address(a)
                .ok_or_else(|| no_address(&format!("actuator #{a}")))?;
            b.ctrls.push(Slot(at));
        }
        Ok(Plan { neural: n, body: b })
    }

    /// Step 1 of docs/link-format.md: the neural forces become the actuator controls, through
    /// `values` (one per drive: the same numbers the two-thread loop hands across).
    #[inline]
    pub fn drive<N: NeuralSide<Var = V>>(&self, neural: &N, values: &mut [f64]) {
        self.neural.read_drives(neural, values);
        self.body.apply_drives(values);
    }

    /// Step 2: the body quantities are written into the neural variables, through `values` (one
    /// per sense).
    #[inline]
    pub fn sense<N: NeuralSide<Var = V>>(&self, neural: &mut N, values: &mut [f64]) {
        self.body.read_senses(values);
        self.neural.write_senses(neural, values);
    }

    /// The number of recorded body columns.
    pub fn columns(&self) -> usize {
        self.body.columns()
    }

    /// The body recordings now, one value per column, into `row`.
    #[inline]
    pub fn sample(&self, row: &mut [f64]) {
        self.body.sample(row)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_folded_drive_formula_is_drive_ctrl_bit_for_bit() {
        for (sign, scale, offset, clamp) in [
            (-1.0, 3e-3, 0.0, None),
            (1.0, 2.0, 0.05, Some((0.0, 0.045))),
            (-1.0, 0.7, -0.3, Some((-1.0, 1.0))),
            (1.0, 1.0, 0.0, None),
        ] {
            let d = Drive {
                from: String::new(),
                var: 0usize,
                actuator_name: String::new(),
                actuator: 0,
                scale,
                offset,
                sign,
                clamp,
            };
            let map = DriveMap::new(&d);
            let values = [
                0.0,
                -0.0,
                1e-300,
                -7.25,
                13.0,
                0.1,
                -2.2e-3,
                f64::NAN,
                f64::INFINITY,
            ];
            for value in values {
                let (got, want) = (map.ctrl(value), d.ctrl(value));
                assert_eq!(got.to_bits(), want.to_bits(), "{value}: {got} vs {want}");
            }
        }
    }
}
