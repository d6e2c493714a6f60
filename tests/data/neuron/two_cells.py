# NEURON driver for tests/sim_events.rs (models/golden/two_cells): cell a (hh, IClamp) drives an ExpSyn on
# cell b (hh) through a NetCon from a's voltage (threshold 0 mV, delay 2 ms, weight 0.02 µS); NetCon.record
# gives the spike times NEURON's threshold detector reports. Run: python two_cells.py > two_cells.out
from neuron import h
h.load_file("stdrun.hoc")
a = h.Section(name="a"); a.L = 10; a.diam = 10; a.insert("hh")
b = h.Section(name="b"); b.L = 10; b.diam = 10; b.insert("hh")
stim = h.IClamp(a(0.5)); stim.delay = 1; stim.dur = 20; stim.amp = 0.1
syn = h.ExpSyn(b(0.5)); syn.tau = 3; syn.e = 0
nc = h.NetCon(a(0.5)._ref_v, syn, sec=a); nc.threshold = 0; nc.delay = 2; nc.weight[0] = 0.02
ta = h.Vector(); nc.record(ta)
nb = h.NetCon(b(0.5)._ref_v, None, sec=b); nb.threshold = 0
tb = h.Vector(); nb.record(tb)
tv = h.Vector().record(h._ref_t); va = h.Vector().record(a(0.5)._ref_v); vb = h.Vector().record(b(0.5)._ref_v)
gv = h.Vector().record(syn._ref_g)
h.dt = 0.025; h.finitialize(-65); h.continuerun(25)
print("a spikes: " + " ".join("%.10f" % x for x in ta))
print("b spikes: " + " ".join("%.10f" % x for x in tb))
for tt in (2.0, 4.0, 4.025, 5.0, 8.0, 15.0, 25.0):
    i = int(round(tt / 0.025))
    print("t=%.3f va=%.10f vb=%.10f g=%.10e" % (tv[i], va[i], vb[i], gv[i]))
