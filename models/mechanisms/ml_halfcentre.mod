TITLE Morris-Lecar neuron of the Yu-Thomas (2021) half-centre oscillator

COMMENT
One neuron i of the half-centre CPG of Yu & Thomas (2021), as ported to NEURON by Fietkiewicz et al.
(2023) and used in the closed-loop NEURON-MuJoCo model (2025); equations restated from sinew
docs/paper-mechanisms.md, 1.4.

The neuron is an abstract unit: its "voltage" V is a STATE of this mechanism, not the membrane
potential v of the section that holds it (the section only hosts the instance).

  C dV/dt = Iapp - gCa minf(V)(V - ECa) - gK N (V - EK) - gL (V - EL)
            - gsyn sinf(Vj)(V - Esyn) - gfb fj (V - Efb)
  dN/dt   = phi (winf(V) - N) / tauw(V)

POINTERs: Vj -> ml_halfcentre.V of the other neuron j (synaptic inhibition);
          fj -> stretch_receptor.f of the contralateral muscle's receptor (sensory feedback).
phi = 0.000268 /ms gives the 2025 paper's ~3.55 s cycle with the MuJoCo leg; the 2023 tutorial and
Yu & Thomas use 0.0005.
Units (Yu & Thomas Table 2): V mV, t ms, C uF/cm2, currents uA/cm2, conductances mS/cm2.
ENDCOMMENT

NEURON {
    THREADSAFE
    SUFFIX ml_halfcentre
    POINTER Vj, fj
    RANGE V, N, Iapp, gsyn, gfb, Vstart, Nstart
    GLOBAL phi, C, gCa, gK, gL, ECa, EK, EL, E1, E2, E3, E4, Ethresh, Eslope, Esyn, Efb
}

UNITS {
    (mV) = (millivolt)
    (uA) = (microamp)
    (uF) = (microfarad)
    (mS) = (millisiemens)
}

PARAMETER {
    Iapp = 0.8 (uA/cm2)
    C = 1 (uF/cm2)
    gCa = 0.015 (mS/cm2)
    gK = 0.02 (mS/cm2)
    gL = 0.005 (mS/cm2)
    ECa = 100 (mV)
    EK = -80 (mV)
    EL = -50 (mV)
    E1 = 0 (mV)
    E2 = 15 (mV)
    E3 = 0 (mV)
    E4 = 15 (mV)
    phi = 0.000268 (/ms)
    Ethresh = 30 (mV)       : synaptic threshold (30 = release, 0 = escape)
    Eslope = 2 (mV)
    Esyn = -80 (mV)         : inhibitory synapse
    gsyn = 0.008 (mS/cm2)
    Efb = -80 (mV)          : inhibitory feedback
    gfb = 0.006 (mS/cm2)
    Vstart = 0 (mV)         : initial V
    Nstart = 0 (1)          : initial N
}

ASSIGNED {
    Vj (mV)
    fj (1)
}

STATE {
    V (mV)
    N (1)
}

INITIAL {
    V = Vstart
    N = Nstart
}

BREAKPOINT {
    SOLVE dynamics METHOD derivimplicit
}

DERIVATIVE dynamics {
    V' = (Iapp - gCa * minf(V) * (V - ECa) - gK * N * (V - EK) - gL * (V - EL)
          - gsyn * sinf(Vj) * (V - Esyn) - gfb * fj * (V - Efb)) / C
    N' = phi * (winf(V) - N) / tauw(V)
}

UNITSOFF
FUNCTION minf(x (mV)) {
    minf = 0.5 * (1 + tanh((x - E1) / E2))
}

FUNCTION winf(x (mV)) {
    winf = 0.5 * (1 + tanh((x - E3) / E4))
}

FUNCTION tauw(x (mV)) {
    tauw = 1 / cosh((x - E3) / (2 * E4))
}

FUNCTION sinf(x (mV)) {
    sinf = 0.5 * (1 + tanh((x - Ethresh) / Eslope))
}
UNITSON
