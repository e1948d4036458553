"""The gallery's DTAR entry (Chapter 4): Eq 4.14 and the eccentric force's direction in the jammed pose."""
from __future__ import annotations


def dtar_readings(out, fast, log):
    """DTAR Eq 4.14 and the eccentric force's direction (item 7)."""
    from climb.modelgen import dtar
    p = dtar.resolve_params()
    v = dtar.climb_rate(p)
    perp = dtar.jamming_omega_min(p, direction="perpendicular")
    horiz = dtar.jamming_omega_min(p, direction="horizontal")
    printed = dtar.jamming_omega_min_printed(p)
    rel = abs(v - dtar.PRINTED_V_EQ_4_14) / dtar.PRINTED_V_EQ_4_14
    return {"id": "dtar-readings", "title": "DTAR: Eq 4.14 and the force direction in the jammed pose (item 7)",
            "figure": None,
            "thesis": f"Eq 4.14: V = {dtar.PRINTED_V_EQ_4_14} m/s at Table 4.1; Eq 4.8-4.10's jamming threshold with a "
                      "sec(theta_m) factor (F perpendicular to the body).",
            "here": f"Eq 4.13 at Table 4.1: V = {v:.6f} m/s ({rel * 100:.3f} % from the printed value). Jamming "
                    f"threshold from the contact LP: {perp:.2f} rad/s with F perpendicular to the body (the default "
                    f"reading), {horiz:.2f} rad/s with F horizontal; the printed formula's real reading gives "
                    f"{printed:.2f} rad/s, {abs(printed - horiz) / horiz * 100:.1f} % from the horizontal reading.",
            "verdict": ("Eq 4.14 reproduced" if rel < 5e-4 else "Eq 4.14 not reproduced") +
                       "; both force directions documented (docs/dtar.md), both far below Table 4.1's 600 rad/s",
            "data": {}}
