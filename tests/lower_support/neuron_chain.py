"""NEURON reference for tests/lower_arrays.rs: the LOOPED diffusion chain on one segment.

Run in a folder holding chain.mod (the LOOPED text of the test) after `nrnivmodl`, with
NEURON_MODULE_OPTIONS=-nogui.
"""
from neuron import h

s = h.Section()
s.insert("chain")
s.nseg = 1
h.dt = 0.025
h.finitialize(-65)
for _ in range(200):
    h.fadvance()
seg = s(0.5)
for k in range(4):
    print(k, repr(seg.chain._ref_ca[k][0]), repr(seg.chain._ref_buf[k][0]), repr(seg.chain._ref_cab[k][0]))
