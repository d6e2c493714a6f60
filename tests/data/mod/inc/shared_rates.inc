: included by include_user.mod
DEFINE NRATE 3

FUNCTION alpha(v (mV)) (/ms) {
    alpha = 0.1*exp(v/10)
}
