# Cython declarations that augment integrators.py (see orifice.pxd): the three-state Newton
# iteration on C doubles.
cimport cython

cdef class Rate:
    cpdef list rate(self, x)

cpdef bint _verdict(double size, double previous) except -1

@cython.locals(
    b0=double, b1=double, b2=double, y0=double, y1=double, y2=double,
    m00=double, m01=double, m02=double, m10=double, m11=double, m12=double,
    m20=double, m21=double, m22=double, t0=double, t1=double, t2=double,
    w0=double, w1=double, w2=double, r0=double, r1=double, r2=double,
    d0=double, d1=double, d2=double, size=double, previous=double, system=Rate,
)
cpdef list _solve_stage3(f, list base, double gh, list Y, list Minv, list tol)

@cython.locals(
    x0=double, x1=double, x2=double, s0=double, s1=double, s2=double,
    y0=double, y1=double, y2=double, b0=double, b1=double, b2=double,
    z0=double, z1=double, z2=double, c=double,
)
cpdef tuple _stages3(f, list x, double gh, list slope, list Minv, list tol)

cpdef tuple sdirk2_step(f, x, double h, scale, valid=*, Minv=*, slope=*)
cpdef tuple _stages(f, list x, double gh, list slope, list Minv, list tol)

cdef class ReusingStepper:
    cdef public object scale, valid, Minv, slope
    cdef public double h_max, h_used
    cdef public int reuse, age
    cpdef list advance(self, f, x, double h)
    cpdef tuple _substep(self, f, list x, double h)
