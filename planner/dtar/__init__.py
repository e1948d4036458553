"""The DTAR's own analysis (Chapter 4): its climbing conditions are closed forms and a linear
program, not a hybrid map. `conditions` holds the analytic conditions and parameter maps,
`simulation` the jammed-climb simulation of Sec 4.4.

Imports nothing else of planner.
"""
