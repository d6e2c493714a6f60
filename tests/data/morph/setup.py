# Run after the SWC import and the --insert options (scripts/neuron-export.py --python, and
# tests/neuron/export_check.py the same way): segments and parameters of the test cell.
for sec in h.allsec():
    sec.nseg = 1 + 2 * int(sec.L / 40)
    sec.Ra = 120
    if h.ismembrane("pas", sec=sec):
        for seg in sec:
            seg.pas.g = 2e-4 + 1e-4 * seg.x  # a gradient along every dendrite
            seg.pas.e = -70
    if sec.name().startswith("axon"):
        for seg in sec:
            seg.hh.gnabar = 0.12 + 0.1 * seg.x
        sec.cm = 0.8
h.celsius = 16.3
h.dt = 0.025
h.tstop = 30
