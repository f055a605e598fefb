"""Studies over the library and the master: the monolithic reference, the calibration, the
paper's experiments, the controller studies, the co-simulation convergence and the FMUs'
reference results."""
