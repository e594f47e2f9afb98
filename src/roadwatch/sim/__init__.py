"""Scenario simulation on Eclipse SUMO (optional extra ``roadwatch[sim]``) and perception noise.

Entry points: :func:`roadwatch.sim.simulate.simulate` (one scenario in memory),
:func:`roadwatch.sim.export.write_scenario` (its files), :func:`roadwatch.sim.noise.apply_noise`
(the noise model alone, no SUMO needed). See ``docs/simulation.md``.
"""
