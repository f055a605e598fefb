# Cython declarations that augment piston.py (see orifice.pxd).
cimport cython

from .friction cimport friction_force
from .geometry cimport end_stop_penetration

cdef class LoadParameters:
    cdef public double M, g, beta, L, k_stop, c_stop, F_fm1, F_fm2, F_f1, F_f2, v_c1, v_c2, v_s

cpdef double pneumatic_force(double P_b, double P_e, double A_b)
cpdef double end_stop_force(double z, double z_dot, double L, double k_stop, double c_stop)

@cython.locals(load=LoadParameters, F_applied=double, F_f=double)
cpdef tuple acceleration(
    double z, double z_dot, double F_m, double F_p, p, bint with_friction=*
)
