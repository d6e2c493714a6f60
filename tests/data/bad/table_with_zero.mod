: nocmodl 9.0.2 accepts (exit 0); sinew refuses a table without intervals (check and compile agree)
: expect: error
NEURON { SUFFIX leak NONSPECIFIC_CURRENT i RANGE g, e }
PARAMETER { g = 0.001 e = -70 }
ASSIGNED { v i minf }
BREAKPOINT { rates(v) i = g*minf*(v - e) }
PROCEDURE rates(v) { TABLE minf FROM -100 TO 100 WITH 0
  minf = 1/(1+exp(-v)) }
