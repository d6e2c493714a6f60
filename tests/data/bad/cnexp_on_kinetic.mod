: nocmodl 9.0.2 rejects (exit 1): Error: Method derivimplicit can't be used with Block scheme
: expect: error
NEURON { SUFFIX t1 }
STATE { c o }
BREAKPOINT { SOLVE scheme METHOD cnexp }
KINETIC scheme { ~ c <-> o (1, 2) }
