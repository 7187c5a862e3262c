"""The column model: parameters, the native nonlinear solver and its kernels, linear references."""
