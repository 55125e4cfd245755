"""An independent finite-element electromechanics model, for out-of-distribution tests.

``mech2ep.fem`` shares no numerics with :mod:`mech2ep.sim` (tests/test_fem_independence.py
reads the import graph): its own bi-ventricular meshes (gmsh), Laplace–Dirichlet rule-based
fibres (Laplace solves in scikit-fem), an Aliev–Panfilov monodomain on P1 tetrahedra (its own
assembly), and quasi-static
Holzapfel–Ogden mechanics with active stress. It writes the same simulation store as
``mech2ep simulate`` (nodes as the points), so ``predict``, ``evaluate`` and ``export`` read
it unchanged. Units: mm, ms, kPa, mm²/ms; docs/fem.md has the equations and the checks.
"""
