# Cython declarations that augment fuzzy.py (see orifice.pxd): C doubles and C loops in the
# inference; the lists, the set of breakpoints and its sort stay Python's (the same values in
# the same order), the rule table a tuple read into a C int.
cimport cython

cdef tuple LABELS, CENTRES, RULES, _RULE_INDEX
cdef double HALF_WIDTH

@cython.locals(c=cython.double)
cpdef list input_memberships(double x)

@cython.locals(out=list, mu_de=list, i=cython.Py_ssize_t, j=cython.Py_ssize_t,
               k=cython.Py_ssize_t, a=cython.double, b=cython.double)
cpdef list firing(double e, double de)

@cython.locals(points=set, k=cython.Py_ssize_t, c=cython.double, wk=cython.double,
               slack=cython.double)
cpdef list breakpoints(w)

@cython.locals(best=cython.double, c=cython.double, wk=cython.double, m=cython.double)
cpdef double aggregated(double y, fired)

@cython.locals(area=cython.double, moment=cython.double, y0=cython.double, y1=cython.double,
               m0=cython.double, m1=cython.double, h=cython.double, piece=cython.double)
cpdef double polygon_centroid(y, mu)

cdef class FuzzyInference:
    pass
