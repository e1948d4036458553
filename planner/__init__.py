"""Numeric side of climb: everything that runs on a derived model (never imports sympy).

Sub-packages by layer, lowest first; a module imports only from its own layer and the layers
below it (the table is `tests/test_layers.py`):

    sim        model loading, flows, hybrid events, compiled engine, batches, Poincare maps,
               shooting, accuracy checks
    analysis   continuation, bifurcations, sweeps, Lyapunov exponents, spectra, feedback control
    dtar       the DTAR's own Chapter 4 analysis and its simulation (not a hybrid map)
    export     the C99 package for firmware (`climb export-c`)
    planning   cell mapping, transition graphs, plans, terrain files, tasks and caches (Chapter 6)
    figures    every matplotlib figure and the gallery of the thesis's figures
"""
