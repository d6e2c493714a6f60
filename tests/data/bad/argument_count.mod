: nocmodl 9.0.2 accepts
: (the C++ nocmodl generates does not compile: too many arguments to f)
: expect: error
NEURON { SUFFIX t1 }
ASSIGNED { x }
BREAKPOINT { x = f(1, 2) }
FUNCTION f(a) { f = a }
