#!/usr/bin/env python3
"""Peer (reference) re-creation of the NEURON + MuJoCo lockstep loop of Fietkiewicz et al. (2025).

Runs one of the three models of docs/paper-models.md with NEURON 9.0.2 and MuJoCo 3.17.0 (pip), the
mechanisms of models/mechanisms/*.mod and the leg of models/rat_hindlimb/*.xml. NEURON and MuJoCo each
advance one 0.025 ms step per loop iteration, in the order of docs/paper-models.md, "One step (all models)":

    read NEURON muscle forces -> write MuJoCo ctrl -> (closed loop) read tendon lengths, write L
    -> h.fadvance() -> mujoco.mj_step()

Usage: run_peer.py MODEL [--tstop T] [--out DIR] [--time]
MODEL is openloop_hh, openloop_motoneuron or closedloop_cpg. Prints a JSON summary on stdout; --out
writes DIR/MODEL_traces.csv; --time adds the time split of the loop (MuJoCo / NEURON / Python glue).
"""

import argparse
import hashlib
import json
import os
import pathlib
import subprocess
import sys
import time

os.environ.setdefault("NEURON_MODULE_OPTIONS", "-nogui")

import numpy as np  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
MOD_DIR = ROOT / "models" / "mechanisms"
LEG_DIR = ROOT / "models" / "rat_hindlimb"
BUILD = HERE / "build"

DT = 0.025          # ms, both simulators
S_F = 3e-3          # N per mN, closed-loop force scale
KAPPA = 1000.0      # length units (mm) per m of tendon length
L_REST = 50.0       # Yu-Thomas rest length
PHI = 0.000268      # CPG slow rate (/ms)
CPG_SKIP = 640.0    # ms, transient excluded from the CPG statistics (paper Fig. 3a)

MODELS = {
    "openloop_hh": dict(xml="rat_hindlimb_openloop.xml", tstop=700.0),
    "openloop_motoneuron": dict(xml="rat_hindlimb_openloop.xml", tstop=1400.0),
    "closedloop_cpg": dict(xml="rat_hindlimb_closedloop.xml", tstop=10000.0),
}


# --------------------------------------------------------------------------------------------------
# Building the mechanisms

def compile_mechanisms():
    """Compile models/mechanisms/*.mod with nrnivmodl into bench/peer/build (only when they changed)."""
    mods = sorted(MOD_DIR.glob("*.mod"))
    digest = hashlib.sha256()
    for p in mods:
        digest.update(p.name.encode())
        digest.update(p.read_bytes())
    stamp = BUILD / "stamp"
    lib = BUILD / "x86_64" / "libnrnmech.so"
    if not (lib.exists() and stamp.exists() and stamp.read_text() == digest.hexdigest()):
        BUILD.mkdir(exist_ok=True)
        nrnivmodl = pathlib.Path(sys.executable).parent / "nrnivmodl"
        res = subprocess.run([str(nrnivmodl), str(MOD_DIR)], cwd=BUILD, capture_output=True, text=True)
        if res.returncode != 0 or not lib.exists():
            sys.stderr.write(res.stdout + res.stderr)
            raise SystemExit("nrnivmodl failed")
        stamp.write_text(digest.hexdigest())
    return lib


# --------------------------------------------------------------------------------------------------
# The NEURON side of each model

class Net:
    """NEURON objects of one model; sections n1, n2 (neurons) and extensor, flexor (muscles)."""

    def __init__(self, h, model):
        self.h = h
        self.model = model
        self.keep = []
        h.dt = DT
        h.secondorder = 0
        h.CVode().active(0)
        self.n1 = h.Section(name="n1")
        self.n2 = h.Section(name="n2")
        self.extensor = h.Section(name="extensor")
        self.flexor = h.Section(name="flexor")
        if model == "openloop_hh":
            self._neurons_hh()
            self._kim_muscles()
            self._stim(amp=10.0, dur=70.0, onsets=(50.0, 250.0))
            self.v_init = -65.0
        elif model == "openloop_motoneuron":
            self._neurons_pb()
            self._kim_muscles()
            self._stim(amp=1.0, dur=360.0, onsets=(50.0, 450.0))
            self.v_init = -71.63
        else:
            self._cpg()
            self.v_init = -65.0
        self.closed = model == "closedloop_cpg"

    # neurons -------------------------------------------------------------------------------------
    def _neurons_hh(self):
        for sec in (self.n1, self.n2):   # NEURON default geometry: L 100 um, diam 500 um, nseg 1
            sec.insert("hh")

    def _neurons_pb(self):
        d = (4000.0 / np.pi) ** 0.5      # L = diam -> area 4000 um2, C = 0.04 nF with cm = 1
        for sec in (self.n1, self.n2):
            sec.L = d
            sec.diam = d
            sec.cm = 1.0
            for mech in ("pb_naf", "pb_nap", "pb_kdr", "pb_ka", "pb_h", "pb_leak",
                         "pb_ca", "pb_sk"):
                sec.insert(mech)

    def _stim(self, amp, dur, onsets):
        for sec, onset in zip((self.n1, self.n2), onsets):
            ic = self.h.IClamp(sec(0.5))
            ic.amp, ic.dur, ic.delay = amp, dur, onset
            self.keep.append(ic)

    # Kim muscles of the open-loop models -----------------------------------------------------------
    def _kim_muscles(self):
        h = self.h
        self.force = []
        for neuron, muscle in ((self.n1, self.extensor), (self.n2, self.flexor)):
            cal = h.KimCalcium(muscle(0.5))
            frc = h.KimForce(muscle(0.5))
            h.setpointer(cal._ref_A, "Aptr", frc)
            h.setpointer(cal._ref_xm, "xmptr", frc)
            nc = h.NetCon(neuron(0.5)._ref_v, cal, sec=neuron)
            nc.threshold = -40.0
            nc.delay = 1.0
            self.keep += [cal, nc]
            self.force.append(frc)
        self.rec = {
            "t": h.Vector().record(h._ref_t),
            "v1": h.Vector().record(self.n1(0.5)._ref_v),
            "v2": h.Vector().record(self.n2(0.5)._ref_v),
            "F1": h.Vector().record(self.force[0]._ref_F),
            "F2": h.Vector().record(self.force[1]._ref_F),
        }

    # closed-loop CPG ---------------------------------------------------------------------------------
    def _cpg(self):
        h = self.h
        for sec in (self.n1, self.n2):
            sec.insert("ml_halfcentre")
        for sec in (self.extensor, self.flexor):
            sec.insert("yt_muscle")
            sec.insert("stretch_receptor")
        h.phi_ml_halfcentre = PHI
        m1, m2 = self.n1(0.5).ml_halfcentre, self.n2(0.5).ml_halfcentre
        e, f = self.extensor(0.5), self.flexor(0.5)
        # mutual inhibition
        h.setpointer(self.n2(0.5)._ref_V_ml_halfcentre, "Vj", m1)
        h.setpointer(self.n1(0.5)._ref_V_ml_halfcentre, "Vj", m2)
        # contralateral feedback: neuron 1 <- flexor receptor, neuron 2 <- extensor receptor
        h.setpointer(f._ref_f_stretch_receptor, "fj", m1)
        h.setpointer(e._ref_f_stretch_receptor, "fj", m2)
        # neural drive: n1 -> extensor (retraction), n2 -> flexor (protraction)
        h.setpointer(self.n1(0.5)._ref_V_ml_halfcentre, "Vd", e.yt_muscle)
        h.setpointer(self.n2(0.5)._ref_V_ml_halfcentre, "Vd", f.yt_muscle)
        m1.Vstart, m1.Nstart = 21.1262, 0.5174
        m2.Vstart, m2.Nstart = -29.7402, 0.4456
        e.yt_muscle.Astart = 0.5881
        f.yt_muscle.Astart = 0.0
        self.muscles = (e.yt_muscle, f.yt_muscle)
        self.receptors = (e.stretch_receptor, f.stretch_receptor)
        self.rec = {
            "t": h.Vector().record(h._ref_t),
            "v1": h.Vector().record(self.n1(0.5)._ref_V_ml_halfcentre),
            "v2": h.Vector().record(self.n2(0.5)._ref_V_ml_halfcentre),
            "F1": h.Vector().record(e._ref_F_yt_muscle),
            "F2": h.Vector().record(f._ref_F_yt_muscle),
        }

    def set_lengths(self, L1, L2):
        (y1, y2), (r1, r2) = self.muscles, self.receptors
        y1.L = L1
        r1.L = L1
        y2.L = L2
        r2.L = L2


# --------------------------------------------------------------------------------------------------
# The lockstep loop

def run(h, mujoco, net, m, d, nsteps, mode="plain"):
    """One full simulation. mode: plain | instrumented | no_mujoco | no_neuron (the last two for the
    paper's disabling method of timing). Returns (traces dict, timing dict)."""
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    l0 = d.ten_length.copy()           # theta = 0 -> rest lengths
    ctrl = d.ctrl
    ten = d.ten_length
    qpos = d.qpos
    hip = np.empty(nsteps + 1)
    hip[0] = qpos[0]
    L1r = np.empty(nsteps + 1)
    L2r = np.empty(nsteps + 1)
    L1r[0] = L2r[0] = L_REST
    if net.closed:
        net.set_lengths(L_REST + KAPPA * (ten[0] - l0[0]), L_REST + KAPPA * (ten[1] - l0[1]))
    h.finitialize(net.v_init)
    fadvance = h.fadvance
    mj_step = mujoco.mj_step
    t_mj = t_nrn = 0.0
    clock = time.perf_counter
    t_start = clock()
    if net.closed:
        y1, y2 = net.muscles
        r1, r2 = net.receptors
        k0 = L_REST - KAPPA * l0[0]
        k1 = L_REST - KAPPA * l0[1]
        for i in range(1, nsteps + 1):
            ctrl[0] = -S_F * y1.F
            ctrl[1] = -S_F * y2.F
            L1 = k0 + KAPPA * ten[0]
            L2 = k1 + KAPPA * ten[1]
            y1.L = L1
            r1.L = L1
            y2.L = L2
            r2.L = L2
            L1r[i] = L1
            L2r[i] = L2
            if mode == "plain":
                fadvance()
                mj_step(m, d)
            elif mode == "instrumented":
                a = clock()
                fadvance()
                b = clock()
                mj_step(m, d)
                c = clock()
                t_nrn += b - a
                t_mj += c - b
            elif mode == "no_mujoco":
                fadvance()
            else:
                mj_step(m, d)
            hip[i] = qpos[0]
    else:
        f1, f2 = net.force
        for i in range(1, nsteps + 1):
            ctrl[0] = f1.F
            ctrl[1] = f2.F
            if mode == "plain":
                fadvance()
                mj_step(m, d)
            elif mode == "instrumented":
                a = clock()
                fadvance()
                b = clock()
                mj_step(m, d)
                c = clock()
                t_nrn += b - a
                t_mj += c - b
            elif mode == "no_mujoco":
                fadvance()
            else:
                mj_step(m, d)
            hip[i] = qpos[0]
    wall = clock() - t_start
    tr = {k: np.array(v) for k, v in net.rec.items()}
    tr["hip"] = hip
    tr["L1"] = L1r
    tr["L2"] = L2r
    tr["t_mj"] = np.arange(nsteps + 1) * m.opt.timestep * 1000.0
    return tr, dict(wall=wall, mujoco=t_mj, neuron=t_nrn)


# --------------------------------------------------------------------------------------------------
# Analysis

def upcrossings(t, x, level=0.0):
    """Times of upward crossings of level, linearly interpolated between samples."""
    idx = np.nonzero((x[:-1] < level) & (x[1:] >= level))[0]
    return [float(t[i] + (level - x[i]) * (t[i + 1] - t[i]) / (x[i + 1] - x[i])) for i in idx]


def extremum(t, x, fn):
    i = int(fn(x))
    return dict(value=float(x[i]), t=float(t[i]))


def summarize(model, tr, tstop):
    t, tm = tr["t"], tr["t_mj"]
    s = dict(model=model, tstop=tstop, dt=DT, steps=len(tm) - 1)
    s["spikes"] = {"n1": upcrossings(t, tr["v1"]), "n2": upcrossings(t, tr["v2"])}
    if model != "closedloop_cpg":
        s["peak_force_N"] = {"extensor": extremum(t, tr["F1"], np.argmax),
                             "flexor": extremum(t, tr["F2"], np.argmax)}
        s["hip_rad"] = {"max": extremum(tm, tr["hip"], np.argmax),
                        "min": extremum(tm, tr["hip"], np.argmin)}
        return s
    del s["spikes"]
    up = [x for x in upcrossings(t, tr["v1"]) if x > CPG_SKIP]
    per = np.diff(up)
    s["cpg"] = dict(v1_upcrossings=up, count=len(up), periods=per.tolist(),
                    period=float(per.mean()) if len(per) else None,
                    cv=float(per.std() / per.mean()) if len(per) > 1 else None)
    late = t > CPG_SKIP
    latem = tm > CPG_SKIP
    p1 = extremum(t[late], -tr["F1"][late], np.argmax)
    p2 = extremum(t[late], -tr["F2"][late], np.argmax)
    s["peak_pull"] = {
        "extensor": dict(mN=p1["value"], N=p1["value"] * S_F, t=p1["t"]),
        "flexor": dict(mN=p2["value"], N=p2["value"] * S_F, t=p2["t"]),
    }
    s["hip_rad"] = {"max": extremum(tm[latem], tr["hip"][latem], np.argmax),
                    "min": extremum(tm[latem], tr["hip"][latem], np.argmin)}
    # extrema per cycle (between successive V1 up-crossings)
    cyc = []
    for a, b in zip(up[:-1], up[1:]):
        w = (tm >= a) & (tm < b)
        cyc.append(dict(start=a, max=float(tr["hip"][w].max()), min=float(tr["hip"][w].min())))
    s["hip_per_cycle"] = cyc
    s["feedback_length"] = {
        "L1": [float(tr["L1"][latem].min()), float(tr["L1"][latem].max())],
        "L2": [float(tr["L2"][latem].min()), float(tr["L2"][latem].max())],
    }
    return s


def write_csv(path, tr):
    n = min(len(tr["t"]), len(tr["hip"]))
    cols = ["t", "v1", "v2", "F1", "F2", "hip", "L1", "L2"]
    data = np.column_stack([tr[c][:n] for c in cols])
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")


# --------------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", choices=sorted(MODELS))
    ap.add_argument("--tstop", type=float, default=None, help="ms (default: the model's protocol)")
    ap.add_argument("--out", type=pathlib.Path, default=None, help="directory for the traces CSV")
    ap.add_argument("--time", action="store_true", help="also measure the MuJoCo/NEURON/glue split")
    args = ap.parse_args()

    lib = compile_mechanisms()
    from neuron import h
    import mujoco

    h.nrn_load_dll(str(lib))
    cfg = MODELS[args.model]
    tstop = args.tstop if args.tstop is not None else cfg["tstop"]
    nsteps = int(round(tstop / DT))
    m = mujoco.MjModel.from_xml_path(str(LEG_DIR / cfg["xml"]))
    d = mujoco.MjData(m)
    assert abs(m.opt.timestep * 1000.0 - DT) < 1e-12
    net = Net(h, args.model)

    tr, tim = run(h, mujoco, net, m, d, nsteps, "plain")
    s = summarize(args.model, tr, tstop)
    s["versions"] = dict(neuron=h.nrnversion(), mujoco=mujoco.__version__, numpy=np.__version__)
    timing = dict(loop_wall_s=tim["wall"])
    if args.time:
        _, ti = run(h, mujoco, net, m, d, nsteps, "instrumented")
        glue = ti["wall"] - ti["mujoco"] - ti["neuron"]
        timing["instrumented"] = dict(wall_s=ti["wall"], mujoco_s=ti["mujoco"], neuron_s=ti["neuron"],
                                      glue_s=glue)
        # the paper's method: remove one simulator's step and attribute the saved time to it
        _, tn = run(h, mujoco, net, m, d, nsteps, "no_mujoco")
        _, tj = run(h, mujoco, net, m, d, nsteps, "no_neuron")
        full = tim["wall"]
        mj = full - tn["wall"]
        nrn = full - tj["wall"]
        timing["disabling"] = dict(wall_s=full, mujoco_frac=mj / full, neuron_frac=nrn / full,
                                   glue_frac=1.0 - (mj + nrn) / full)
    s["timing"] = timing
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_csv(args.out / f"{args.model}_traces.csv", tr)
    json.dump(s, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
