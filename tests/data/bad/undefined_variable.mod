: nocmodl 9.0.2 accepts (Warning: gnbar undefined. (declared within VERBATIM?))
: (the C++ nocmodl generates does not compile: gnbar is undeclared)
: expect: error
NEURON { SUFFIX t1 RANGE gnabar }
PARAMETER { gnabar = 0.12 (S/cm2) }
ASSIGNED { g (S/cm2) }
BREAKPOINT { g = gnbar * 2 }
