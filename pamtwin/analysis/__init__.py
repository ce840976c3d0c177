"""Analysis of run logs: metrics, comparison, replay, fit, the paper report and its plots."""
