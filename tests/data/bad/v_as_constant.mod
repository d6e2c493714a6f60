: nocmodl 9.0.2 accepts (exit 0), but its C++ (static double v = 3 after #define v) does not compile
: expect: error
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
PARAMETER { g = 0.001 e = -70 }
CONSTANT { v = 3 }
ASSIGNED { i }
BREAKPOINT { i = g*(v - e) }
