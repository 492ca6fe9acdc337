"""The seed paper's residual figure (Fig. 6) from models/ema.ema: each
sensor bias of the EMA at t = 1 s (motor velocity, motor current, actuator
position) with the identity bank `PaperFast` in the loop: per residual its
evaluation θ (what the bank compares) against its threshold. Each fault
fires its own residual and no other.

Run (with the fdic wheel installed, see README):
    python examples/python/residual_figure.py [--duration 3] [--out residuals.png]
"""

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import fdic  # noqa: E402

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=os.path.join(ROOT, "models", "ema.ema"))
    ap.add_argument("--duration", type=float, default=3.0, help="seconds simulated (the paper: 20)")
    ap.add_argument("--out", default="residuals.png")
    a = ap.parse_args()
    s = fdic.Session.open(a.model)
    scenarios = [("BiasVelocity", "velocity sensor bias"), ("BiasCurrent", "current sensor bias"),
                 ("BiasPosition", "position sensor bias")]
    # The bank the scenarios monitor with (`monitor PaperFast;`), for its thresholds.
    bank = s.synthesize("PaperFast")
    fig, axes = plt.subplots(3, 3, figsize=(11, 7), sharex=True)
    for i, (name, title) in enumerate(scenarios):
        sim = s.simulate(name, duration=a.duration)
        for j in range(3):
            ax = axes[i][j]
            r = f"r{j + 1}"
            ax.plot(sim.time, sim[f"theta.{r}"], lw=0.8, label=f"θ {r}")
            ax.axhline(bank.residuals[j].threshold, color="k", ls="--", lw=0.8, label="threshold")
            fired = sim[f"fired.{r}"].max() > 0
            ax.set_title(f"{title}: {r}" + (" fired" if fired else ""), fontsize=8)
            if i == 2:
                ax.set_xlabel("t [s]")
            ax.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
