TITLE lagsig: LAG of a signal computed after each step

COMMENT
Written for sinew's validation suite. BREAKPOINT has no current, so NEURON runs it once per step
with the new t (nrn_state); the lag (0.37 ms) is not a multiple of dt, so the lagged value is
interpolated between recorded points.
ENDCOMMENT

NEURON {
    SUFFIX lagsig
    RANGE tau, x, xd
}

PARAMETER {
    tau = 0.37 (ms)
}

ASSIGNED {
    v (mV)
    x
    xd
}

BREAKPOINT {
    x = v + 10 * sin(t)
    LAG x BY tau
    xd = lag_x_tau
}
