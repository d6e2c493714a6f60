# NEURON driver for tests/sim_ions.rs: cadecay (writes cai) + caleak (reads eca) + hh on one compartment,
# so eca follows Nernst every step; the .mod files are tests/data/sim/. Build them with
# `nrnivmodl tests/data/sim` in the folder where this runs, then: python ca_nernst.py > ca_nernst.out
from neuron import h
h.load_file("stdrun.hoc")
s = h.Section(name="soma"); s.L = 10; s.diam = 10
s.insert("hh"); s.insert("cadecay"); s.insert("caleak")
s(0.5).caleak.gbar = 2e-4
stim = h.IClamp(s(0.5)); stim.delay = 1; stim.dur = 5; stim.amp = 0.05
tv = h.Vector().record(h._ref_t)
vv = h.Vector().record(s(0.5)._ref_v)
cv = h.Vector().record(s(0.5)._ref_cai)
ev = h.Vector().record(s(0.5)._ref_eca)
iv = h.Vector().record(s(0.5)._ref_ica)
h.celsius = 16.3
h.dt = 0.025; h.finitialize(-65); h.continuerun(20)
print("eca0=%.10f" % ev[0])
for tt in (0.0, 0.025, 1.0, 3.0, 6.0, 10.0, 20.0):
    i = int(round(tt / 0.025))
    print("t=%.3f v=%.10f cai=%.10e eca=%.10f ica=%.10e" % (tv[i], vv[i], cv[i], ev[i], iv[i]))
