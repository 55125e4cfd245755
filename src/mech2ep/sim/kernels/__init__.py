"""Warp kernels of the simulator (importing one initialises Warp). Each has a NumPy
reference beside the physics it implements, and tests that compare the two on every device."""
