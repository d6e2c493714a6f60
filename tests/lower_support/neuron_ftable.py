"""NEURON reference for tests/lower_constructs.rs (FUNCTION_TABLE, one argument).

Run in a folder holding ft.mod:
    NEURON { SUFFIX ft }  FUNCTION_TABLE tab1(x)  FUNCTION get1(x) { get1 = tab1(x) }
after `nrnivmodl`, with NEURON_MODULE_OPTIONS=-nogui.
"""
from neuron import h

s = h.Section()
s.insert("ft")
xs = h.Vector([-10, 0, 5, 20])
ys = h.Vector([1.0, 3.0, -2.0, 7.5])
h.table_tab1_ft(ys, xs)
for x in [-50, -10, -3.3, 0, 1.7, 5, 12.25, 20, 99]:
    print(repr(x), repr(h.get1_ft(x)))
