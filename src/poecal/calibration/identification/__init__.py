"""The identification core: parameter blocks and the parameter set, scaled residuals and their
Jacobian (eq 17-24), the rank-revealing SVD, the ILS / Levenberg-Marquardt / IRLS solvers, the
fit's settings, and the frames a fit registers (base, tracker stations)."""
