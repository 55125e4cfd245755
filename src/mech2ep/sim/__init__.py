"""Forward electromechanics on particles: the simulator behind ``mech2ep simulate``.

Electrophysiology: the ionic models (:mod:`~mech2ep.sim.ionic`), anisotropic SPH diffusion,
Perlin heterogeneity and scar, S1 and S1–S2 protocols and the monodomain solvers
(:mod:`~mech2ep.sim.ep`, on Warp :mod:`~mech2ep.sim.ep_warp`, sharing the set-up of
:mod:`~mech2ep.sim.ep_setup`). Mechanics: the Holzapfel–Ogden law, active fibre tension and the
total-Lagrangian SPH solid (:mod:`~mech2ep.sim.solid`, on Warp :mod:`~mech2ep.sim.solid_warp`),
driven one way by the electrophysiology in the coupled time loop (:mod:`~mech2ep.sim.loop`);
:mod:`~mech2ep.sim.coupled` builds a configured run. The typed configuration is
:mod:`~mech2ep.sim.config` (the EP's :mod:`~mech2ep.sim.ep_config`).
The verification cases that check these solvers are in :mod:`mech2ep.verify`.

Kernels are written once in NVIDIA Warp for CPU and CUDA (:mod:`~mech2ep.sim.kernels`); each
has a plain NumPy reference that the tests compare against on every available device. The
package writes no files: ``mech2ep.data`` turns a run into a store. Units: mm, ms, kPa,
mm²/ms.
"""
