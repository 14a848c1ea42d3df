"""Work-precision diagrams from the CSV of the CVODE benchmark: wall time,
right-hand sides and Jacobians per 4 s run against the error, both models."""
import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

source, target = sys.argv[1], sys.argv[2]
curves = defaultdict(list)
with open(source, newline="") as f:
    for row in csv.DictReader(f):
        curves[(row["model"], row["configuration"])].append(row)
models = sorted({model for model, _ in curves})
rows = [("time_ms", "wall time per 4 s run [ms]"), ("rhs", "RHS evaluations per run"),
        ("jacobians", "Jacobians per run")]
fig, axes = plt.subplots(len(rows), len(models), figsize=(6 * len(models), 4 * len(rows)), squeeze=False)
for column, model in enumerate(models):
    for line, (key, label) in enumerate(rows):
        ax = axes[line][column]
        for (m, configuration), points in sorted(curves.items()):
            if m != model:
                continue
            points = sorted(points, key=lambda r: float(r["tolerance"]), reverse=True)
            errors = [float(p["error"]) for p in points]
            values = [float(p[key]) for p in points]
            if not any(values):
                continue  # no Jacobians: nothing to draw on a log axis
            style = "o-" if configuration.startswith("FMU") else "s--"
            ax.loglog(errors, values, style, label=configuration, markersize=4)
        ax.set_xlabel("error: max over p1, p2, ω1, x_conv of |y − y_ref| / range")
        ax.set_ylabel(label)
        ax.set_title(f"{model}, full conveyor, dirty guides")
        ax.invert_xaxis()
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(target, dpi=110)
print(f"wrote {target}")
