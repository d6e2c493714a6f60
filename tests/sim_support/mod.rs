//! Hand-written executable mechanisms for the simulator's tests: the IR describes the layout (columns,
//! globals, ions, kernels present) and Rust functions play the kernels, reading and writing the
//! `KernelData` exactly as compiled kernels do. They let the solver be tested against NEURON's numbers
//! independently of the .mod front end and the back ends.
#![allow(dead_code)]

use sinew::mech::ir::{
    Column, Global, ION_FIELDS, IonField, IonUse, Kernel, KernelKind, Mechanism, MechanismKind,
    VarClass,
};
use sinew::mech::runtime::{sinew_net_event, sinew_net_send};
use sinew::mech::{Executable, KernelData};
use sinew::sim::Library;
use std::sync::Mutex;

type KernelFn = fn(&Native, KernelKind, &mut KernelData);

pub struct Native {
    pub ir: Mechanism,
    run: KernelFn,
    /// hh's rate table and the celsius it was built for.
    table: Mutex<Option<(f64, Vec<[f64; 6]>)>>,
}

impl Executable for Native {
    fn ir(&self) -> &Mechanism {
        &self.ir
    }
    unsafe fn run(&self, kind: KernelKind, data: &mut KernelData) {
        (self.run)(self, kind, data)
    }
}

fn col(name: &str, class: VarClass, default: f64) -> Column {
    Column {
        name: name.into(),
        class,
        range: true,
        default,
        unit: None,
        array_len: 0,
    }
}

fn mechanism(
    name: &str,
    kind: MechanismKind,
    columns: Vec<Column>,
    kernels: &[KernelKind],
) -> Mechanism {
    Mechanism {
        name: name.into(),
        kind,
        columns,
        globals: Vec::new(),
        ions: Vec::new(),
        pointers: Vec::new(),
        functions: Vec::new(),
        kernels: kernels
            .iter()
            .map(|&k| {
                (
                    k,
                    Kernel {
                        name: format!("{k:?}"),
                        locals: Vec::new(),
                        body: Vec::new(),
                    },
                )
            })
            .collect(),
        net_receive_args: 0,
        electrode_current: false,
        halve_dt_for_second_order: false,
        second_order_extrapolated_by: None,
        second_order_extrapolation: false,
        randoms: vec![],
    }
}

// Accessors over the raw KernelData (the tests' kernels are trusted to stay in range).
fn c(d: &KernelData, column: usize, i: usize) -> *mut f64 {
    unsafe { (*d.columns.add(column)).add(i) }
}
fn node(d: &KernelData, i: usize) -> usize {
    unsafe { *d.node_index.add(i) as usize }
}
fn v(d: &KernelData, i: usize) -> f64 {
    unsafe { *d.node_v.add(node(d, i)) }
}
fn ion(d: &KernelData, slot: usize, field: IonField, i: usize) -> *mut f64 {
    unsafe {
        let idx = *(*d.ion_index.add(slot)).add(i) as usize;
        (*d.ion_fields.add(slot * ION_FIELDS + field as usize)).add(idx)
    }
}
fn get(d: &KernelData, column: usize, i: usize) -> f64 {
    unsafe { *c(d, column, i) }
}
fn set(d: &KernelData, column: usize, i: usize, x: f64) {
    unsafe { *c(d, column, i) = x }
}
/// Density: rhs −= i, d += g. Point process: scaled by 100/area first.
fn accumulate(d: &KernelData, i: usize, current: f64, g: f64, point: bool, electrode: bool) {
    let n = node(d, i);
    let (mut current, mut g) = (current, g);
    unsafe {
        if point {
            let f = 1.0e2 / *d.node_area.add(n);
            current *= f;
            g *= f;
        }
        if electrode {
            *d.node_rhs.add(n) += current;
            *d.node_d.add(n) -= g;
        } else {
            *d.node_rhs.add(n) -= current;
            *d.node_d.add(n) += g;
        }
    }
}

// ---------------------------------------------------------------------------------------------- pas
pub fn pas() -> Native {
    let ir = mechanism(
        "pas",
        MechanismKind::Density,
        vec![
            col("g", VarClass::Parameter, 0.001),
            col("e", VarClass::Parameter, -70.0),
            col("i", VarClass::Assigned, 0.0),
        ],
        &[KernelKind::Current],
    );
    Native {
        ir,
        run: pas_run,
        table: Mutex::new(None),
    }
}
fn pas_run(_: &Native, kind: KernelKind, d: &mut KernelData) {
    if kind != KernelKind::Current {
        return;
    }
    for i in 0..d.count as usize {
        let (g, e) = (get(d, 0, i), get(d, 1, i));
        let vv = v(d, i);
        let i1 = g * (vv + 0.001 - e);
        let i0 = g * (vv - e);
        set(d, 2, i, i0);
        accumulate(d, i, i0, (i1 - i0) / 0.001, false, false);
    }
}

// ----------------------------------------------------------------------------------------------- hh
const GNABAR: usize = 0;
const GKBAR: usize = 1;
const GL: usize = 2;
const EL: usize = 3;
const GNA: usize = 4;
const GK: usize = 5;
const IL: usize = 6;
const M: usize = 7;
const H: usize = 8;
const N: usize = 9;
const INA: usize = 10;
const IK: usize = 11;

pub fn hh() -> Native {
    let mut ir = mechanism(
        "hh",
        MechanismKind::Density,
        vec![
            col("gnabar", VarClass::Parameter, 0.12),
            col("gkbar", VarClass::Parameter, 0.036),
            col("gl", VarClass::Parameter, 0.0003),
            col("el", VarClass::Parameter, -54.3),
            col("gna", VarClass::Assigned, 0.0),
            col("gk", VarClass::Assigned, 0.0),
            col("il", VarClass::Assigned, 0.0),
            col("m", VarClass::State, 0.0),
            col("h", VarClass::State, 0.0),
            col("n", VarClass::State, 0.0),
            col("ina", VarClass::IonCurrent, 0.0),
            col("ik", VarClass::IonCurrent, 0.0),
        ],
        &[KernelKind::Init, KernelKind::Current, KernelKind::State],
    );
    ir.globals.push(Global {
        name: "usetable".into(),
        class: VarClass::Parameter,
        value: 1.0,
        unit: None,
        array_len: 0,
    });
    ir.ions = vec![
        IonUse {
            ion: "na".into(),
            valence: 1.0,
            reads: vec![IonField::E],
            writes: vec![IonField::I],
        },
        IonUse {
            ion: "k".into(),
            valence: 1.0,
            reads: vec![IonField::E],
            writes: vec![IonField::I],
        },
    ];
    Native {
        ir,
        run: hh_run,
        table: Mutex::new(None),
    }
}

fn vtrap(x: f64, y: f64) -> f64 {
    if (x / y).abs() < 1e-6 {
        y * (1.0 - x / y / 2.0)
    } else {
        x / ((x / y).exp() - 1.0)
    }
}

/// [minf, mtau, hinf, htau, ninf, ntau]
fn hh_rates_exact(v: f64, celsius: f64) -> [f64; 6] {
    let q10 = 3f64.powf((celsius - 6.3) / 10.0);
    let a = 0.1 * vtrap(-(v + 40.0), 10.0);
    let b = 4.0 * (-(v + 65.0) / 18.0).exp();
    let sum = a + b;
    let (mtau, minf) = (1.0 / (q10 * sum), a / sum);
    let a = 0.07 * (-(v + 65.0) / 20.0).exp();
    let b = 1.0 / ((-(v + 35.0) / 10.0).exp() + 1.0);
    let sum = a + b;
    let (htau, hinf) = (1.0 / (q10 * sum), a / sum);
    let a = 0.01 * vtrap(-(v + 55.0), 10.0);
    let b = 0.125 * (-(v + 65.0) / 80.0).exp();
    let sum = a + b;
    let (ntau, ninf) = (1.0 / (q10 * sum), a / sum);
    [minf, mtau, hinf, htau, ninf, ntau]
}

fn hh_rates(me: &Native, d: &KernelData, v: f64) -> [f64; 6] {
    let usetable = unsafe { *d.globals } != 0.0;
    if !usetable {
        return hh_rates_exact(v, d.celsius);
    }
    let mut table = me.table.lock().unwrap();
    if table.as_ref().is_none_or(|(c, _)| *c != d.celsius) {
        let tab = (0..=200)
            .map(|k| hh_rates_exact(-100.0 + k as f64, d.celsius))
            .collect();
        *table = Some((d.celsius, tab));
    }
    let tab = &table.as_ref().unwrap().1;
    let xi = v + 100.0;
    if xi <= 0.0 {
        return tab[0];
    }
    if xi >= 200.0 {
        return tab[200];
    }
    let k = xi as usize;
    let th = xi - k as f64;
    std::array::from_fn(|j| tab[k][j] + th * (tab[k + 1][j] - tab[k][j]))
}

fn hh_run(me: &Native, kind: KernelKind, d: &mut KernelData) {
    for i in 0..d.count as usize {
        let vv = v(d, i);
        match kind {
            KernelKind::Init => {
                let r = hh_rates(me, d, vv);
                set(d, M, i, r[0]);
                set(d, H, i, r[2]);
                set(d, N, i, r[4]);
            }
            KernelKind::Current => {
                let ena = unsafe { *ion(d, 0, IonField::E, i) };
                let ek = unsafe { *ion(d, 1, IonField::E, i) };
                let current = |vx: f64| {
                    let (m, h, n) = (get(d, M, i), get(d, H, i), get(d, N, i));
                    let gna = get(d, GNABAR, i) * m * m * m * h;
                    let gk = get(d, GKBAR, i) * n * n * n * n;
                    let ina = gna * (vx - ena);
                    let ik = gk * (vx - ek);
                    let il = get(d, GL, i) * (vx - get(d, EL, i));
                    (gna, gk, ina, ik, il, 0.0 + ina + ik + il)
                };
                let (_, _, ina1, ik1, _, i1) = current(vv + 0.001);
                let (gna, gk, ina, ik, il, i0) = current(vv);
                set(d, GNA, i, gna);
                set(d, GK, i, gk);
                set(d, IL, i, il);
                set(d, INA, i, ina);
                set(d, IK, i, ik);
                unsafe {
                    *ion(d, 0, IonField::Didv, i) += (ina1 - ina) / 0.001;
                    *ion(d, 1, IonField::Didv, i) += (ik1 - ik) / 0.001;
                    *ion(d, 0, IonField::I, i) += ina;
                    *ion(d, 1, IonField::I, i) += ik;
                }
                accumulate(d, i, i0, (i1 - i0) / 0.001, false, false);
            }
            KernelKind::State => {
                let r = hh_rates(me, d, vv);
                for (col, (inf, tau)) in [(M, (r[0], r[1])), (H, (r[2], r[3])), (N, (r[4], r[5]))] {
                    let x = get(d, col, i);
                    set(d, col, i, x + (1.0 - (-d.dt / tau).exp()) * (inf - x));
                }
            }
            _ => {}
        }
    }
}

// ------------------------------------------------------------------------------------------- IClamp
pub fn iclamp() -> Native {
    let mut ir = mechanism(
        "IClamp",
        MechanismKind::PointProcess,
        vec![
            col("del", VarClass::Parameter, 0.0),
            col("dur", VarClass::Parameter, 0.0),
            col("amp", VarClass::Parameter, 0.0),
            col("i", VarClass::Assigned, 0.0),
        ],
        &[KernelKind::Current],
    );
    ir.electrode_current = true;
    Native {
        ir,
        run: iclamp_run,
        table: Mutex::new(None),
    }
}
fn iclamp_run(_: &Native, kind: KernelKind, d: &mut KernelData) {
    if kind != KernelKind::Current {
        return;
    }
    for i in 0..d.count as usize {
        let (del, dur, amp) = (get(d, 0, i), get(d, 1, i), get(d, 2, i));
        let cur = if d.t < del + dur && d.t >= del {
            amp
        } else {
            0.0
        };
        set(d, 3, i, cur);
        accumulate(d, i, cur, 0.0, true, true);
    }
}

// ------------------------------------------------------------------------------------------- ExpSyn
pub fn expsyn() -> Native {
    let mut ir = mechanism(
        "ExpSyn",
        MechanismKind::PointProcess,
        vec![
            col("tau", VarClass::Parameter, 0.1),
            col("e", VarClass::Parameter, 0.0),
            col("i", VarClass::Assigned, 0.0),
            col("g", VarClass::State, 0.0),
        ],
        &[
            KernelKind::Init,
            KernelKind::Current,
            KernelKind::State,
            KernelKind::NetReceive,
        ],
    );
    ir.net_receive_args = 1;
    Native {
        ir,
        run: expsyn_run,
        table: Mutex::new(None),
    }
}
fn expsyn_run(_: &Native, kind: KernelKind, d: &mut KernelData) {
    match kind {
        KernelKind::Init => (0..d.count as usize).for_each(|i| set(d, 3, i, 0.0)),
        KernelKind::Current => {
            for i in 0..d.count as usize {
                let (e, g) = (get(d, 1, i), get(d, 3, i));
                let vv = v(d, i);
                let i1 = g * (vv + 0.001 - e);
                let i0 = g * (vv - e);
                set(d, 2, i, i0);
                accumulate(d, i, i0, (i1 - i0) / 0.001, true, false);
            }
        }
        KernelKind::State => {
            for i in 0..d.count as usize {
                let (tau, g) = (get(d, 0, i), get(d, 3, i));
                set(d, 3, i, g + (1.0 - (-d.dt / tau).exp()) * (0.0 - g));
            }
        }
        KernelKind::NetReceive => {
            let i = d.instance as usize;
            let w = unsafe { *d.net_args };
            set(d, 3, i, get(d, 3, i) + w);
        }
        _ => {}
    }
}

// ------------------------------------------------------------------------------------------ NetStim
const INTERVAL: usize = 0;
const NUMBER: usize = 1;
const START: usize = 2;
const NOISE: usize = 3;
const EVENT: usize = 4;
const ON: usize = 5;
const ISPIKE: usize = 6;

pub fn netstim() -> Native {
    let mut ir = mechanism(
        "NetStim",
        MechanismKind::ArtificialCell,
        vec![
            col("interval", VarClass::Parameter, 10.0),
            col("number", VarClass::Parameter, 10.0),
            col("start", VarClass::Parameter, 50.0),
            col("noise", VarClass::Parameter, 0.0),
            col("event", VarClass::Assigned, 0.0),
            col("on", VarClass::Assigned, 0.0),
            col("ispike", VarClass::Assigned, 0.0),
        ],
        &[KernelKind::Init, KernelKind::NetReceive],
    );
    ir.net_receive_args = 1;
    Native {
        ir,
        run: netstim_run,
        table: Mutex::new(None),
    }
}
fn netstim_run(_: &Native, kind: KernelKind, d: &mut KernelData) {
    // noise = 0 only: the interval is the mean.
    let send = |d: &KernelData, i: usize, at: f64, flag: f64| {
        sinew_net_send(d.runtime, i as u64, at, flag);
    };
    let next_invl = |d: &KernelData, i: usize| {
        if get(d, NUMBER, i) > 0.0 {
            set(d, EVENT, i, get(d, INTERVAL, i));
        }
        if get(d, ISPIKE, i) >= get(d, NUMBER, i) {
            set(d, ON, i, 0.0);
        }
    };
    let init_sequence = |d: &KernelData, i: usize| {
        if get(d, NUMBER, i) > 0.0 {
            set(d, ON, i, 1.0);
            set(d, EVENT, i, 0.0);
            set(d, ISPIKE, i, 0.0);
        }
    };
    match kind {
        KernelKind::Init => {
            for i in 0..d.count as usize {
                set(d, ON, i, 0.0);
                set(d, ISPIKE, i, 0.0);
                if get(d, START, i) >= 0.0 && get(d, NUMBER, i) > 0.0 {
                    set(d, ON, i, 1.0);
                    let interval = get(d, INTERVAL, i);
                    let mut event =
                        get(d, START, i) + interval - interval * (1.0 - get(d, NOISE, i));
                    if event < 0.0 {
                        event = 0.0;
                    }
                    set(d, EVENT, i, event);
                    send(d, i, d.t + event, 3.0);
                }
            }
        }
        KernelKind::NetReceive => {
            let i = d.instance as usize;
            let w = unsafe { *d.net_args };
            if d.flag == 0.0 {
                if w > 0.0 && get(d, ON, i) == 0.0 {
                    init_sequence(d, i);
                    next_invl(d, i);
                    set(
                        d,
                        EVENT,
                        i,
                        get(d, EVENT, i) - get(d, INTERVAL, i) * (1.0 - get(d, NOISE, i)),
                    );
                    send(d, i, d.t + get(d, EVENT, i), 1.0);
                } else if w < 0.0 {
                    set(d, ON, i, 0.0);
                }
            }
            if d.flag == 3.0 && get(d, ON, i) == 1.0 {
                init_sequence(d, i);
                send(d, i, d.t, 1.0);
            }
            if d.flag == 1.0 && get(d, ON, i) == 1.0 {
                set(d, ISPIKE, i, get(d, ISPIKE, i) + 1.0);
                sinew_net_event(d.runtime, i as u64, d.t);
                next_invl(d, i);
                if get(d, ON, i) == 1.0 {
                    send(d, i, d.t + get(d, EVENT, i), 1.0);
                }
            }
        }
        _ => {}
    }
}

// ---------------------------------------------------------------------- cadecay, caleak (tests/data/sim)
pub fn cadecay() -> Native {
    let mut ir = mechanism(
        "cadecay",
        MechanismKind::Density,
        vec![
            col("tau", VarClass::Parameter, 20.0),
            col("depth", VarClass::Parameter, 0.1),
        ],
        &[KernelKind::Init, KernelKind::State],
    );
    ir.globals.push(Global {
        name: "cainf".into(),
        class: VarClass::Parameter,
        value: 5e-5,
        unit: None,
        array_len: 0,
    });
    ir.ions = vec![IonUse {
        ion: "ca".into(),
        valence: 2.0,
        reads: vec![IonField::I],
        writes: vec![IonField::Ci],
    }];
    Native {
        ir,
        run: cadecay_run,
        table: Mutex::new(None),
    }
}
fn cadecay_run(_: &Native, kind: KernelKind, d: &mut KernelData) {
    let cainf = unsafe { *d.globals };
    for i in 0..d.count as usize {
        let cai = ion(d, 0, IonField::Ci, i);
        match kind {
            KernelKind::Init => unsafe { *cai = cainf },
            KernelKind::State => unsafe {
                let (tau, depth) = (get(d, 0, i), get(d, 1, i));
                let ica = *ion(d, 0, IonField::I, i);
                // cai' = a + b·cai, integrated by cnexp.
                let a = -10000.0 * ica / (2.0 * 96485.3 * depth) + cainf / tau;
                let b = -1.0 / tau;
                *cai += (1.0 - (d.dt * b).exp()) * (-a / b - *cai);
            },
            _ => {}
        }
    }
}

pub fn caleak() -> Native {
    let mut ir = mechanism(
        "caleak",
        MechanismKind::Density,
        vec![
            col("gbar", VarClass::Parameter, 1e-4),
            col("ica", VarClass::IonCurrent, 0.0),
        ],
        &[KernelKind::Current],
    );
    ir.ions = vec![IonUse {
        ion: "ca".into(),
        valence: 2.0,
        reads: vec![IonField::E],
        writes: vec![IonField::I],
    }];
    Native {
        ir,
        run: caleak_run,
        table: Mutex::new(None),
    }
}
fn caleak_run(_: &Native, kind: KernelKind, d: &mut KernelData) {
    if kind != KernelKind::Current {
        return;
    }
    for i in 0..d.count as usize {
        let eca = unsafe { *ion(d, 0, IonField::E, i) };
        let gbar = get(d, 0, i);
        let vv = v(d, i);
        let (i1, i0) = (gbar * (vv + 0.001 - eca), gbar * (vv - eca));
        set(d, 1, i, i0);
        unsafe {
            *ion(d, 0, IonField::Didv, i) += (i1 - i0) / 0.001;
            *ion(d, 0, IonField::I, i) += i0;
        }
        accumulate(d, i, i0, (i1 - i0) / 0.001, false, false);
    }
}

/// All of the above.
pub fn library() -> Library {
    let mut lib = Library::new();
    for m in [
        pas(),
        hh(),
        iclamp(),
        expsyn(),
        netstim(),
        cadecay(),
        caleak(),
    ] {
        lib.insert(Box::new(m));
    }
    lib
}
