"""Runs a protocol in NEURON on a model built as scripts/neuron-export.py builds it, for
tests/neuron_export.rs: the model from --swc (NEURON's Import3d), --hoc or --python, then --insert,
then a --python setup file given with --swc/--hoc; IClamps; the voltages of --record places
every step into a CSV (t, then one column per record), like sinew's traces.csv; with --spikes-out,
the spike times of every NetCon without a target (in NEURON's NetCon order, named spikes_0, spikes_1,
… as the exporter names its [[spikes]] records) into a CSV like sinew's spikes.csv (source,t, by
time).

    export_check.py --swc cell.swc --insert "soma*:hh" --python setup.py \
        --iclamp "soma[0](0.5)" 1 20 0.5 --record v_soma="soma[0](0.5)" --v-init -65 --out n.csv
"""

import argparse
import csv
import fnmatch
import os
import re
import shutil
import subprocess
import sys
import tempfile

os.environ.setdefault("NEURON_MODULE_OPTIONS", "-nogui")
from neuron import h  # noqa: E402

h.load_file("stdrun.hoc")

p = argparse.ArgumentParser()
p.add_argument("--swc")
p.add_argument("--hoc")
p.add_argument("--python")
p.add_argument("--mod-dir")
p.add_argument("--insert", action="append", default=[])
p.add_argument("--iclamp", nargs=4, action="append", default=[], metavar=("AT", "DEL", "DUR", "AMP"))
p.add_argument("--record", action="append", default=[], metavar="NAME=SEC(X)")
p.add_argument("--v-init", type=float)
p.add_argument("--out", required=True)
p.add_argument("--spikes-out")
args = p.parse_args()


namespaces = []  # the Python files' variables, kept: a section lives as long as a reference


def run_python(path):
    env = {"__name__": "__main__", "__file__": path, "h": h}
    namespaces.append(env)
    with open(path) as f:
        exec(compile(f.read(), path, "exec"), env)


if args.mod_dir:
    build = tempfile.mkdtemp(prefix="export-check-")
    for f in os.listdir(args.mod_dir):
        if f.endswith(".mod"):
            shutil.copy(os.path.join(args.mod_dir, f), build)
    nrnivmodl = os.path.join(os.path.dirname(sys.executable), "nrnivmodl")
    subprocess.run([nrnivmodl], cwd=build, check=True, capture_output=True)
    lib = os.path.join(build, "x86_64", "libnrnmech.so")
    if not os.path.isfile(lib):
        lib = os.path.join(build, "x86_64", ".libs", "libnrnmech.so")
    h.nrn_load_dll(lib)
    shutil.rmtree(build)
if args.swc:
    h.load_file("import3d.hoc")
    reader = h.Import3d_SWC_read()
    reader.input(args.swc)
    h.Import3d_GUI(reader, False).instantiate(None)
elif args.hoc:
    h.load_file(1, args.hoc)
else:
    run_python(args.python)
for rule in args.insert:
    patterns, mechs = rule.rsplit(":", 1)
    for sec in h.allsec():
        if any(fnmatch.fnmatchcase(sec.name(), q) for q in patterns.split(",")):
            for m in mechs.split(","):
                sec.insert(m)
if args.python and (args.swc or args.hoc):
    run_python(args.python)

sections = {sec.name(): sec for sec in h.allsec()}


def segment(ref):
    m = re.fullmatch(r"(.+)\(([0-9.eE+-]+)\)", ref)
    if not m or m.group(1) not in sections:
        sys.exit(f"export_check.py: no section for {ref!r} (sections: {', '.join(sections)})")
    return sections[m.group(1)](float(m.group(2)))


keep = []
for at, delay, dur, amp in args.iclamp:
    stim = h.IClamp(segment(at))
    stim.delay, stim.dur, stim.amp = float(delay), float(dur), float(amp)
    keep.append(stim)
t = h.Vector().record(h._ref_t)
traces = []
for r in args.record:
    name, ref = r.split("=", 1)
    traces.append((name, h.Vector().record(segment(ref)._ref_v)))

spikes = []
for nc in h.List("NetCon"):
    if nc.syn() is None and (nc.pre() is not None or nc.preseg() is not None):
        vec = h.Vector()
        nc.record(vec)
        spikes.append(vec)

h.finitialize(h.v_init if args.v_init is None else args.v_init)
while h.t < h.tstop - h.dt / 2:
    h.fadvance()

with open(args.out, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["t"] + [n for n, _ in traces])
    for i in range(len(t)):
        w.writerow([repr(t[i])] + [repr(v[i]) for _, v in traces])
if args.spikes_out:
    rows = sorted((vec[i], k) for k, vec in enumerate(spikes) for i in range(len(vec)))
    with open(args.spikes_out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["source", "t"])
        for time, k in rows:
            w.writerow([f"spikes_{k}", repr(time)])
print(f"{len(t)} samples, {len(traces)} traces, {sum(len(v) for v in spikes)} spikes")
