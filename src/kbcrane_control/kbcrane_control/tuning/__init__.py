"""Gain tuning (paper Section 5.1) and the ROS-free closed loop it runs on: tools, not robot runtime.

- :mod:`.objective`: eq 30 (RMS error and RMS du_raw/dt, weighted);
- :mod:`.ga`: the GA of Section 5.1 (eqs 31-33);
- :mod:`.closed_loop`: path core + controller core + a plant, K copies, from Python per step;
- :mod:`.tuner`: the same closed loop as one compiled kernel over the sim's batch API
  (:mod:`kbcrane_sim.batch`) for a whole population, the GA over it, the run folder;
- :mod:`.report`: the gains fragment, report.md and its figures;
- :mod:`.cli`: the ``kbcrane tune`` subcommand.

This subpackage needs kbcrane_sim (and numba, for speed); the controller node imports none of it.
"""
