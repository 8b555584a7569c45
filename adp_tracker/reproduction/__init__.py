"""Reproducing the paper (ROS-free): the literal method as one continuous-time system.

- :mod:`.critic_ode`: a critic-driven closed loop (plant + Eq. 16–24 filters and weights) as
  one ODE for ``scipy.integrate.solve_ivp``, with divergence events and a step/wall budget.
- :mod:`.paper_ode`: the paper's plant, slip and literal law (Eq. 1–4, 25–29) on a scenario.
- :mod:`.report`: the Markdown the reproduction script and ``batch --continuous`` print.

See docs/reproduction.md.
"""
