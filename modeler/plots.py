"""Plots of simulation results (PNG, matplotlib without a display)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_result(result, path: Path) -> Path:
    """Body CoG heights, body speeds and each declared output against time."""
    outputs = result.meta.outputs
    n_panels = 2 + len(outputs)
    fig, axes = plt.subplots(n_panels, 1, figsize=(8, 2.2 * n_panels), sharex=True,
                             squeeze=False)
    axes = axes[:, 0]
    cols = result.columns()
    for b in result.meta.bodies:
        axes[0].plot(result.t, cols[f"{b.name}.rz"], label=b.name)
        speed = (cols[f"{b.name}.vx"] ** 2 + cols[f"{b.name}.vy"] ** 2
                 + cols[f"{b.name}.vz"] ** 2) ** 0.5
        axes[1].plot(result.t, speed, label=b.name)
    axes[0].set_ylabel("CoG height z [m]")
    axes[1].set_ylabel("CoG speed [m/s]")
    if len(result.meta.bodies) <= 10:
        axes[0].legend(fontsize="small", loc="best")
    for ax, out in zip(axes[2:], outputs):
        ax.plot(result.t, cols[out.name], color="tab:red")
        ax.set_ylabel(f"{out.name}\n[{out.unit or '-'}]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    status = "" if result.ok else "  (FAILED: stopped early)"
    fig.suptitle(f"{result.meta.model}: {result.backend} runtime{status}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
