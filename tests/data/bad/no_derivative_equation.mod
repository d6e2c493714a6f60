: nocmodl 9.0.2 rejects (exit 1): Error: No derivative equations in DERIVATIVE block (after WARNING: m (a STATE) is assigned a value in a DERIVATIVE block)
: expect: error
NEURON { SUFFIX t1 }
STATE { m }
BREAKPOINT { SOLVE states METHOD cnexp }
DERIVATIVE states { m = -m }
