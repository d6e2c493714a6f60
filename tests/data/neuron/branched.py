# NEURON driver for tests/sim_tree.rs (models/golden/branched): a branched cell exercising tree order,
# connections at x = 0, 1 and an interior point, mixed nseg, Ra, cm and diam, and hh/pas together.
# Run with NEURON 9.0.2: python branched.py > branched.out
from neuron import h
h.load_file("stdrun.hoc")
soma = h.Section(name="soma"); soma.L = 20; soma.diam = 20; soma.nseg = 1; soma.insert("hh")
d1 = h.Section(name="d1"); d1.L = 300; d1.diam = 2; d1.nseg = 5; d1.Ra = 150; d1.cm = 1.5
d1.insert("pas"); d1.g_pas = 2e-4; d1.e_pas = -65
d1.connect(soma(1), 0)
d2 = h.Section(name="d2"); d2.L = 200; d2.diam = 1.5; d2.nseg = 3; d2.Ra = 80; d2.insert("hh")
d2.connect(soma(0), 0)
d3 = h.Section(name="d3"); d3.L = 100; d3.diam = 0.8; d3.nseg = 2; d3.insert("pas")
d3.connect(d1(0.5), 0)
stim = h.IClamp(d2(0.8)); stim.delay = 2; stim.dur = 1; stim.amp = 0.3
tv = h.Vector().record(h._ref_t)
locs = [("soma", soma(0.5)), ("d1_0.9", d1(0.9)), ("d1_1", d1(1)), ("d2_0.8", d2(0.8)), ("d3_0.75", d3(0.75)), ("d2_0", d2(0))]
recs = [(n, h.Vector().record(s._ref_v)) for n, s in locs]
h.dt = 0.025; h.finitialize(-65); h.continuerun(15)
for tt in (0.025, 2.5, 3.0, 4.0, 6.0, 10.0, 15.0):
    i = int(round(tt / 0.025))
    print("t=%.3f " % tv[i] + " ".join("%s=%.10f" % (n, v[i]) for n, v in recs))
