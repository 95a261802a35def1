"""The simulated bench: closed-loop kernel, reference integrator, scenarios and the simulate API."""
