"""Planning across terrain changes (Chapter 6): cell-mapping basins (`cellmap`), the transition
graph of controllers and terrains (`graph`), plans on it and through terrain sequences, verified
by simulation (`plan`), terrain files (`terrain`) and the local/Dask task runner with its
resumable cache (`tasks`).

Imports from `planner.sim` and `planner.analysis`.
"""
