: nocmodl 9.0.2 rejects (exit 1): Error: f used as both variable and function
: expect: error
NEURON { SUFFIX t1 }
ASSIGNED { x }
BREAKPOINT { x = f }
FUNCTION f() { f = 1 }
