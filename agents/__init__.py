"""Concrete navigation agents built from simnav parts; `simnav trial --set trial.agent=NAME` loads `agents/NAME.py`."""
