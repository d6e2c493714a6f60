# NEURON driver for tests/sim_tree.rs: the hh axon of axon_v20.py with secondorder = 2 (Crank–Nicolson
# with the ion-current correction). Run: python axon_secondorder.py > axon_secondorder.out
from neuron import h
h.load_file("stdrun.hoc")
ax = h.Section(name="axon"); ax.L = 2000; ax.diam = 1; ax.nseg = 201; ax.Ra = 100; ax.cm = 1; ax.insert("hh")
st = h.IClamp(ax(0.0025)); st.delay = 1; st.dur = 0.5; st.amp = 0.5
h.secondorder = 2
h.dt = 0.025; h.finitialize(-65); h.continuerun(20)
for x in (0.0025, 0.25, 0.5, 0.75, 0.9975): print("x=%.4f v(t=20)=%.10f ina=%.10e" % (x, ax(x).v, ax(x).ina))
