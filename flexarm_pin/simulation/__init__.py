"""Time integration: step settings, the stepper kernels, the driver, prescribed motion, the reference path, results."""
