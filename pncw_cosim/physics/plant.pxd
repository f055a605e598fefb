# Cython declarations that augment plant.py (see orifice.pxd).
cimport cython

from .chamber cimport pressure_rate
from .geometry cimport chamber_volume
from .integrators cimport Rate, ReusingStepper
from .orifice cimport FlowFunction
from .piston cimport LoadParameters, acceleration, pneumatic_force
from .tank cimport regulator_mass_flow, tank_mass_flow, tank_pressure_rate

cdef class CylinderTankPlant:
    cdef public object p, tank, scale
    cdef public double h_max, A_b, CA_t, P_e, P_t, T, V_b0, k, R
    cdef public int n_states
    cdef public LoadParameters load
    cdef public FlowFunction flow
    cdef public ReusingStepper stepper

    @cython.locals(z=double, z_dot=double, P_b=double, P_t=double, F_p=double, z_ddot=double,
                   mdot_t=double, V_b=double, mdot_reg=double)
    cpdef list derivatives(self, x, double F_m, double mdot_v)
    cpdef bint physical(self, x) except -1

cdef class HeldInputs(Rate):
    cdef public CylinderTankPlant plant
    cdef public double F_m, mdot_v
    cpdef list rate(self, x)
