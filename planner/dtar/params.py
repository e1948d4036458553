"""DTAR parameters given as text (`climb dtar --set`, `climb simulate dtar --set`)."""
from __future__ import annotations

from climb.modelgen.dtar import PARAMETERS

from ..sim.model import ModelError, parse_value


def parse_params(settings: dict) -> dict:
    """{NAME: 'VALUE'} -> {NAME: value} (SI, angles also as 30deg) for the DTAR's parameters."""
    out = {}
    for k, v in settings.items():
        if k not in PARAMETERS:
            raise ModelError(f"unknown parameter '{k}' for model dtar (valid: {', '.join(PARAMETERS)})")
        out[k] = parse_value(k, v)
    return out
