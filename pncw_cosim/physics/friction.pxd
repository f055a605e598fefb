# Cython declarations that augment friction.py (see orifice.pxd).
from libc cimport math

cpdef double sliding_friction(
    double z_dot, double F_fm1, double F_fm2, double F_f1, double F_f2, double v_c1, double v_c2
)
cpdef double friction_force(
    double z_dot, double F_applied, double F_fm1, double F_fm2, double F_f1, double F_f2,
    double v_c1, double v_c2, double v_s
)
