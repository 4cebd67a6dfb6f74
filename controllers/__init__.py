"""Observers, RBF network, LMI gain design, the three controllers and the reference trajectory.

Every observer, controller and trajectory here is a :class:`cosim.slave.PythonSlave` with a
fixed communication step. They read only the measured pose ``eta_meas``, the applied ``u`` and
time; never the true pose or any velocity. Equation numbers are the paper's, D1-D19 the
decisions of the algorithm specification.
"""
