TITLE trunge: a gate driven by a function of t, integrated by runge (RK4)

COMMENT
Written for sinew's validation suite (runge_time): NEURON's runge evaluates the second and third
stages at t + h/2 and the fourth at t + h/2 + h/2, by moving the simulation's own t (nrn_threads->_t)
and moving it back by h at the end, which need not bring it back exactly. So every instance of a
runge mechanism may leave t an ulp or so away from where it was, for the rest of the step (the
block's last call after runge, the other mechanisms, thresholds, recording) and for every later
step. q' depends on t so that the stage times matter; tseen and drift are what the block sees of t
in its last call (after runge, at the final states): drift = 1e9 * (t - dt * nearest whole number
of dt), the rounding of t since the start, magnified so that an ulp of t shows in a recording.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (mA) = (milliamp)
    (S) = (siemens)
}

NEURON {
    SUFFIX trunge
    NONSPECIFIC_CURRENT i
    RANGE gbar, e, a, w, tseen, drift
}

PARAMETER {
    gbar = 0.0005 (S/cm2)
    e = -80 (mV)
    a = 0.05 (/ms)
    w = 0.3 (/ms)
}

STATE {
    q
}

ASSIGNED {
    v (mV)
    i (mA/cm2)
    tseen (ms)
    drift
}

BREAKPOINT {
    SOLVE gate METHOD runge
    i = gbar*q*(v - e)
}

INITIAL {
    q = 0
}

DERIVATIVE gate {
    tseen = t
    drift = 1e9*(t - dt*floor(t/dt + 0.5))
    q' = a*(1 + sin(w*t)) - a*q
}
