"""Running experiments.

Scenario files, the batch runner and its CLI, sweeps, replay of a recorded run, the demo.
"""
