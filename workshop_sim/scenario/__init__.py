"""Scenarios: the YAML document, its validation, and the resolved model the simulator runs."""
