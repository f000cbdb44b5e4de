"""Closed-loop trials: the runner, its step log, metrics and plots."""
