# Cython declarations that augment controller.py (see orifice.pxd): the controller an extension
# type with C attributes, the nominal law in C doubles. quantise keeps Python's round() (half
# to even, an exception on inf or nan), math.fsum and the dictionaries stay Python's.
cimport cython

from .fuzzy cimport FuzzyInference
from .orifice cimport FlowFunction

cpdef double quantise(double x, double q) except? -1.0

cdef class PressureController:
    cdef public object p, law, velocity, noise_seed, state, weights
    cdef public int delay, n_vel
    cdef public double T_s, b_hat, P_d_counts
    cdef public FlowFunction flow
    cdef public FuzzyInference fuzzy

    @cython.locals(P_U=cython.double, P_D=cython.double, denominator=cython.double)
    cpdef double nominal_command(self, double P_b, double z_dot) except? -1.0
