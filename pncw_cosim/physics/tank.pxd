# Cython declarations that augment tank.py (see orifice.pxd).
from .orifice cimport FlowFunction

cpdef double tank_mass_flow(double P_b, double P_t, double CA_t, double T, FlowFunction flow)
cpdef double regulator_opening(double P_t, double P_preset, double dP_reg)
cpdef double regulator_mass_flow(
    double P_t, double P_preset, double P_s, double P_e, double A_reg, double dP_reg, double T,
    FlowFunction flow
)
cpdef double tank_pressure_rate(double mdot_in, double V_t, double k, double R, double T)
