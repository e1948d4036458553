"""Firmware export: `climb export-c` packages a model's generated C (functions and engine) with
golden vectors computed here, a Makefile, CMake files and tests (`c_package`).

Imports only from `planner.sim` (and reads modelgen's templates as data).
"""
