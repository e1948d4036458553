"""Nonlinear analysis of a model's section map: continuation of fixed points and their
bifurcations (`continuation`, `bifurcation`), orbit diagrams over a parameter (`sweep`),
Lyapunov exponents (`lyapunov`), power spectra (`spectra`) and closed-loop control (`control`).

Imports only from `planner.sim`.
"""
