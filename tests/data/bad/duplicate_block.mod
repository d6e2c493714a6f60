: nocmodl 9.0.2 rejects (exit 1): Error: DERIVATIVE merging not implemented
: expect: error
NEURON { SUFFIX t1 }
STATE { m }
BREAKPOINT { SOLVE states METHOD cnexp }
DERIVATIVE states { m' = -m }
DERIVATIVE states { m' = -2*m }
