: nocmodl 9.0.2 rejects (exit 1): Error: TABLE valid only for FUNCTION or PROCEDURE
: expect: error
NEURON { SUFFIX t1 }
ASSIGNED { v x }
BREAKPOINT {
    TABLE x FROM -100 TO 100 WITH 200
    x = v
}
