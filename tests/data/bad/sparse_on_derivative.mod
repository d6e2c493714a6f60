: nocmodl 9.0.2 rejects (exit 1): Error: Method sparse can't be used with Block states
: expect: error
NEURON { SUFFIX t1 }
STATE { m }
BREAKPOINT { SOLVE states METHOD sparse }
DERIVATIVE states { m' = -m }
