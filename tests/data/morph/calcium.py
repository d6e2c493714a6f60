# A Python model for tests/neuron_export.rs: mechanisms from a folder of .mod files (exported with
# --mod-dir models/validation/calcium_nernst), a gradient of one of their parameters, and ion values
# that differ from NEURON's defaults (cai0_ca_ion, which cadyn's sections reset cai to, and ek).
soma = h.Section(name="soma")
soma.L = soma.diam = 20
soma.insert("hh")
soma.insert("cahva")
soma.insert("cadyn")
dend = h.Section(name="dend")
dend.connect(soma(1))
dend.L = 100
dend.diam = 2
dend.nseg = 3
dend.insert("pas")
dend.insert("cahva")
dend.insert("cadyn")
for seg in dend:
    seg.cahva.gbar = 0.001 * (1 + seg.x)
soma(0.5).cadyn.depth = 0.2
soma(0.5).cadyn.taur = 30
h.cai0_ca_ion = 1e-4
soma.ek = -85
h.tstop = 60
