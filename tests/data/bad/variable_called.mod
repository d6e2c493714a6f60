: nocmodl 9.0.2 rejects (exit 1): Error: y used as both variable and function
: expect: error
NEURON { SUFFIX t1 }
ASSIGNED { x y }
BREAKPOINT { x = y(1) }
