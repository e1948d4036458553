"""Emitted by modelgen from modelgen/specs; do not edit by hand (climb derive regenerates)."""
