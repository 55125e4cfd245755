"""Forward electrophysiology (and, later, mechanics) on particles.

Kernels are written once in NVIDIA Warp for CPU and CUDA; each has a plain NumPy reference
that the tests compare against on every available device. Units: mm, ms, mm²/ms.
"""
