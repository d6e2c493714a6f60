: A constant calcium conductance (for tests/sim_ions.rs): READs eca, WRITEs ica.
NEURON {
    SUFFIX caleak
    USEION ca READ eca WRITE ica
    RANGE gbar
}
PARAMETER { gbar = 1e-4 (S/cm2) }
ASSIGNED { v (mV) eca (mV) ica (mA/cm2) }
BREAKPOINT { ica = gbar * (v - eca) }
