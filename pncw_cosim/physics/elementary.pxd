# Cython declarations for elementary.py (pure-Python mode): C functions with typed locals, so
# that compiled callers call C (the inner helpers inline). Compiled with -ffp-contract=off
# (no fused multiply-add) it gives the interpreted module's bits: Cython 3.3.2, gcc 12 -O2,
# 0 differences over 200 000 arguments of every function (with -march=native and fused
# multiply-adds allowed: 1005). The tables stay Python tuples (read into typed locals).
cimport cython

cdef double _EXP_MAX, _EXP_MIN, _EXPM1_MIN, _SPLIT_21, _SPLIT_26, _SQRT_HALF, _SQRT_TWO
cdef double _ROUND, _TWO_M64, _TURNS_MAX, _INF
cdef double LN2_HI, LN2_LO, LN2_64_HI, LN2_64_LO, INV_LN2_64, TWO_PI_HI, TWO_PI_LO
cdef tuple EXP_HI, EXP_LO, LOG_INVC, LOG_HI, LOG_LO, COS_TURNS, SIN_TURNS, _POW2

cpdef double exp(double x) except? -1.0

@cython.locals(kd=cython.double, k=cython.int, j=cython.int, r=cython.double,
               t=cython.double, p=cython.double)
cdef inline double _exp_dd(double hi, double lo) except? -1.0

cdef double _exp_outside(double hi, double lo) except? -1.0

@cython.locals(kd=cython.double, k=cython.int, j=cython.int, r=cython.double,
               t=cython.double, p=cython.double, scale=cython.double, s=cython.double,
               d=cython.double, d_err=cython.double)
cpdef double expm1(double x) except? -1.0

cpdef double log(double x) except? -1.0

@cython.locals(m=cython.double, e=cython.int, i=cython.int, invc=cython.double,
               log_c=cython.double, split=cython.double, m_hi=cython.double,
               r_hi=cython.double, r_lo=cython.double, r=cython.double,
               rounded=cython.double, r_err=cython.double, a=cython.double,
               s0=cython.double, s1=cython.double, q=cython.double, s2=cython.double,
               tail=cython.double, lo=cython.double, hi=cython.double)
cdef inline (double, double) _log_dd(double x) except *

cdef double _log_outside(double x) except? -1.0

@cython.locals(hi=cython.double, lo=cython.double)
cpdef double pow(double x, double y) except? -1.0

@cython.locals(hi=cython.double, lo=cython.double)
cpdef double pow_difference(double x, double a, double b) except? -1.0

cdef double _positive_base(double x) except? -1.0

@cython.locals(p=cython.double, split=cython.double, y_hi=cython.double,
               y_lo=cython.double, h_hi=cython.double, h_lo=cython.double, q=cython.double)
cdef inline double _exp_product(double y, double hi, double lo) except? -1.0

@cython.locals(nd=cython.double, r=cython.double, z=cython.double, split=cython.double,
               r_hi=cython.double, quadrant=cython.int, c=cython.double, hz=cython.double,
               w=cython.double, s=cython.double)
cpdef double cos_turns(double u) except? -1.0
