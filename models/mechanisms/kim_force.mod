TITLE Hill-Mashima muscle force driven by the Kim (2020) cross-bridge activation

COMMENT
Contractile element (CE) in series with a linear elastic element (SE), after Kim (2020) as used by the
neuromuscular tutorial of Fietkiewicz et al. (2023). Equations restated from sinew
docs/paper-mechanisms.md, 1.2.

POINTERs: Aptr -> KimCalcium.A (activation), xmptr -> KimCalcium.xm (muscle length, mm).
Output: F (N), the series-element tension (>= 0), computed after the state update; it is the force the
outside world reads each step (open-loop models: MuJoCo ctrl = F).
The CE velocity uses the F of the previous step (F is assigned after SOLVE), so the cnexp update of xce
is a forward-Euler step.
ENDCOMMENT

NEURON {
    THREADSAFE
    POINT_PROCESS KimForce
    POINTER Aptr, xmptr
    RANGE F, Fc, xce
    RANGE a0, b0, c0, d0, p0, g1, g2, xm_init, xce_init, Kse
}

PARAMETER {
    a0 = 2.35 (N)         : Hill constant a
    b0 = 24.35 (mm/s)     : Hill constant b
    c0 = -7.4 (N)         : eccentric constant c
    d0 = 30.3 (mm/s)      : eccentric constant d
    p0 = 23 (N)           : maximal isometric force
    g1 = -8 (mm)          : force-length optimum
    g2 = 21.4 (mm)        : force-length width
    xm_init = -8 (mm)     : reference muscle length
    xce_init = -8 (mm)    : reference CE length
    Kse = 0.4 (/mm)       : series-element stiffness (per p0)
}

ASSIGNED {
    Aptr (1)
    xmptr (mm)
    F (N)                 : series-element force
    Fc (N)                : CE force capacity p0 g(xm) A
}

STATE {
    xce (mm)
}

INITIAL {
    xce = xce_init
    F = 1e-5
    Fc = 0
}

BREAKPOINT {
    SOLVE contraction METHOD cnexp
    F = p0 * Kse * positive((xmptr - xm_init) - (xce - xce_init))
}

DERIVATIVE contraction {
    Fc = p0 * glen(xmptr) * Aptr
    xce' = velocity(F, Fc)
}

: CE velocity in mm/ms (Hill relation in mm/s, times 1e-3).
FUNCTION velocity(f (N), fc (N)) (mm/ms) {
    LOCAL G
    UNITSOFF
    if (f <= fc) {
        velocity = 1e-3 * (-b0 * (fc - f)) / (f + a0 * fc / p0)
    } else {
        G = (-d0 * (fc - f)) / (2 * fc - f + c0 * fc / p0)
        if (G > 0) {
            velocity = 1e-3 * G
        } else {
            velocity = 1e-3 * 1e5
        }
    }
    UNITSON
}

: Force-length factor of the CE.
FUNCTION glen(x (mm)) (1) {
    glen = exp(-((x - g1) / g2)^2)
}

FUNCTION positive(x (mm)) (mm) {
    if (x > 0) {
        positive = x
    } else {
        positive = 0
    }
}
