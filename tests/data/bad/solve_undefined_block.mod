: nocmodl 9.0.2 rejects (exit 1): Error: Method cnexp can't be used with Block state
: expect: error
NEURON { SUFFIX t1 }
STATE { m }
BREAKPOINT { SOLVE state METHOD cnexp }
DERIVATIVE states { m' = -m }
