"""Shared figure style (matplotlib with the Agg backend; rcParams set once for every figure module)."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "savefig.dpi": 200,
                     "figure.constrained_layout.use": True})
