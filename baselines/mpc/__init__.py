"""Optimisation references: nonlinear MPC (``nmpc``) and the achievable limit (``oracle``)."""
