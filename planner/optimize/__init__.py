"""Optimal design and control of periodic gaits: the gait as a multiple-shooting NLP over its
phase sequence (`transcription`: shooting nodes inside each phase, phase durations, guards,
resets and periodicity on the section; design and control variables; exact derivatives by
CasADi AD; IPOPT by casadi.nlpsol), stability as smooth Schur-Cohn (Jury) conditions on the
monodromy's characteristic polynomial (`stability`), the gait quantities that objectives and
constraints name (`quantities`), richer motor profiles and DC-motor limits (`motor`), the
solve with its verification by shooting, simulation and the independent accuracy check
(`solve`, `verify`) and epsilon-constraint Pareto fronts (`pareto`).

Imports only from `planner.sim` and `planner.analysis`.
"""
