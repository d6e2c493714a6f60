: nocmodl 9.0.2 rejects (exit 1): Error: The SOLVE statement must be before the DERIVATIVE block for states
: expect: error
NEURON { SUFFIX t1 }
STATE { m }
DERIVATIVE states { m' = -m }
BREAKPOINT { SOLVE states METHOD cnexp }
