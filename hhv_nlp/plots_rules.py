"""Figures of a rule extraction (paper Figs. 15-16): the optimum's gear points on the shift map with the extracted
lines, and its power-split modes on the engine's BSFC map."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hhv_nlp.control.improved_rules import MPH, ImprovedRules  # noqa: E402
from hhv_nlp.models.engine import RPM  # noqa: E402
from hhv_nlp.plots import bsfc_axes  # noqa: E402

MODE_COLOURS = {"engine only": "C0", "assist": "C1", "charging": "C3", "motor only": "C2"}


def figure_shift_map(rules: ImprovedRules, points: dict, path: Path, title: str = "") -> None:
    """Gear points of the optimum (traction, in gear) over speed and demand, and the map's upshift lines."""
    sm = rules.shift_map
    m = points["in_gear"]
    fig, ax = plt.subplots(figsize=(8, 5))
    sc = ax.scatter(points["v"][m] / MPH, points["u"][m], c=points["gears"][m], cmap="viridis", s=8,
                    vmin=1, vmax=len(sm.upshift_speed_mps) + 1)
    fig.colorbar(sc, ax=ax, label="optimal gear")
    u = np.linspace(0.0, max(1.0, float(np.max(points["u"][m], initial=0.0))), 200)
    lines = sm.lines(u)
    for b, row in enumerate(lines):
        ax.plot(row / MPH, u, "k-", lw=1.0)
        ax.plot((row + 0.5 * sm.hysteresis_mps) / MPH, u, "k:", lw=0.6)
        ax.plot((row - 0.5 * sm.hysteresis_mps) / MPH, u, "k:", lw=0.6)
        ax.annotate(f"{b + 1}|{b + 2}", (row[-1] / MPH, u[-1]), fontsize=7, ha="center", va="bottom")
    ax.set_xlabel("vehicle speed [mph]")
    ax.set_ylabel("driver demand: propshaft power / engine peak power [-]")
    ax.set_title(title or "optimal gears on the shift map; extracted upshift lines (dotted: hysteresis band)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_modes(points: dict, engine, s: float, path: Path, title: str = "") -> None:
    """Engine points of the optimum's traction intervals on the BSFC map, coloured by power-split mode."""
    fig, ax = plt.subplots(figsize=(7, 5))
    bsfc_axes(ax, engine, s)
    for mode, colour in MODE_COLOURS.items():
        m = points["modes"] == mode
        if m.any():
            ax.scatter(points["w_e"][m] / RPM, points["T_e"][m], s=6, c=colour, alpha=0.6,
                       label=f"{mode} ({int(m.sum())})")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title or "optimal power-split modes on the BSFC map [g/kWh]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
