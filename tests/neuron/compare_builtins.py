"""Compare sinew's standard mechanisms (mechanisms/*.mod) with NEURON's built-ins, in NEURON.

Each of our .mod files is copied to a temporary folder under a new name (SUFFIX hh -> hh_sinew,
POINT_PROCESS IClamp -> IClamp_sinew, ...), compiled there with nrnivmodl and loaded next to
NEURON's own mechanisms. Every scenario below builds the same model twice in one simulation, once
with NEURON's built-in and once with ours, and the recorded traces must agree to TOLERANCE.
A scenario with `relative` in its settings compares each trace's differences to the trace's
largest magnitude (at least 1) instead, and to its own `tolerance`: VClamp's amplifier multiplies
the round-off of its linear solve by its gain (1e5), the finite-difference conductance of a
current of 1e5 nA (the first step, a change of level) loses digits in both NEURON's version and
ours, and so the clamp's voltages differ by up to ~1e-7 of their size although v agrees to 1e-11.

Run from the repository root:
    NEURON_MODULE_OPTIONS=-nogui .venv/bin/python tests/neuron/compare_builtins.py
Exit status 0 when every trace agrees, 1 otherwise.
"""

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("NEURON_MODULE_OPTIONS", "-nogui")

REPO = Path(__file__).resolve().parents[2]
MECHANISMS = REPO / "mechanisms"
TOLERANCE = 1e-10
RENAMED_SUFFIX = "_sinew"
NAME_DECLARATION = re.compile(r"^(\s*)(SUFFIX|POINT_PROCESS|ARTIFICIAL_CELL)(\s+)(\w+)", re.MULTILINE)


def nrnivmodl_path():
    """nrnivmodl next to the running Python (the venv's), else whatever is on PATH."""
    here = Path(sys.executable).parent / "nrnivmodl"
    return str(here) if here.exists() else "nrnivmodl"


def build_renamed(folder):
    """Copy mechanisms/*.mod into `folder` with `_sinew` appended to each mechanism name; compile."""
    for mod in sorted(MECHANISMS.glob("*.mod")):
        text = mod.read_text()
        renamed, count = NAME_DECLARATION.subn(
            lambda m: f"{m.group(1)}{m.group(2)}{m.group(3)}{m.group(4)}{RENAMED_SUFFIX}", text, count=1
        )
        if count != 1:
            raise SystemExit(f"{mod}: no SUFFIX/POINT_PROCESS/ARTIFICIAL_CELL declaration found")
        (folder / f"{mod.stem}{RENAMED_SUFFIX}.mod").write_text(renamed)
    result = subprocess.run([nrnivmodl_path()], cwd=folder, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"nrnivmodl failed in {folder}:\n{result.stdout}\n{result.stderr}")
    return folder / "x86_64" / "libnrnmech.so"


class Side:
    """Names for one side of the comparison: NEURON's built-in or ours."""

    def __init__(self, suffix):
        self.suffix = suffix

    def name(self, builtin):
        return builtin + self.suffix


def soma(h, tag, L=10.0, diam=10.0):
    sec = h.Section(name=f"soma_{tag}")
    sec.L = L
    sec.diam = diam
    return sec


def record(h, ref, owner=None):
    """Record `ref` every step; an artificial cell's variable needs its cell as `owner`."""
    vec = h.Vector()
    if owner is None:
        vec.record(ref)
    else:
        vec.record(owner, ref)
    return vec


# Each scenario builds one side of a model and returns {label: Vector}; run() sets the run-wide
# parameters (dt, celsius, tstop, usetable, secondorder) for both sides.


def hh_iclamp(h, side, tag):
    sec = soma(h, tag)
    hh = side.name("hh")
    sec.insert(hh)
    stim = getattr(h, side.name("IClamp"))(sec(0.5))
    stim.delay = 1
    stim.dur = 100
    stim.amp = 0.1
    mech = getattr(sec(0.5), hh)
    refs = {"v": sec(0.5)._ref_v, "ina": sec(0.5)._ref_ina, "ik": sec(0.5)._ref_ik, "i": stim._ref_i}
    for gate in ("m", "h", "n"):
        refs[gate] = getattr(mech, f"_ref_{gate}")
    refs["il"] = getattr(mech, "_ref_il")
    return {k: record(h, r) for k, r in refs.items()}, [sec, stim]


def hh_axon(h, side, tag):
    sec = h.Section(name=f"axon_{tag}")
    sec.L = 2000
    sec.diam = 1
    sec.nseg = 51
    sec.Ra = 100
    sec.insert(side.name("hh"))
    stim = getattr(h, side.name("IClamp"))(sec(0.01))
    stim.delay = 1
    stim.dur = 0.5
    stim.amp = 0.5
    recs = {f"v({x})": record(h, sec(x)._ref_v) for x in (0.01, 0.5, 0.99)}
    return recs, [sec, stim]


def hh_vtrap_points(h, side, tag):
    """Hold v at -40 and -55 mV exactly (the 0/0 points of the m and n rates) with ideal clamps."""
    secs, recs = [], {}
    for vhold in (-40.0, -55.0, -40.0 + 1e-9):
        sec = soma(h, f"{tag}_{len(secs)}")
        hh = side.name("hh")
        sec.insert(hh)
        mech = getattr(sec(0.5), hh)
        recs[f"m@{vhold}"] = record(h, mech._ref_m)
        recs[f"n@{vhold}"] = record(h, mech._ref_n)
        sec.v = vhold
        secs.append((sec, vhold))
    return recs, [s for s, _ in secs] + [("init", secs)]


def pas_seclamp(h, side, tag):
    sec = soma(h, tag)
    sec.insert(side.name("pas"))
    clamp = getattr(h, side.name("SEClamp"))(sec(0.5))
    clamp.dur1, clamp.amp1 = 2, -50
    clamp.dur2, clamp.amp2 = 3, 10
    clamp.dur3, clamp.amp3 = 4, -80
    clamp.rs = 5
    recs = {"v": record(h, sec(0.5)._ref_v), "i": record(h, clamp._ref_i), "vc": record(h, clamp._ref_vc)}
    return recs, [sec, clamp]


def synapses(h, side, tag):
    sec = soma(h, tag)
    sec.insert(side.name("pas"))
    sec(0.5).__getattribute__(side.name("pas")).g = 1e-4
    stim = getattr(h, side.name("NetStim"))()
    stim.start, stim.interval, stim.number, stim.noise = 5, 7, 4, 0
    exp1 = getattr(h, side.name("ExpSyn"))(sec(0.5))
    exp1.tau = 2
    exp2 = getattr(h, side.name("Exp2Syn"))(sec(0.5))
    exp2.tau1, exp2.tau2, exp2.e = 0.5, 4, -80
    alpha = getattr(h, side.name("AlphaSynapse"))(sec(0.5))
    alpha.onset, alpha.tau, alpha.gmax = 3, 1.5, 0.002
    nc1 = h.NetCon(stim, exp1)
    nc1.weight[0], nc1.delay = 0.001, 1
    nc2 = h.NetCon(stim, exp2)
    nc2.weight[0], nc2.delay = 0.0005, 2.5
    spikes = h.Vector()
    nc_rec = h.NetCon(stim, None)
    nc_rec.record(spikes)
    recs = {
        "v": record(h, sec(0.5)._ref_v),
        "ExpSyn.g": record(h, exp1._ref_g),
        "Exp2Syn.g": record(h, exp2._ref_g),
        "Exp2Syn.i": record(h, exp2._ref_i),
        "AlphaSynapse.i": record(h, alpha._ref_i),
        "NetStim spikes": spikes,
    }
    return recs, [sec, stim, exp1, exp2, alpha, nc1, nc2, nc_rec]


def intfire(h, side, tag):
    stim = getattr(h, side.name("NetStim"))()
    stim.start, stim.interval, stim.number = 1, 2, 20
    cell = getattr(h, side.name("IntFire1"))()
    cell.tau, cell.refrac = 5, 3
    nc = h.NetCon(stim, cell)
    nc.weight[0], nc.delay = 0.45, 0.5
    # a second NetStim, switched on and then off by events from the first one
    gated = getattr(h, side.name("NetStim"))()
    gated.start, gated.interval, gated.number = -1, 1.3, 100
    on = h.NetCon(stim, gated)
    on.weight[0], on.delay = 1, 3
    spikes, gated_spikes = h.Vector(), h.Vector()
    out = h.NetCon(cell, None)
    out.record(spikes)
    out2 = h.NetCon(gated, None)
    out2.record(gated_spikes)
    off = h.NetCon(cell, gated)
    off.weight[0], off.delay = -1, 0.1
    # NEURON records only while some section exists: give it one (the cells don't use it)
    dummy = soma(h, tag)
    recs = {"m": record(h, cell._ref_m), "IntFire1 spikes": spikes, "gated NetStim spikes": gated_spikes}
    return recs, [stim, cell, nc, gated, on, out, out2, off, dummy]


def intfire2(h, side, tag):
    """IntFire2 below threshold bias with excitation, above it with inhibition, without bias, and
    with taus < taum (which INITIAL makes taum + 0.1)."""
    stim = getattr(h, side.name("NetStim"))()
    stim.start, stim.interval, stim.number = 2, 5, 12
    fast = getattr(h, side.name("NetStim"))()
    fast.start, fast.interval, fast.number = 20, 0.7, 15
    cells, keep, recs = [], [stim, fast], {}
    for k, (taum, taus, ib, w, wfast) in enumerate(
        [(10, 20, 0.8, 0.3, 0.0), (4, 30, 1.5, -0.15, -0.05), (5, 12, 0.0, 0.9, 0.35), (10, 5, 0.5, 0.4, 0.1)]
    ):
        cell = getattr(h, side.name("IntFire2"))()
        cell.taum, cell.taus, cell.ib = taum, taus, ib
        nc = h.NetCon(stim, cell)
        nc.weight[0], nc.delay = w, 1
        nc2 = h.NetCon(fast, cell)
        nc2.weight[0], nc2.delay = wfast, 0.3
        spikes = h.Vector()
        out = h.NetCon(cell, None)
        out.record(spikes)
        recs[f"m{k}"] = record(h, cell._ref_m)
        recs[f"i{k}"] = record(h, cell._ref_i)
        recs[f"taus{k}"] = record(h, cell._ref_taus)
        recs[f"spikes{k}"] = spikes
        keep += [cell, nc, nc2, out]
    keep.append(soma(h, tag))
    return recs, keep


def apcount(h, side, tag):
    """APCount at three thresholds on a spiking hh soma (one of them below v_init)."""
    sec = soma(h, tag)
    sec.insert(side.name("hh"))
    stim = getattr(h, side.name("IClamp"))(sec(0.5))
    stim.delay, stim.dur, stim.amp = 1, 20, 0.1
    recs, keep = {}, [sec, stim]
    for k, thresh in enumerate((-20.0, 0.0, -70.0)):
        apc = getattr(h, side.name("APCount"))(sec(0.5))
        apc.thresh = thresh
        apc.time = 3  # INITIAL leaves it until the first crossing
        for var in ("n", "time", "firing"):
            recs[f"{var}@{thresh}"] = record(h, getattr(apc, f"_ref_{var}"))
        keep.append(apc)
    return recs, keep


def vclamp(h, side, tag):
    """VClamp's three levels on an hh soma: the default ideal clamp, and a slow amplifier (tau2,
    smaller gain) reading v through part of the electrode (fac); a level ends mid-step. A third
    clamp keeps the default durations (all 0): NEURON solves its circuit at t = 0 (at amp[2])
    and then leaves it off with those states."""
    recs, keep = {}, []
    clamps = [
        ((2.01, 3, 4), {}),
        ((2.01, 3, 4), dict(gain=200, tau1=0.01, tau2=0.05, rstim=2, fac=0.2)),
        ((0, 0, 0), {}),
    ]
    for k, (durations, settings) in enumerate(clamps):
        sec = soma(h, f"{tag}_{k}")
        sec.insert(side.name("hh"))
        clamp = getattr(h, side.name("VClamp"))(sec(0.5))
        for level, (dur, amp) in enumerate(zip(durations, (-70, -10, -80))):
            clamp.dur[level], clamp.amp[level] = dur, amp
        for name, value in settings.items():
            setattr(clamp, name, value)
        clamp.e0, clamp.vo0, clamp.vi0 = 1, 2, 3  # INITIAL replaces them
        recs[f"v{k}"] = record(h, sec(0.5)._ref_v)
        for var in ("i", "e", "vo", "vi", "e0", "vo0", "vi0"):
            recs[f"{var}{k}"] = record(h, getattr(clamp, f"_ref_{var}"))
        keep += [sec, clamp]
    return recs, keep


def intfire4(h, side, tag):
    """IntFire4 cells driven by excitatory and inhibitory NetStims (a few firing, one held below
    threshold by inhibition), with time constants NEURON keeps apart (taui1 = taui2, taum = taui1)."""
    exc = getattr(h, side.name("NetStim"))()
    exc.start, exc.interval, exc.number = 1, 3.7, 25
    inh = getattr(h, side.name("NetStim"))()
    inh.start, inh.interval, inh.number = 2.5, 5.3, 15
    keep, recs = [exc, inh], {}
    cells = [
        (dict(), 0.9, -0.3),
        (dict(taue=3, taui1=6, taui2=15, taum=30), 1.4, -1.2),
        (dict(taue=2, taui1=8, taui2=8, taum=25), 0.6, -0.2),
        (dict(taue=4, taui1=12, taui2=30, taum=12), 1.1, -0.5),
        (dict(taue=5, taui1=25, taui2=10, taum=40), 0.5, -2.0),
    ]
    for k, (taus, wexc, winh) in enumerate(cells):
        cell = getattr(h, side.name("IntFire4"))()
        for name, value in taus.items():
            setattr(cell, name, value)
        ncs = []
        for src, w, delay in ((exc, wexc, 0.5), (inh, winh, 1.5)):
            nc = h.NetCon(src, cell)
            nc.weight[0], nc.delay = w, delay
            ncs.append(nc)
        spikes = h.Vector()
        out = h.NetCon(cell, None)
        out.record(spikes)
        for var in ("e", "i1", "i2", "m", "nself", "nexcite", "ninhibit", "ae", "ai1", "ai2",
                    "taue", "taui1", "taui2", "taum"):
            recs[f"{var}{k}"] = record(h, getattr(cell, f"_ref_{var}"))
        recs[f"spikes{k}"] = spikes
        keep += [cell, out] + ncs
    keep.append(soma(h, tag))
    return recs, keep


SCENARIOS = [
    ("hh + IClamp, usetable 1", hh_iclamp, dict(tstop=30)),
    ("hh + IClamp, usetable 0", hh_iclamp, dict(tstop=30, usetable=0)),
    ("hh + IClamp, celsius 18.5", hh_iclamp, dict(tstop=30, celsius=18.5)),
    ("hh + IClamp, secondorder 2", hh_iclamp, dict(tstop=30, secondorder=2)),
    ("hh axon nseg 51", hh_axon, dict(tstop=10)),
    ("hh vtrap singular points, usetable 0", hh_vtrap_points, dict(tstop=0.5, usetable=0)),
    ("pas + SEClamp", pas_seclamp, dict(tstop=12)),
    ("hh + VClamp (ideal, slow with fac, durations 0)", vclamp, dict(tstop=12, relative=True, tolerance=1e-6)),
    ("NetStim -> ExpSyn, Exp2Syn; AlphaSynapse", synapses, dict(tstop=40)),
    ("NetStim -> IntFire1, NetStim on/off", intfire, dict(tstop=60)),
    ("NetStim -> IntFire2 (three biases, taus < taum)", intfire2, dict(tstop=80)),
    ("hh + IClamp -> APCount", apcount, dict(tstop=40)),
    ("NetStims -> IntFire4 (five sets of time constants)", intfire4, dict(tstop=100)),
]


def run(h, build, settings):
    builtin_recs, keep_a = build(h, Side(""), "builtin")
    ours_recs, keep_b = build(h, Side(RENAMED_SUFFIX), "sinew")
    h.dt = settings.get("dt", 0.025)
    h.celsius = settings.get("celsius", 6.3)
    h.secondorder = settings.get("secondorder", 0)
    usetable = settings.get("usetable", 1)
    h.usetable_hh = usetable
    setattr(h, f"usetable_hh{RENAMED_SUFFIX}", usetable)
    h.finitialize(-65)
    # scenarios that need a non-uniform initial potential set it and re-initialise the states
    inits = [item for item in keep_a + keep_b if isinstance(item, tuple) and item[0] == "init"]
    if inits:
        for _, pairs in inits:
            for sec, vhold in pairs:
                sec.v = vhold
        h.finitialize()
    h.continuerun(settings["tstop"])
    worst = 0.0
    rows = []
    for label, ref_vec in builtin_recs.items():
        a = list(ref_vec)
        b = list(ours_recs[label])
        if len(a) != len(b):
            rows.append((label, float("inf"), f"length {len(a)} vs {len(b)}"))
            worst = float("inf")
            continue
        diff = max((abs(x - y) for x, y in zip(a, b)), default=0.0)
        if settings.get("relative"):
            diff /= max([1.0] + [abs(x) for x in a])
        worst = max(worst, diff)
        rows.append((label, diff, f"{len(a)} samples" + (", relative" if settings.get("relative") else "")))
    # drop everything so the next scenario starts from an empty model
    if os.environ.get("SINEW_SHOW_SPIKES"):
        for label, vec in builtin_recs.items():
            if "spikes" in label:
                print(label, [round(x, 4) for x in vec])
    del keep_a, keep_b, builtin_recs, ours_recs
    h("forall delete_section()")
    return worst, rows


def noisy_netstim_statistics(h):
    """Statistics of our NetStim with noise: the mean interval must be `interval`, the smallest at
    least (1 - noise)*interval. (Its draws are NEURON's Random123 numbers since 2026-12-14;
    models/validation/random123 compares them draw for draw through the harness.)"""
    stim = getattr(h, f"NetStim{RENAMED_SUFFIX}")()
    stim.start, stim.interval, stim.number, stim.noise = 0, 5, 4000, 0.6
    dummy = h.Section(name="clock")
    times = h.Vector()
    nc = h.NetCon(stim, None)
    nc.record(times)
    h.dt = 0.025
    h.finitialize(-65)
    h.continuerun(4000 * 5 * 1.5)
    t = list(times)
    intervals = [b - a for a, b in zip(t, t[1:])]
    mean = sum(intervals) / len(intervals)
    ok = len(t) == 4000 and abs(mean - 5) < 0.2 and min(intervals) >= 0.4 * 5 - 1e-9
    print(
        f"{'ok' if ok else 'FAIL':4} NetStim noise 0.6 (statistics): {len(t)} events, mean interval"
        f" {mean:.4f} (expected 5), smallest {min(intervals):.4f} (at least 2)"
    )
    del stim, dummy, nc
    h("forall delete_section()")
    return ok


def main():
    from neuron import h

    h.load_file("stdrun.hoc")
    with tempfile.TemporaryDirectory(prefix="sinew-builtins-") as tmp:
        library = build_renamed(Path(tmp))
        if not h.nrn_load_dll(str(library)):
            raise SystemExit(f"could not load {library}")
        failed = False
        for title, build, settings in SCENARIOS:
            worst, rows = run(h, build, settings)
            limit = settings.get("tolerance", TOLERANCE)
            status = "ok" if worst <= limit else "FAIL"
            failed |= worst > limit
            print(f"{status:4} {title}: max |diff| = {worst:.3e}")
            for label, diff, note in rows:
                print(f"       {label:24} {diff:.3e}  ({note})")
        failed |= not noisy_netstim_statistics(h)
        shutil.rmtree(Path(tmp) / "x86_64", ignore_errors=True)
    print("all traces agree" if not failed else "some traces differ by more than their tolerance")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
