: nocmodl 9.0.2 rejects (exit 1): Error: hmust be declared as a state variable
: expect: error
NEURON { SUFFIX t1 }
STATE { m }
ASSIGNED { h }
BREAKPOINT { SOLVE states METHOD cnexp }
DERIVATIVE states { m' = -m
    h' = 1 }
