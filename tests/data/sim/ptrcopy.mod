: Copies whatever its POINTER is bound to (for tests/sim_model.rs).
NEURON {
    SUFFIX ptrcopy
    POINTER src
    RANGE copy
}
ASSIGNED { src copy }
BREAKPOINT { copy = 2 * src }
