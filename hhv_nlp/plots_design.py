"""Figures of a design study (task ``sequential_design``): feasibility of the hypercube (paper Fig. 14) and the SQP
runs' convergence."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hhv_nlp.models.design import DESIGN_BOUNDS, DESIGN_NAMES  # noqa: E402


def figure_feasibility(cube, table2, path: Path) -> None:
    """Each Table 2 quantity (0 -> target time, the grade speeds) and the fuel economy against each design variable,
    the feasible points filled, the limits dashed."""
    rows = [("time_0_target_s", f"0-{table2.target_speed_mph:g} mph [s]", table2.limit_s)]
    rows += [(f"grade_{g:g}_mph", f"{g:g} % grade [mph]", v) for g, v in zip(table2.grades_percent,
                                                                             table2.min_speeds_mph, strict=True)]
    rows += [("charge_neutral_mpg", "fuel economy [mpg]", None)]
    fig, axes = plt.subplots(len(rows), len(DESIGN_NAMES), figsize=(2.3 * len(DESIGN_NAMES), 2.0 * len(rows)),
                             sharey="row", squeeze=False)
    ok = cube["feasible"].to_numpy(bool)
    for i, (col, label, limit) in enumerate(rows):
        for j, name in enumerate(DESIGN_NAMES):
            ax = axes[i, j]
            ax.plot(cube[name][~ok], cube[col][~ok], "o", mfc="none", mec="0.5", ms=4, label="infeasible")
            ax.plot(cube[name][ok], cube[col][ok], "o", color="C0", ms=4, label="feasible")
            if limit is not None:
                ax.axhline(limit, color="C3", ls="--", lw=1)
            if i == len(rows) - 1:
                unit = DESIGN_BOUNDS[name][2]
                ax.set_xlabel(f"{name} [{unit}]" if unit != "-" else name, fontsize=8)
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_convergence(runs: list[dict], path: Path) -> None:
    """The objective at each SLSQP iteration of every run."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for i, r in enumerate(runs):
        ax.plot(range(len(r["history_mpg"])), r["history_mpg"], "o-", ms=3, label=f"run {i + 1}")
    ax.set_xlabel("SLSQP iteration")
    ax.set_ylabel("charge-neutral fuel economy [mpg]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_design_bounds(design: dict, lower, upper, s_min: float, path: Path) -> None:
    """Each design variable within its bounds (0: lower, 1: upper), the engine scale's Table 2 bound marked."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    span = np.where(hi > lo, hi - lo, 1.0)
    u = [(design[n] - lo[i]) / span[i] for i, n in enumerate(DESIGN_NAMES)]
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.barh(range(len(u)), u, color="C0")
    i_s = DESIGN_NAMES.index("engine_scale")
    if hi[i_s] > lo[i_s]:
        ax.plot([(s_min - lo[i_s]) / span[i_s]] * 2, [i_s - 0.4, i_s + 0.4], "r-", lw=2, label="Table 2 bound")
        ax.legend(loc="lower right", fontsize=8)
    ax.set_yticks(range(len(u)), [f"{n} = {design[n]:.4g} {DESIGN_BOUNDS[n][2]}" for n in DESIGN_NAMES],
                  fontsize=8)
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("position between the design space's bounds (0 lower, 1 upper)")
    ax.set_title("co-design optimum in the design space")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_tradeoff(tradeoff: dict, mpg_optimum: float, limit_s: float, p_max_bar: float, path: Path) -> None:
    """The trade-off curves: optimal fuel economy against the 0-to-target time limit and against the pressure
    limit, each with the optimum at the problem's limits marked."""
    kinds = [(k, label, base) for k, label, base in (("limit_s", "0-to-target time limit [s]", limit_s),
                                                      ("p_max_bar", "accumulator pressure limit [bar]", p_max_bar))
             if tradeoff.get(k)]
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.6 * len(kinds), 3.6), squeeze=False)
    for ax, (k, label, base) in zip(axes[0], kinds, strict=True):
        ok = [p for p in tradeoff[k] if p.get("fuel_economy_mpg") is not None]
        ax.plot([p["value"] for p in ok], [p["fuel_economy_mpg"] for p in ok], "o-", color="C0",
                label="co-design re-solved")
        ax.plot([base], [mpg_optimum], "s", color="C3", label="the optimum")
        for p in tradeoff[k]:
            if p.get("fuel_economy_mpg") is None:
                ax.axvline(p["value"], color="0.6", ls=":", lw=1)
        ax.set_xlabel(label)
        ax.set_ylabel("fuel economy [mpg]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("co-design: optimal fuel economy against the limits (dotted: no solution)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
