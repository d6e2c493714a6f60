TITLE rdou: an Ornstein-Uhlenbeck-like gate with one draw per time step, solved by derivimplicit

COMMENT
Written for sinew's validation suite. The usual way to put noise into a DERIVATIVE block that
derivimplicit solves: the block draws only on its first run of a time step (t changes between
steps, not between the runs of one step), so Newton's method sees the same noise on every run.
The cubic term makes the equation nonlinear. k and w check random_uniform(r, a, b) with an `a`
that has an effect (bump() counts its calls): NEURON evaluates every argument once.
ENDCOMMENT

NEURON {
    SUFFIX rdou
    RANGE tau, sig, noise, tdrawn, k, w, w2
    RANDOM r
}

PARAMETER {
    tau = 2 (ms)
    sig = 0.5 (/ms)
}

ASSIGNED {
    noise (/ms)
    tdrawn (ms)
    k
    w
    w2
}

STATE {
    z
}

INITIAL {
    z = 0
    tdrawn = -1
    noise = 0
    k = 0
    w = random_uniform(r, bump(), 10)
    w2 = random_uniform(r, random_uniform(r), 2)
}

BREAKPOINT {
    SOLVE st METHOD derivimplicit
}

DERIVATIVE st {
    if (t != tdrawn) {
        noise = random_normal(r, 0, sig)
        tdrawn = t
        w = random_uniform(r, bump(), k + 10)
        w2 = random_uniform(r, random_uniform(r), 2)
    }
    z' = -z/tau + noise - 0.05*z*z*z
}

FUNCTION bump() {
    k = k + 1
    bump = k
}
