: A FUNCTION whose VERBATIM block returns before it calls itself: no unconditional-recursion warning.
NEURON { SUFFIX countdown }
FUNCTION f(x) {
VERBATIM
    if (_lx <= 0) return 0;
ENDVERBATIM
    f = f(x - 1)
}
