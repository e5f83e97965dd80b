"""Experiments: the simulation stepper, episode metrics, the benchmark and its report."""
