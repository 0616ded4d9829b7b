"""Figures of a closed-loop run, like the paper's Figs. 3-9: joint and Cartesian tracking,
tracking errors, efforts against their limits, and the fuzzy gain K1 over time."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402
from .model.kinematics import EFFORT_MAX, JOINT_NAMES, JOINT_UNITS  # noqa: E402
from .sim import SimResult  # noqa: E402


def plot_run(result: SimResult, path, title: str | None = None) -> None:
    """Write a 5-row figure (PNG/PDF/SVG by suffix) of ``result`` to ``path``."""
    t = result.data["time"]
    has_k1 = "K1[1]" in (result.data.dtype.names or ())
    rows = 5 if has_k1 else 4
    fig, axes = plt.subplots(rows, 3, figsize=(13, 2.4 * rows), sharex=True, constrained_layout=True)
    q, qr = result.joint("q"), result.joint("q_ref")
    x, xr = result.joint("x_tip"), result.joint("x_tip_ref")
    tau = result.joint("tau")
    for j in range(3):
        ax = axes[0, j]
        ax.plot(t, qr[:, j], "k--", lw=1, label="reference")
        ax.plot(t, q[:, j], lw=1.2, label="measured")
        ax.set_title(f"joint {j + 1} ({JOINT_NAMES[j]})")
        ax.set_ylabel(f"q [{JOINT_UNITS[j]}]")
        axes[1, j].plot(t, q[:, j] - qr[:, j], lw=1)
        axes[1, j].set_ylabel(f"q − q_ref [{JOINT_UNITS[j]}]")
        axis = "XYZ"[j]
        axes[2, j].plot(t, xr[:, j], "k--", lw=1)
        axes[2, j].plot(t, x[:, j], lw=1.2)
        axes[2, j].set_ylabel(f"tip {axis} [m]")
        ax3 = axes[3, j]
        ax3.plot(t, tau[:, j], lw=1)
        for s in (-1, 1):
            ax3.axhline(s * EFFORT_MAX[j], color="r", lw=0.8, ls=":")
        ax3.set_ylabel("τ [" + ("N·m" if j < 2 else "N") + "]")
        if has_k1:
            axes[4, j].plot(t, result.data[f"K1[{j + 1}]"], lw=1)
            axes[4, j].set_ylabel("K1 [1/s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    rms = result.rms_tip_error()
    fig.suptitle(title or f"{result.meta.get('controller', '')}: RMS tip error X/Y/Z = "
                 + " / ".join(f"{v * 1e3:.2f}" for v in rms) + " mm")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_comparison(results: dict[str, SimResult], path) -> None:
    """Tip-error time series of several controllers on one page (e.g. CTM vs FGDS)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    for name, r in results.items():
        err = r.joint("x_tip") - r.joint("x_tip_ref")
        for j in range(3):
            axes[j].plot(r.data["time"], err[:, j] * 1e3, lw=1, label=name)
    for j, axis in enumerate("XYZ"):
        axes[j].set_ylabel(f"tip error {axis} [mm]")
    axes[0].legend()
    axes[-1].set_xlabel("time [s]")
    fig.savefig(path, dpi=110)
    plt.close(fig)
