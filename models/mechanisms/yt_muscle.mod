TITLE Yu-Thomas (2021) muscle activation and force (Aplysia I2 muscle)

COMMENT
Activation and length-tension force of one muscle of Yu & Thomas (2021) as ported by Fietkiewicz et
al. (2023); equations restated from sinew docs/paper-mechanisms.md, 1.6.

  u  = Vd / 2                                 (neural drive; Vd = ml_halfcentre.V via POINTER)
  U  = (1.03 - 4.31 exp(-0.198 u)) H(u >= 8)
  A' = (U - (beta + (1 - beta) U) A) / tau
  a  = g (A - a0)
  F  = F0 a LT(L) H(u >= 8) H(a >= 0),   LT(L) = -5.27e-4 L^2 + 0.1054 L - 4.27

L (length units = mm; 50 at rest) is set from outside before every step. In the operating range
(L ~ 44-53) LT < 0, so F is negative (mN) while the muscle is active; the linking code turns it into
a pulling tension ctrl = -sF F (sF = 3e-3 N/mN in the closed-loop model).
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX yt_muscle
    POINTER Vd
    RANGE A, a, F, U, L, Astart
    GLOBAL tau, beta, a0, g, F0
}

UNITS {
    (mV) = (millivolt)
    (mN) = (millinewton)
}

PARAMETER {
    L = 50 (1)          : muscle length, written from outside
    tau = 2.45 (ms)
    beta = 0.703 (1)
    a0 = 0.165 (1)
    g = 2 (1)
    F0 = 150 (mN)
    Astart = 0 (1)      : initial activation
}

ASSIGNED {
    Vd (mV)
    U (1)
    a (1)
    F (mN)
}

STATE {
    A (1)
}

INITIAL {
    A = Astart
    output()
}

BREAKPOINT {
    SOLVE activation METHOD derivimplicit
    output()
}

DERIVATIVE activation {
    U = drive(Vd)
    A' = (U - (beta + (1 - beta) * U) * A) / tau
}

UNITSOFF
: Activation drive U(u), u = Vd/2; zero below u = 8.
FUNCTION drive(x (mV)) {
    LOCAL u
    u = x / 2
    if (u >= 8) {
        drive = 1.03 - 4.31 * exp(-0.198 * u)
    } else {
        drive = 0
    }
}

PROCEDURE output() {
    a = g * (A - a0)
    if (Vd / 2 >= 8 && a >= 0) {
        F = F0 * a * (-5.27e-4 * L * L + 0.1054 * L - 4.27)
    } else {
        F = 0
    }
}
UNITSON
