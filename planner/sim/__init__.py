"""The simulation core: everything needed to run a derived model and map it onto a section.

Holds model loading and parameters (`model`), the fixed-step and error-controlled phase flows
(`integrate`), the hybrid simulator with located events and resets (`hybrid`), the compiled C
engine's loader (`engine`), batches of section maps (`batch`), Poincare maps, shooting and
monodromy (`poincare`), independent accuracy checks (`accuracy`), a verified run of N leaps
(`simulate`), a Moreau-Jean time-stepping run with Coulomb friction between both walls, the
second method for the contact dynamics (`timestepping`), and the progress bar
(`progress`). It reads generated/ only and imports nothing else of planner: every other layer
builds on it.
"""
