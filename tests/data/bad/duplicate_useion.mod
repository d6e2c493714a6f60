: nocmodl 9.0.2 rejects (exit 1): Error: merging of neuron models not supported
: expect: error
NEURON {
    SUFFIX t1
    USEION na READ ena
    USEION na WRITE ina
}
ASSIGNED { ena ina }
