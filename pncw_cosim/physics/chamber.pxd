# Cython declarations that augment chamber.py (see orifice.pxd).
cpdef double pressure_rate(
    double P_b, double V_b, double A_b, double z_dot, double mdot_in, double k, double R,
    double T
)
