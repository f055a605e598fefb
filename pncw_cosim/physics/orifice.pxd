# Cython declarations that augment orifice.py where pncw_cosim.fmu.compiled compiles it
# (the .py stays the one source of the equations): C doubles, C calls, libc's sqrt.
from libc cimport math

cpdef double critical_pressure_ratio(double k)
cpdef double choked_flow_function(double k, double R)

cdef class FlowFunction:
    cdef public double R, c_r, f_choked, k, r_lam
    cdef public double _e1, _e2, _lam_slope, _sub
    cpdef double _subsonic(self, double r)
    cpdef double value(self, double r)
    cpdef double mass_flow(self, double P_1, double P_2, double CA, double T)
