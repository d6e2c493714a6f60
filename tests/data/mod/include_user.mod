: Test file for the sinew parser: INCLUDE and a DEFINE from the included file.
NEURON { SUFFIX inctest RANGE r }
INCLUDE "inc/shared_rates.inc"
ASSIGNED { v (mV) r[NRATE] }
BREAKPOINT {
    FROM i = 0 TO NRATE - 1 {
        r[i] = alpha(v)*i
    }
}
