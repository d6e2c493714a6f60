: nocmodl 9.0.2 rejects (exit 1): Error: cao used in USEION statement can not be re-declared in a CONSTANT block
: expect: error
: Seen in dbbs-catalogue's Arbor variants (mods/arbor/cdp5__*.mod): NEURON supplies cao per instance.
NEURON { SUFFIX ionconst USEION ca READ cai, cao WRITE ica }
CONSTANT { cao = 2 (mM) }
ASSIGNED { ica (mA/cm2) cai (mM) v (mV) }
BREAKPOINT { ica = 0.001*(v - cao) }
