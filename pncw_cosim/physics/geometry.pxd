# Cython declarations that augment geometry.py (see orifice.pxd).
from libc cimport math

cpdef double bore_area(double D_bore)
cpdef double rod_area(double d_rod)
cpdef double annulus_area(double D_bore, double d_rod)
cpdef double chamber_volume(double z, double V_b0, double A_b)
cpdef double end_stop_penetration(double z, double L)
