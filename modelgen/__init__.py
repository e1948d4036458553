"""Symbolic side of climb: specs, derivation, emitters and the audit (the only package that imports sympy)."""
