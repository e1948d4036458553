"""Every figure (matplotlib, Agg): the shared style (`style`), trajectories (`trajectory`),
branches and orbit diagrams (`analysis`), basins, graphs and planned runs (`planning`) and the
gallery of the thesis's figures recomputed (`gallery`).

The top layer of planner: it may import from every other layer, and nothing imports it except
the command line and the API.
"""
