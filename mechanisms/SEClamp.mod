TITLE SEClamp: single-electrode voltage clamp with three levels

COMMENT
sinew's version of NEURON's built-in SEClamp. The command potential vc steps through three
levels: amp1 for 0 <= t < dur1, amp2 until dur1 + dur2, amp3 until dur1 + dur2 + dur3; after
that the clamp is off and injects nothing. While on, the electrode current through the series
resistance rs (MOhm) is i = (vc - v)/rs nA (an electrode current: positive depolarises).

A duration of 0 skips its at_time call (a variable-step integrator needs no break there).
setcurrent() is also SOLVEd with METHOD after_cvode: with the fixed step it then runs in the
state update, after v has advanced, so the recorded i is the current for the new v rather than
for the v at the start of the step.
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (nA) = (nanoamp)
    (MOhm) = (megohm)
}

NEURON {
    POINT_PROCESS SEClamp
    ELECTRODE_CURRENT i
    RANGE dur1, amp1, dur2, amp2, dur3, amp3, rs, vc, i
}

PARAMETER {
    rs = 1 (MOhm) <1e-9, 1e9>
    dur1 (ms)
    amp1 (mV)
    dur2 (ms) <0, 1e9>
    amp2 (mV)
    dur3 (ms) <0, 1e9>
    amp3 (mV)
}

ASSIGNED {
    v (mV)
    i (nA)
    vc (mV)
    end2 (ms)
    end3 (ms)
    on
}

INITIAL {
    end2 = dur1 + dur2
    end3 = end2 + dur3
    on = 0
}

BREAKPOINT {
    SOLVE setcurrent METHOD after_cvode
    command()
}

: The electrode current for the present command level and membrane potential.
PROCEDURE setcurrent() {
    if (on) {
        i = (vc - v)/rs
    } else {
        i = 0
    }
}

: Choose the command level for the present time, then the current.
PROCEDURE command() {
    on = 1
    if (dur1) { at_time(dur1) }
    if (dur2) { at_time(end2) }
    if (dur3) { at_time(end3) }
    if (t < dur1) {
        vc = amp1
    } else if (t < end2) {
        vc = amp2
    } else if (t < end3) {
        vc = amp3
    } else {
        vc = 0
        on = 0
    }
    setcurrent()
}
