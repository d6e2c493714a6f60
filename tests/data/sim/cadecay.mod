: Calcium accumulation in a thin shell with decay to a resting level (for tests/sim_ions.rs): it WRITEs
: cai, so eca follows Nernst every step.
NEURON {
    SUFFIX cadecay
    USEION ca READ ica WRITE cai
    RANGE tau, depth
}
PARAMETER {
    tau = 20 (ms)
    depth = 0.1 (um)
    cainf = 5e-5 (mM)
}
ASSIGNED { ica (mA/cm2) }
STATE { cai (mM) }
INITIAL { cai = cainf }
BREAKPOINT { SOLVE states METHOD cnexp }
DERIVATIVE states {
    cai' = -10000 * ica / (2 * 96485.3 * depth) + (cainf - cai) / tau
}
