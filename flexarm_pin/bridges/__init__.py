"""Bridges to other tools (beside report and export, at the end of the data flow): the arm as a
co-simulation unit (``cosim``) and as an FMI 2.0 co-simulation FMU (``fmu``, ``fmu_slave``) for
Simulink, OpenModelica and FMPy."""
