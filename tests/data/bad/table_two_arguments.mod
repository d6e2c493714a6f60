: nocmodl 9.0.2 rejects (exit 1): Error: FUNCTION or PROCEDURE containing a TABLE stmt
: expect: error
NEURON { SUFFIX t1 }
ASSIGNED { v x }
BREAKPOINT { x = f(v, 1) }
FUNCTION f(a, b) {
    TABLE FROM -100 TO 100 WITH 200
    f = a + b
}
