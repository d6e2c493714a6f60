: nocmodl 9.0.2 accepts (exit 0); f never returns (sinew aborted with a stack overflow)
: expect: ok
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
PARAMETER { g = 0.001 e = -70 }
ASSIGNED { v i }
BREAKPOINT { i = g*(v - e) + 0*f(1) + fact(3) }
FUNCTION f(x) { f = f(x+1) }
FUNCTION fact(n) { if (n <= 1) { fact = 1 } else { fact = n*fact(n-1) } }
