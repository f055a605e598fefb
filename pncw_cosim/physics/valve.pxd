# Cython declarations that augment valve.py (see orifice.pxd).
from libc cimport math

from .orifice cimport FlowFunction

cpdef double saturate_command(double u, double u_max)
cpdef double spool_rate(double x_v, double u, double f_v, double u_max)
cpdef double static_spool_position(double u, double u_max)
cpdef double valve_mass_flow(
    double x_v, double P_b, double P_s, double P_e, double CA_max, double T, FlowFunction flow
)
cpdef double flow_gain_b(double C_2, double k, double k_v, double R, double T, double A_b)
cpdef double spool_after(double x_v, double u, double h, double f_v, double u_max)
cpdef double spool_integral(double x_v, double u, double h, double f_v, double u_max)
cpdef double port_flow_per_opening(
    double x_v, double P_b, double P_s, double P_e, double CA_max, double T, FlowFunction flow
)
