"""The physics of the rig: Tsai & Shih's equations as plain functions and models (SI units).

Nothing here imports the parameter table, the FMI layers, the master or the studies: a model
takes its parameters as any object with the values as attributes (a
:class:`~pncw_cosim.params.ParameterSet`).
"""
