# Cython declarations that augment drive.py (see orifice.pxd): the servo's law in C doubles.
# The moves and the gains stay Python classes (frozen dataclasses with cached properties),
# compiled as such: their arithmetic on Python floats is the interpreter's.
cimport cython

from .geometry cimport annulus_area

@cython.locals(force=cython.double, M=cython.double, beta=cython.double,
               F_bal=cython.double, K_p=cython.double, K_d=cython.double,
               F_max=cython.double)
cpdef double servo_force(
    double z_ref, double v_ref, double a_ref, double z, double z_dot, gains
)
cpdef double balance_force(p)
