: nocmodl 9.0.2 accepts (Warning: vtrap undefined. (declared within VERBATIM?))
: expect: ok
NEURON { SUFFIX t1 }
ASSIGNED { x v }
BREAKPOINT { x = vtrap(v, 1) }
