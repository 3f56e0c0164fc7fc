"""Figures (PNG, headless matplotlib): speed and gear over time, engine points on the BSFC map, cycles,
pump/motor efficiency map."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hhv_nlp.cycles import MPH, Cycle  # noqa: E402
from hhv_nlp.models.engine import RPM, Engine  # noqa: E402


def bsfc_axes(ax, engine: Engine, s: float = 1.0) -> None:
    """BSFC contours [g/kWh] over speed [rpm] and torque [N m], with the full-load curve."""
    w = np.linspace(engine.idle_speed_rad_s, engine.high_idle_speed_rad_s, 120)
    tmax = engine.max_torque(w, s)
    T = np.linspace(10.0, tmax.max(), 100)
    W, TT = np.meshgrid(w, T)
    b = engine.bsfc(W, TT, s)
    b = np.where(TT <= engine.max_torque(W, s), b, np.nan)
    cs = ax.contour(W / RPM, TT, b, levels=[205, 210, 215, 220, 230, 240, 260, 300, 350, 450], cmap="viridis",
                    linewidths=0.8)
    ax.clabel(cs, fontsize=7, fmt="%d")
    ax.plot(w / RPM, tmax, "k-", lw=1.5, label="full load")
    ax.set_xlabel("engine speed [rpm]")
    ax.set_ylabel("engine torque [N m]")


def figure_speed_gear(ts, path: Path, title: str = "") -> None:
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    a1.plot(ts["time_s"], ts["speed_mps"] / MPH, lw=0.8)
    a1.set_ylabel("speed [mph]")
    a1.set_title(title)
    a2.step(ts["time_s"], ts["gear"], where="post", lw=0.7)
    a2.set_ylabel("gear (0 = stopped)")
    a2.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_engine_points(ts, engine: Engine, s: float, path: Path, title: str = "") -> None:
    fig, ax = plt.subplots(figsize=(7, 5))
    bsfc_axes(ax, engine, s)
    m = ts["speed_mps"] > 0
    ax.scatter(ts["engine_speed_rad_s"][m] / RPM, ts["engine_torque_nm"][m], s=4, c="C3", alpha=0.5,
               label="operating points")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title or "engine operating points on the BSFC map [g/kWh]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_cycle(cycle: Cycle, path: Path) -> None:
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    segs = list(dict.fromkeys(cycle.segment.tolist()))
    for i, sname in enumerate(segs):
        m = cycle.segment == sname
        a1.plot(cycle.time_s[m], cycle.speed_mps[m] / MPH, ".", ms=1.5, color=f"C{i}", label=sname)
    a1.set_ylabel("speed [mph]")
    a1.legend(fontsize=8, markerscale=6)
    a1.set_title(f"cycle {cycle.name}: {cycle.duration_s:.0f} s, {cycle.distance_m / 1e3:.2f} km")
    ds = np.concatenate([[0.0], np.cumsum(cycle.v_mean * cycle.dt)])
    elev = np.concatenate([[0.0], np.cumsum(np.tan(cycle.grade_mean) * cycle.v_mean * cycle.dt)])
    a2.plot(cycle.time_s, elev, lw=1)
    a2.set_ylabel("elevation [m]")
    a2.set_xlabel("time [s]")
    del ds
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def conventional_figures(results, folder: Path, engine: Engine, s: float) -> list[str]:
    ts = results.timeseries
    figure_speed_gear(ts, folder / "speed_gear.png", f"{results.problem_name}: speed and gear")
    figure_engine_points(ts, engine, s, folder / "engine_bsfc.png")
    return ["speed_gear.png", "engine_bsfc.png"]


def figure_power_split(ts, path: Path, title: str = "", window_s: tuple[float, float] | None = None) -> None:
    """Power flows (paper Fig. 13): engine, PM (shaft; + motoring), friction brakes; SOC and pressure."""
    t = ts["time_s"].to_numpy()
    m = np.ones(len(t), bool) if window_s is None else (t >= window_s[0]) & (t <= window_s[1])
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    a1.plot(t[m], ts["speed_mps"][m] / MPH, lw=0.9)
    a1.set_ylabel("speed [mph]")
    a1.set_title(title)
    p_e = ts["engine_speed_rad_s"] * ts["engine_torque_nm"] / 1e3
    p_pm = ts["pm_speed_rad_s"] * ts["pm_torque_nm"] / 1e3
    a2.plot(t[m], p_e[m], lw=0.8, label="engine")
    a2.plot(t[m], p_pm[m], lw=0.8, label="pump/motor (+ motoring)")
    a2.plot(t[m], -ts["friction_brake_power_w"][m] / 1e3, lw=0.8, label="friction brakes")
    a2.axhline(0, color="k", lw=0.5)
    a2.set_ylabel("power [kW]")
    a2.legend(fontsize=8, ncol=3)
    a3.plot(t[m], ts["soc"][m], lw=0.9, color="C2")
    a3.set_ylabel("SOC [-]")
    a3.set_ylim(-0.05, 1.05)
    ax = a3.twinx()
    ax.plot(t[m], ts["accumulator_pressure_pa"][m] / 1e5, lw=0.6, color="C3")
    ax.set_ylabel("accumulator pressure [bar]", color="C3")
    a3.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def hybrid_figures(results, folder: Path, engine: Engine, s: float) -> list[str]:
    ts = results.timeseries
    figs = conventional_figures(results, folder, engine, s)
    figure_power_split(ts, folder / "power_split.png", f"{results.problem_name}: power split over the cycle")
    figure_power_split(ts, folder / "power_split_first_300s.png", f"{results.problem_name}: first 300 s",
                       (0.0, 300.0))
    return figs + ["power_split.png", "power_split_first_300s.png"]


def figure_acceleration(ts, path: Path, target_mph: float) -> None:
    """Speed traces of the acceleration cases (paper Fig. 17): NLP solid, forward simulation dashed."""
    fig, ax = plt.subplots(figsize=(8, 5))
    for i, case in enumerate(dict.fromkeys(ts["case"])):
        for src, ls in (("nlp", "-"), ("simulation", "--")):
            m = (ts["case"] == case) & (ts["source"] == src)
            ax.plot(ts["time_s"][m], ts["speed_mps"][m] / MPH, ls, color=f"C{i}", lw=1.2,
                    label=f"{case} ({src})")
    ax.axhline(target_mph, color="k", lw=0.6)
    ax.axhline(25, color="k", lw=0.4, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [mph]")
    ax.set_title(f"full-load acceleration to {target_mph:g} mph")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_traction(truck, grades_percent, rows, path: Path) -> None:
    """Engine-only tractive force per gear against road load on each grade (gradeability)."""
    from hhv_nlp.models.traction import excess_force, locked_gear_speed_range, resistance_force

    fig, ax = plt.subplots(figsize=(8, 5))
    dl = truck.driveline
    for g in range(2, dl.n_gears + 1):
        v = np.linspace(*locked_gear_speed_range(truck, g), 200)
        F = excess_force(truck, v, g, 0.0) + resistance_force(truck, v, 0.0)
        ax.plot(v / MPH, F / 1e3, lw=1, label=f"gear {g}")
    v = np.linspace(1, 30, 200)
    for gp, r in zip(grades_percent, rows, strict=True):
        ax.plot(v / MPH, resistance_force(truck, v, np.arctan(gp / 100)) / 1e3, "k--", lw=0.8)
        ax.plot(r["nlp_speed_mph"], float(resistance_force(truck, r["nlp_speed_mph"] * MPH,
                                                            np.arctan(gp / 100))) / 1e3, "ko")
        ax.annotate(f"{gp:g} %: {r['nlp_speed_mph']:.1f} mph", (r["nlp_speed_mph"], float(resistance_force(
            truck, r["nlp_speed_mph"] * MPH, np.arctan(gp / 100))) / 1e3), textcoords="offset points",
            xytext=(-90, 8), fontsize=8)
    ax.set_ylim(0, 40)
    ax.set_xlabel("speed [mph]")
    ax.set_ylabel("force [kN]")
    ax.set_title("engine-only tractive force and road load on grades")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
