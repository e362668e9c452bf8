"""Analytic linear models of the spindle: the thesis's equations and the exact linearization."""
