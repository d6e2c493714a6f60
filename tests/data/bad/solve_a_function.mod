: nocmodl 9.0.2 rejects (exit 1): Error: Illegal or unimplemented SOLVE type: f
: expect: error
NEURON { SUFFIX t1 }
BREAKPOINT { SOLVE f }
FUNCTION f() { f = 1 }
