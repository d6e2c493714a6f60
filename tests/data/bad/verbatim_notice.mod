: nocmodl 9.0.2 accepts (Notice: VERBATIM blocks are not thread safe)
: expect: ok
NEURON { SUFFIX t1 }
VERBATIM
static int counter;
ENDVERBATIM
PARAMETER { g = 1 }
