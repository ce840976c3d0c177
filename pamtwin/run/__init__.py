"""Scenarios, their signals and drivers, and the one loop that steps a scenario on the twin."""
