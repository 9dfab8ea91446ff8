"""Model predictive control of walking: Herdt et al. 2010 and its QP back-ends.

- :mod:`controllers.mpc.qp`: one dense QP ``min 1/2 x'Px + q'x s.t. Gx <= h`` solved through
  qpsolvers or CasADi's ``conic`` interface, selected by name, with the outcome as data.
- :mod:`controllers.mpc.prediction`: the LIPM with jerk input over a sample grid.
- :mod:`controllers.mpc.herdt`: the ``herdt-mpc`` locomotion stage (automatic footstep
  placement, velocity reference derived from the goal).
"""
