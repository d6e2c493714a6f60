: nocmodl 9.0.2: "FUNCTION_TABLE declaration must have one or more arguments:k"
: expect: error
NEURON { SUFFIX ft0 }
FUNCTION_TABLE k()
BREAKPOINT {
    LOCAL a
    a = k()
}
