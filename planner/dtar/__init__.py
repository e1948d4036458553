"""The DTAR's own analysis (Chapter 4), which is not a hybrid map: two-parameter maps of its
climbing conditions (`maps`), the jammed-climb simulation of Sec 4.4 (`simulation`) and its
parameters given as text (`params`). The
conditions themselves (closed forms and a linear program) are the DTAR's model and live in
`climb.modelgen.dtar`, where the audit reads them too; the figures are `planner.figures.dtar`.

Imports of planner only the value parsing of planner.sim.model (in `params`); from modelgen only
the sympy-free `climb.modelgen.dtar`.
"""
