"""The pipeline's outputs: each stage's results in a sub-folder, and the reproduction report (``reproduction.md``)
with every number of the paper's §5, Table 3, §8 and Table 4 beside ours."""

from __future__ import annotations

from pathlib import Path

from hhv_nlp.models.design import DESIGN_NAMES
from hhv_nlp.results import json_text

# Filipi et al. 2004: §5, Table 3 (start #1, the best), §8, Table 4 (final); fuel economy in mpg
PAPER = {
    "conventional_mpg": 6.27,
    "stage1_mpg": 7.6,
    "stage1_design": {"engine_scale": 0.94, "pm_gear_ratio": 2.12, "pm_displacement_l": 0.38,
                      "acc_gas_volume_min_l": 105.1, "acc_gas_mass_kg": 24.7, "acc_fluid_volume_l": 111.9},
    "dp_mpg": 9.06,
    "improved_rules_mpg": 8.34,
    "stage2_mpg": 8.3,
    "stage2_design": {"engine_scale": 1.01, "pm_gear_ratio": 2.5, "pm_displacement_l": 0.36,
                      "acc_gas_volume_min_l": 70.0, "acc_gas_mass_kg": 15.5, "acc_fluid_volume_l": 109.0},
}
DESIGN_LABELS = {"engine_scale": "s", "pm_gear_ratio": "g", "pm_displacement_l": "D [L]",
                 "acc_gas_volume_min_l": "V_g,min [L]", "acc_gas_mass_kg": "m_g [kg]", "acc_fluid_volume_l": "V_f [L]"}


def stage_figures(stages: dict, rules, points: dict, truck, folder: Path) -> list[str]:
    """Each stage's results into ``folder/<stage>/`` (summary.json, timeseries.csv, tables, figures) and the rules
    into ``folder/rules/``; returns the figures' paths relative to ``folder``."""
    from hhv_nlp.control.improved_rules import write_rules
    from hhv_nlp.plots_rules import figure_modes, figure_shift_map

    names: list[str] = []
    for name, (res, figs) in stages.items():
        sub = folder / name
        sub.mkdir()
        if res.timeseries is not None:
            res.timeseries.to_csv(sub / "timeseries.csv", index=False, float_format="%.6g")
        for tname, table in res.extra_tables.items():
            table.to_csv(sub / f"{tname}.csv", index=False, float_format="%.6g")
        listed = figs(res, sub) if figs is not None else []
        (sub / "summary.json").write_text(json_text(dict(res.full_summary(), pipeline_stage=name, figures=listed)))
        names += [f"{name}/{f}" for f in listed]
    r = folder / "rules"
    r.mkdir()
    write_rules(rules, r / "rules.yaml", "Improved rules fitted to the pipeline's DP at its stage-1 design.")
    figure_shift_map(rules, points, r / "shift_map.png")
    figure_modes(points, truck.engine, truck.engine_scale, r / "modes.png")
    return names + ["rules/shift_map.png", "rules/modes.png"]


def _pct(x: float, base: float) -> str:
    return f"{100 * (x / base - 1):+.1f} %"


def _design_rows(pairs: list[tuple[str, dict]]) -> list[str]:
    head = "| | " + " | ".join(DESIGN_LABELS[n] for n in DESIGN_NAMES) + " |"
    rows = [head, "|---|" + "---|" * len(DESIGN_NAMES)]
    for label, d in pairs:
        rows.append(f"| {label} | " + " | ".join(f"{d[n]:.3g}" for n in DESIGN_NAMES) + " |")
    return rows


def write_report(summary: dict, stages: dict, rules, path: Path, figures: list[str]) -> None:
    """``reproduction.md``: the paper's numbers beside ours, relative improvements, wall time per stage, figures."""
    st = summary["stages"]
    conv = st["conventional"]["fuel_economy_mpg"]
    s1, s2 = stages["stage1"][0].summary, stages["stage2"][0].summary
    dp = st["dp"]["fuel_economy_mpg"]
    imp1 = st["stage1_improved_rules"]["charge_neutral_mpg"]
    P = PAPER
    lines = [
        "# Reproduction of Filipi et al. (2004): the sequential method end to end",
        "",
        f"Problem `{summary['problem']}`, written by `hhv-nlp solve` (task pipeline). "
        "Fuel economy over the duty cycle in mpg; hybrid figures of the rules are charge-neutral (the objective of "
        "the design studies), those of the DP and the NLP start and end at the same SOC. Improvements are over each "
        "source's own conventional truck. How each difference arises: docs/reproduction.md.",
        "",
        "| quantity | paper | ours |",
        "|---|---|---|",
        f"| conventional (§5) | {P['conventional_mpg']} | {conv:.2f} |",
        f"| stage 1, baseline rules (Table 3) | {P['stage1_mpg']} ({_pct(P['stage1_mpg'], P['conventional_mpg'])}) | "
        f"{s1['fuel_economy_mpg']:.2f} ({_pct(s1['fuel_economy_mpg'], conv)}) |",
        f"| DP at the stage-1 design (§8) | {P['dp_mpg']} ({_pct(P['dp_mpg'], P['conventional_mpg'])}) | "
        f"{dp:.2f} ({_pct(dp, conv)}) |",
    ]
    if "nlp" in st:
        nlp = st["nlp"]
        lines.append(f"| benchmark NLP at the stage-1 design | - | {nlp['fuel_economy_mpg']:.2f} (fuel "
                     f"{100 * (nlp['fuel_kg'] / st['dp']['fuel_kg'] - 1):+.2f} % against the DP) |")
    elif "nlp" in summary.get("failed_stages", {}):
        f = summary["failed_stages"]["nlp"]
        lines.append(f"| benchmark NLP at the stage-1 design | - | failed, IPOPT status {f['status']}: "
                     f"{f['message']} |")
    lines += [
        f"| improved rules at the stage-1 design (§8) | {P['improved_rules_mpg']} "
        f"({_pct(P['improved_rules_mpg'], P['conventional_mpg'])}) | {imp1:.2f} ({_pct(imp1, conv)}) |",
        f"| stage 2, improved rules, p_max 350 bar (Table 4) | {P['stage2_mpg']} "
        f"({_pct(P['stage2_mpg'], P['conventional_mpg'])}) | {s2['fuel_economy_mpg']:.2f} "
        f"({_pct(s2['fuel_economy_mpg'], conv)}) |",
        "",
        "## Designs",
        "",
        *_design_rows([("paper, stage 1 (Table 3, start 1)", P["stage1_design"]), ("ours, stage 1", s1["design"]),
                       ("paper, stage 2 (Table 4)", P["stage2_design"]), ("ours, stage 2", s2["design"])]),
        "",
    ]
    for label, s in (("Stage 1", s1), ("Stage 2", s2)):
        lines += [f"## {label}: the runs (like Tables 3 and 4)", "",
                  f"{s['hypercube']['feasible']} of {s['hypercube']['points']} hypercube points feasible, the best "
                  f"{s['hypercube']['best_feasible_mpg']:.3f} mpg. Re-check of the chosen design by the NLPs: 0-45 "
                  f"mph {s['table2_recheck']['time_0_target_s']:.3f} s, grades "
                  + ", ".join(f"{v:.2f}" for v in s["table2_recheck"]["grade_speeds_mph"]) + " mph ("
                  + ("every limit met" if s["table2_recheck"]["feasible"] else "a limit NOT met") + ").", "",
                  "| run | start mpg | optimum mpg | iterations | evaluations | "
                  + " | ".join(DESIGN_LABELS[n] for n in DESIGN_NAMES) + " |",
                  "|---|---|---|---|---|" + "---|" * len(DESIGN_NAMES)]
        for i, r in enumerate(s["runs"], 1):
            lines.append(f"| {i} | {r['start_mpg']:.3f} | {r['fuel_economy_mpg']:.3f}"
                         + ("" if r["feasible"] else " (infeasible)") + f" | {r['iterations']} | {r['evaluations']} | "
                         + " | ".join(f"{r['optimum'][n]:.3g}" for n in DESIGN_NAMES) + " |")
        lines.append("")
    sp = rules.split
    lines += [
        "## Improved rules",
        "",
        f"Fitted to the DP at the stage-1 design: gears reproduced in "
        f"{100 * rules.fit['gear_agreement_with_hysteresis']:.1f} % of its traction intervals in gear; "
        f"{rules.fit['mode_intervals']['charging']} engine-charging intervals in the DP, charging "
        + ("allowed below SOC " + f"{sp.soc_low:g}" if sp.may_charge
           else "off") + f"; motor from {sp.motor_min_accel_mps2:.2f} m/s^2 (fitted "
        f"{rules.fit['motor_min_accel_fitted_mps2']:.2f}). At the stage-1 design, p_max "
        f"{stages['stage2'][0].summary['p_max_bar']:g} bar: baseline rules {s1['fuel_economy_mpg']:.3f} mpg (at 420 "
        f"bar), improved rules {imp1:.3f} mpg; stage 2 {s2['fuel_economy_mpg']:.3f} mpg.",
        "",
        "## Wall time per stage",
        "",
        "| stage | seconds |",
        "|---|---|",
        *[f"| {n} | {t:.0f} |" for n, t in summary["stage_seconds"].items()],
        f"| total | {sum(summary['stage_seconds'].values()):.0f} |",
        "",
        "## Figures",
        "",
        *[f"- [{f}]({f})" for f in figures if f.endswith(".png")],
        "",
    ]
    path.write_text("\n".join(lines))
