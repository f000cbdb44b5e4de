"""Experiments over the closed loop: sweeps, Optuna tuning of the early-exit policy, and their summaries.

Sweeps run configs x worlds x seeds on a local process pool or on Ray. Built on simnav.trials, which does not
import this package.
"""
