TITLE VClamp: two-electrode voltage clamp with three levels

COMMENT
sinew's version of NEURON's built-in VClamp. The command steps through three levels: amp[0] for
0 <= t < dur[0], amp[1] until dur[0] + dur[1], amp[2] until dur[0] + dur[1] + dur[2]; after that
the clamp is off, injects nothing and its states stay as they were.

The clamp is a circuit with three node voltages (the states): e at the input of the control
amplifier, vo at its output and vi at the output of the measuring amplifier. The command enters e
through a unit resistor as -amp; e is joined to vi by a unit resistor in parallel with a capacitor
(time constant tau1); the control amplifier has gain gain and time constant tau2; its output
drives the electrode current i = (vo - v)/rstim (nA; an electrode current: positive depolarises)
into the cell; the measuring amplifier reads v, plus the fraction fac of the voltage across rstim
(fac = 0: an ideal second electrode). As equations,

    -amp - e + vi - e + tau1 d(vi - e)/dt = 0
    vo + tau2 dvo/dt = -gain e
    vi = v + fac (vo - v)

The circuit is stiff, so it is advanced by one backward-Euler step per time step, with e0, vo0,
vi0 the values at the end of the last step; the three linear equations are solved in closed form.
The step is taken twice: in BREAKPOINT, for the v of the current evaluation (this gives the
current and its conductance for the cable equation), and again after v has advanced (SOLVE ...
METHOD after_cvode), for the new v, which also becomes the start of the next step. The current
recorded after a step is therefore the one for the new v. The command level used after the step
is the one chosen in BREAKPOINT (at the middle of the step). INITIAL sets e0 = 0 and vo0 = vi0 = v
(whatever e0, vo0, vi0 were given).

At exactly t = dur[0] + dur[1] + dur[2] the clamp is still on at amp[2] in BREAKPOINT, and the
step after v has advanced is not taken (i becomes 0, the states keep the values BREAKPOINT gave
them, and e0, vo0, vi0 take them as after every step): so observed in NEURON, where it matters for a clamp whose durations are all 0 (the
default), which at t = 0 computes its circuit and current at amp[2] and then stays off with
those states, and for a clamp ending exactly in the middle of a step. Use secondorder = 0 (the clamp is too stiff for
Crank-Nicolson).
ENDCOMMENT

UNITS {
    (mV) = (millivolt)
    (nA) = (nanoamp)
    (MOhm) = (megohm)
}

NEURON {
    POINT_PROCESS VClamp
    ELECTRODE_CURRENT i
    RANGE e0, vo0, vi0, gain, rstim, tau1, tau2, fac, i
    RANGE dur, amp
}

PARAMETER {
    dur[3] (ms)
    amp[3] (mV)
    gain = 1e5
    rstim = 1 (MOhm)
    tau1 = 0.001 (ms)
    tau2 = 0 (ms)
    e0 (mV)
    vo0 (mV)
    vi0 (mV)
    fac = 0
}

ASSIGNED {
    v (mV)
    dt (ms)
    i (nA)
    command (mV)
    on
    ending
    end2 (ms)
    end3 (ms)
}

STATE {
    e (mV)
    vo (mV)
    vi (mV)
}

INITIAL {
    end2 = dur[0] + dur[1]
    end3 = end2 + dur[2]
    e0 = 0
    vo0 = v
    vi0 = v
    e = e0
    vo = vo0
    vi = vi0
    on = 0
    ending = 0
}

BREAKPOINT {
    SOLVE advance METHOD after_cvode
    level()
}

: After v has advanced: the step for the new v; its states start the next step.
PROCEDURE advance() {
    if (on && ending == 0) {
        circuit()
    } else {
        i = 0
    }
    e0 = e
    vo0 = vo
    vi0 = vi
}

: The command level for the present time, then the circuit and current for the present v.
PROCEDURE level() {
    on = 1
    if (dur[0]) { at_time(dur[0]) }
    if (dur[1]) { at_time(end2) }
    if (dur[2]) { at_time(end3) }
    if (t < dur[0]) {
        command = amp[0]
    } else if (t < end2) {
        command = amp[1]
    } else if (t <= end3) {
        command = amp[2]
    } else {
        on = 0
    }
    ending = t >= end3
    if (on) {
        circuit()
    } else {
        i = 0
    }
}

: One backward-Euler step of the circuit from e0, vo0, vi0 for the present v, and the current.
PROCEDURE circuit() {
    LOCAL c1, c2, p, q, r
    c1 = tau1/dt
    c2 = tau2/dt
    : vo = p - q e from the amplifier; vi = r - fac q e from the measuring amplifier
    p = c2*vo0/(1 + c2)
    q = gain/(1 + c2)
    r = v*(1 - fac) + fac*p
    e = ((1 + c1)*r - command - c1*(vi0 - e0))/(2 + c1 + (1 + c1)*fac*q)
    vo = p - q*e
    vi = r - fac*q*e
    i = (vo - v)/rstim
}
