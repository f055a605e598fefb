# Cython declarations that augment trajectory.py (see orifice.pxd): the spline's cubic in C
# doubles (the trajectory and its check stay Python classes and functions, compiled as such).
cimport cython

@cython.locals(h=cython.double, a=cython.double, b=cython.double, position=cython.double,
               slope=cython.double, velocity=cython.double)
cpdef tuple _on_cubic(
    double t0, double t1, double z0, double z1, double m0, double m1, double time
)
