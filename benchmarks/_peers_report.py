"""bench_peers: the markdown tables and the log-log plots of one run's report."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _num(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return np.nan


def _f(value, digits: int = 0, unit: str = "") -> str:
    x = _num(value)
    if np.isnan(x):
        return "-"
    if np.isinf(x):
        return "not reached"
    return f"{x:,.{digits}f}{unit}"


def _ms(seconds) -> str:
    x = _num(seconds)
    if np.isinf(x):
        return "not reached"
    if np.isnan(x):
        return "-"
    return f"{1e3 * x:.3g} ms" if x < 1 else f"{x:.2f} s"


def _pct(rate) -> str:
    x = _num(rate)
    return "-" if np.isnan(x) else f"{100 * x:.1f} %"


def _ratio(a, b) -> str:
    x, y = _num(a), _num(b)
    if not (np.isfinite(x) and np.isfinite(y)) or y == 0:
        return "-"
    return f"{x / y:.2f}x"


def overhead_lines(o: dict) -> list[str]:
    m, c = o["median_s"], o.get("median_cpu_s", {})
    return [
        "## Solve overhead (issue 11 item 4)",
        "",
        f"Human arm, {o['goals']} goals, 100 updates, K = 20; calls interleaved in one process, "
        f"the fastest of {o.get('repeats', 'several')} runs per goal, median over goals; wall "
        "time and this thread's CPU time (less sensitive to the other jobs on a shared "
        "machine). Both yardsticks and rtla.solve are given the same prepared task. Target: "
        "rtla.solve <= 1.25x the minimal vectorised PI^BB (with its cost inline).",
        "",
        "| method | median time | rtla.solve / it | median CPU time | rtla.solve / it "
        "| success within R_c |",
        "|---|---:|---:|---:|---:|---:|",
        *[
            f"| {name} | {_ms(m[name])} | {_ratio(m['rtla.solve'], m[name])} | "
            f"{_ms(c.get(name))} | {_ratio(c.get('rtla.solve'), c.get(name))} | "
            f"{_pct(o['success_rate'][name])} |"
            for name in m
        ],
        "",
    ]


def optimiser_lines(report: dict) -> list[str]:
    lines = [
        "## (a) Single-reach optimisers on rtla's cost",
        "",
        "Each goal from theta = 0, budget 2,000 roll-outs (100 PI^BB updates of K = 20; "
        "the fast preset: 200 of K = 10). 'to R_c': roll-outs (cost evaluations) and wall "
        "time until the current solution (distribution mean / iterate) is within R_c; a "
        "goal never within R_c counts as not reached in the median. Final cost and "
        "distance after the whole budget. Ratios are the method over rtla PI^BB with its "
        "default settings (> 1: rtla needs less). The CMA-ES sigma0 sweep and IPOP run on "
        "the first goals only and Nelder-Mead on fewer (each run takes seconds here); the "
        "best sigma0 of the sweep then runs on every goal.",
        "",
        *target_lines(report),
    ]
    for label, arm in report.items():
        methods = arm["methods"]
        ours = methods["rtla PI^BB (rtla.solve)"]
        lines += [
            f"### {label} (R_c = {1e3 * arm['convergence_radius_m']:.1f} mm)",
            "",
            "| method | goals | within R_c in budget | roll-outs to R_c | ratio | time to R_c "
            "| ratio | final cost | final distance |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for name, row in methods.items():
            if "error" in row:
                lines.append(f"| {name} | failed: {row['error']} | | | | | | | |")
                continue
            lines.append(
                f"| {name} | {row.get('goals', '-')} | {_pct(row['success_rate'])} | "
                f"{_f(row['median_rollouts_to_rc'])} | "
                f"{_ratio(row['median_rollouts_to_rc'], ours['median_rollouts_to_rc'])} | "
                f"{_ms(row['median_time_to_rc_s'])} | "
                f"{_ratio(row['median_time_to_rc_s'], ours['median_time_to_rc_s'])} | "
                f"{_f(row['median_final_cost'], 3)} | "
                f"{_f(1e3 * _num(row['median_final_distance_m']), 2)} mm |"
            )
        best = arm.get("best_cma_sigma0")
        cma_time = methods[best]["median_time_to_rc_s"] if best else np.nan
        lines.append("")
        for key, what in (("rtla_batched", "default settings"), ("rtla_batched_fast", "fast")):
            if key not in arm:
                continue
            batched = arm[key]
            lines.append(
                f"rtla PI^BB batched, {what} (all {batched['goals']} goals in one rtla.solve, "
                f"each stopping at R_c): {_ms(batched['time_per_goal_s'])} per goal, "
                f"{_pct(batched['success_rate'])} within R_c; best CMA-ES ({best}) per goal to "
                f"R_c: {_ms(cma_time)} (**{_ratio(cma_time, batched['time_per_goal_s'])}** "
                "rtla's batched time)."
            )
            lines.append("")
        lines += [
            "Gradient check (analytic vs central differences): relative difference "
            f"{_num(arm['gradient_check']['gradient_relative_difference']):.1e}.",
            "",
        ]
    return lines


def target_lines(report: dict) -> list[str]:
    """The two part-(a) targets of issue 11 per arm, for rtla's default settings and the
    fast preset: roll-outs to R_c against the best CMA-ES sigma0 (medians on the same
    goals) and batched time per goal against that CMA-ES's time to R_c per goal."""
    lines = [
        "Targets: rtla PI^BB needs no more roll-outs to R_c than the best CMA-ES sigma0 "
        "(median) and is >= 10x faster per goal than CMA-ES when goals are batched.",
        "",
        "| arm | best CMA-ES | its roll-outs to R_c | rtla default | fast preset | "
        "CMA-ES time / rtla batched, default | fast |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for label, arm in report.items():
        methods, best = arm["methods"], arm.get("best_cma_sigma0")
        if best is None:
            continue
        cma = methods[best]
        cells = []
        for name in ("rtla PI^BB (rtla.solve)", "rtla PI^BB, preset fast"):
            row = methods.get(name, {})
            value = _num(row.get("median_rollouts_to_rc"))
            met = value <= _num(cma["median_rollouts_to_rc"])
            cells.append(f"{_f(value)} {'(met)' if met else '(not met)'}")
        speeds = []
        for key in ("rtla_batched", "rtla_batched_fast"):
            ratio = _num(cma["median_time_to_rc_s"]) / _num(arm.get(key, {}).get("time_per_goal_s"))
            speeds.append(f"{ratio:.1f}x {'(met)' if ratio >= 10 else '(not met)'}")
        lines.append(
            f"| {label} | {best} | {_f(cma['median_rollouts_to_rc'])} | {cells[0]} | "
            f"{cells[1]} | {speeds[0]} | {speeds[1]} |"
        )
    return [*lines, ""]


def spatial_lines(report: dict) -> list[str]:
    lines = [
        "## (b) Whole-workspace reaching on spatial arms",
        "",
        "Held-out goals: forward kinematics of configurations uniform within the joint limits; "
        "every method from the robot's default start. IK solvers: one goal per call (none "
        "batches), their joint limits on; 'batched goals/s' is then goals over the total time "
        "of the loop (for roboticstoolbox's ik_LM the fastest of 3 passes). rtla's reach task "
        "model predicts all goals in one call (the fastest of 5 calls): 'one-shot' is its "
        "default query, the network's answer plus its aim corrections (the forward kinematics "
        "of the answer measures the miss and the same head is asked for the goal shifted "
        "against it; no inverse kinematics, no Jacobian, no search); 'without aim' is the "
        "network's answer alone. 'ruckig' is the time-optimal jerk-limited rest-to-rest "
        "motion to the solution under the robot's limits (rtla's reach has its own duration "
        "T). Ratio: rtla one-shot goals/s over the method's.",
        "",
    ]
    for name, row in report.items():
        rtm = row["rtm"]
        one, ref = rtm["one_shot"], rtm["refined_10_updates"]
        lines += [
            f"### {name} ({row['n_joints']} joints)",
            "",
            "| method | goals | within 5 mm | within 1 mm | median error | time per goal (single) "
            "| goals/s (batched) | rtla one-shot goals/s over it | + ruckig per goal | "
            "joint distance | ruckig duration |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
            f"| rtla RTM one-shot | {rtm['goals']} | {_pct(one['within_5mm'])} | "
            f"{_pct(one['within_1mm'])} | {_f(1e3 * _num(one['median_distance_m']), 2)} mm | "
            f"{_ms(one['time_per_goal_single_s'])} | {_f(one['goals_per_s_batched'])} | 1.00x | "
            f"- | {_f(one['median_joint_distance_rad'], 2)} rad | "
            f"{_f(one['median_ruckig_duration_to_its_posture_s'], 2)} s (T = "
            f"{rtm['reach_duration_s']} s) |",
            *_raw_line(rtm),
            f"| rtla RTM + 10 refinement updates | {rtm['goals']} | {_pct(ref['within_5mm'])} | "
            f"{_pct(ref['within_1mm'])} | {_f(1e3 * _num(ref['median_distance_m']), 2)} mm | - | "
            f"{_f(ref['goals_per_s_batched'])} | "
            f"{_ratio(one['goals_per_s_batched'], ref['goals_per_s_batched'])} | - | "
            f"{_f(ref['median_joint_distance_rad'], 2)} rad | - |",
        ]
        for label, r in row.items():
            if label in ("rtm", "n_joints"):
                continue
            if "error" in r:
                lines.append(f"| {label} | failed: {r['error']} | | | | | | | | | |")
                continue
            lines.append(
                f"| {label} | {r['goals']} | {_pct(r['within_5mm'])} | {_pct(r['within_1mm'])} | "
                f"{_f(1e3 * _num(r['median_distance_m']), 4)} mm | "
                f"{_ms(r['time_per_goal_single_s'])} | {_f(r['goals_per_s_batched'])} | "
                f"{_ratio(one['goals_per_s_batched'], r['goals_per_s_batched'])} | "
                f"{_ms(r['ruckig_time_per_goal_s'])} | "
                f"{_f(r['median_joint_distance_rad'], 2)} rad | "
                f"{_f(r['median_ruckig_duration_s'], 2)} s |"
            )
        lines += [
            "",
            f"RTM: {rtm['steps']} training steps, {_f(rtm['training_time_s'])} s "
            f"(one model trained at a time, nice 10, on the shared machine) "
            f"({'from the cache' if rtm['from_cache'] else 'trained in this run'}).",
            "",
        ]
    return lines


def scaling_lines(report: dict) -> list[str]:
    cost = report["cost_scaling"]
    lines = [
        "## (c) Scaling",
        "",
        "Cost evaluations per second (closed form, one thread):",
        "",
        "| joints (B = 5) | " + " | ".join(cost["joints"]) + " |",
        "|---|" + "---:|" * len(cost["joints"]),
        "| evaluations/s | " + " | ".join(_f(v) for v in cost["joints"].values()) + " |",
        "",
        "| basis functions (human arm) | " + " | ".join(cost["basis"]) + " |",
        "|---|" + "---:|" * len(cost["basis"]),
        "| evaluations/s | " + " | ".join(_f(v) for v in cost["basis"].values()) + " |",
        "",
        "| batch size (human arm) | " + " | ".join(cost["batch"]) + " |",
        "|---|" + "---:|" * len(cost["batch"]),
        "| evaluations/s | " + " | ".join(_f(v) for v in cost["batch"].values()) + " |",
        "",
        "One goal, 100 updates, K = 20:",
        "",
        "| joints | " + " | ".join(report["solve_scaling"]) + " |",
        "|---|" + "---:|" * len(report["solve_scaling"]),
        "| rtla.solve | "
        + " | ".join(_ms(r["rtla_solve_s"]) for r in report["solve_scaling"].values())
        + " |",
        "| minimal PI^BB | "
        + " | ".join(_ms(r["minimal_pibb_s"]) for r in report["solve_scaling"].values())
        + " |",
        "",
    ]
    b = report["babbling"]
    lines += [
        f"Babbling {b['goals']} goals ({b['arm']}, random strategy, nearest-neighbour model):",
        "",
        "| backend | wall time | goals/s |",
        "|---|---:|---:|",
    ]
    for label, r in b["workers"].items():
        if "error" in r:
            lines.append(f"| {label} | failed: {r['error']} | |")
        else:
            lines.append(f"| {label} | {_ms(r['wall_s'])} | {_f(r['goals_per_s'])} |")
    lines += [
        "",
        "Nearest-neighbour model against babbled goals (one-shot success within R_c on "
        "held-out goals uniform over the reachable set):",
        "",
        "| babbled goals | fitting time | one-shot within R_c |",
        "|---:|---:|---:|",
        *[
            f"| {r['babbled_goals']} | {_ms(r['fit_s'])} | {_pct(r['one_shot_success_rate'])} |"
            for r in b["learning_curve"]
        ],
        "",
    ]
    return lines


def _raw_line(rtm: dict) -> list[str]:
    raw = rtm.get("one_shot_without_aim")
    if raw is None:
        return []
    one = rtm["one_shot"]
    return [
        f"| rtla RTM one-shot without aim | {rtm['goals']} | {_pct(raw['within_5mm'])} | "
        f"{_pct(raw['within_1mm'])} | {_f(1e3 * _num(raw['median_distance_m']), 2)} mm | "
        f"{_ms(raw['time_per_goal_single_s'])} | {_f(raw['goals_per_s_batched'])} | "
        f"{_ratio(one['goals_per_s_batched'], raw['goals_per_s_batched'])} | - | - | - |"
    ]


def scratch_lines(report: dict) -> list[str]:
    lines = [
        "## (e) PI^BB from scratch on spatial arms (issue 11 item 5)",
        "",
        "Part (b)'s held-out goals, all goals of a robot in one batched `rtla.solve` from "
        "theta = 0 (100 updates, K = 20; restarts run in the same batch for the same "
        "updates). Target: >= 99.5 % within 5 mm within 100 updates.",
        "",
        "| robot | run | restarts | goals | within R_c | within 5 mm | within 1 mm | median "
        "| 99th percentile | roll-outs per goal | time per goal (load) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, rows in report.items():
        for label, r in rows.items():
            if not isinstance(r, dict):
                continue
            lines.append(
                f"| {name} | {label} | {r['restarts']} | {rows['goals']} | "
                f"{_pct(r['within_rc'])} | {_pct(r['within_5mm'])} | {_pct(r['within_1mm'])} | "
                f"{_f(1e3 * _num(r['median_distance_m']), 2)} mm | "
                f"{_f(1e3 * _num(r['p99_distance_m']), 1)} mm | {_f(r['rollouts_per_goal'])} | "
                f"{_ms(r['time_per_goal_s'])} ({_f(r['load_average'], 1)}) |"
            )
    return [*lines, ""]


def _load(value) -> float:
    """A 1-min load average (``runs`` keeps all three, ``part_runs`` the first)."""
    return _num(value[0] if isinstance(value, list | tuple) else value)


def _runs_lines(report: dict) -> list[str]:
    """When, how long and at what load each part was last measured: ``part_runs`` (per
    part) where a run recorded it, else the last run of ``runs`` that measured the part."""
    runs, per_part = report.get("runs") or [], report.get("part_runs") or {}
    if len(runs) < 2:  # one run: the header above says it all
        return []
    lines = ["Each part as last measured (a run of some parts is merged into these results):", ""]
    for part in ("overhead", "a", "b", "c", "e"):
        r, together = per_part.get(part), ""
        if r is None:
            r = next((run for run in reversed(runs) if part in run["parts"]), None)
            if r is None or "wall_time_s" not in r:
                continue
            if len(r["parts"]) > 1:
                together = f" (parts {', '.join(r['parts'])} together)"
        command = f"`{r['command']}`, " if "command" in r else "the first full run, "
        lines.append(
            f"- {part}: {command}{r.get('date', '-')}, {r['wall_time_s'] / 60:.1f} min"
            f"{together}, 1-min load average {_load(r['load_average_start']):.1f} at the "
            f"start and {_load(r['load_average_end']):.1f} at the end"
        )
    return [*lines, ""]


def markdown(report: dict) -> str:
    v = report["versions"]
    lines = [
        "# rtla and its peers (issue 11)",
        "",
        "Command: `python benchmarks/bench_peers.py`"
        + (" --quick (smoke run)" if report["quick"] else "")
        + f"; {report['machine']}, one BLAS thread; "
        + ("the first run's " if len(report.get("runs") or []) > 1 else "")
        + f"wall time {report['wall_time_s'] / 60:.1f} min; "
        f"1-min load average {report['load_average_start'][0]:.1f} at the start and "
        f"{report['load_average_end'][0]:.1f} at the end (a shared machine: absolute times "
        "are inflated, ratios within one table were measured side by side).",
        "",
        "1-min load average after each part: "
        + "; ".join(f"{k.split(':')[0]} {v:.1f}" for k, v in report.get("load_by_part", {}).items())
        + ".",
        "",
        "Versions: "
        + ", ".join(f"{k} {val}" if val else f"{k} not installed" for k, val in v.items())
        + ".",
        "",
    ]
    lines += _runs_lines(report)
    if "solve_overhead" in report:
        lines += overhead_lines(report["solve_overhead"])
    if "optimisers" in report:
        lines += optimiser_lines(report["optimisers"])
    if "spatial" in report:
        lines += spatial_lines(report["spatial"])
    if "from_scratch" in report:
        lines += scratch_lines(report["from_scratch"])
    if "cost_scaling" in report:
        lines += scaling_lines(report)
    return "\n".join(lines) + "\n"


def figures(report: dict, folder: Path) -> list[Path]:
    """The log-log scaling plots (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    if "cost_scaling" in report:
        cost = report["cost_scaling"]
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
        for ax, key, label in zip(
            axes,
            ("joints", "basis", "batch"),
            ("joints N (B = 5)", "basis functions B (6 joints)", "batch size (6 joints)"),
            strict=True,
        ):
            x = [float(k) for k in cost[key]]
            ax.loglog(x, [_num(v) for v in cost[key].values()], "o-")
            ax.set_xlabel(label)
            ax.grid(True, which="both", alpha=0.3)
        axes[0].set_ylabel("cost evaluations / s")
        fig.tight_layout()
        path = folder / "peers_cost_scaling.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
        joints = [float(k) for k in report["solve_scaling"]]
        for key, label in (("rtla_solve_s", "rtla.solve"), ("minimal_pibb_s", "minimal PI^BB")):
            axes[0].loglog(
                joints, [_num(r[key]) for r in report["solve_scaling"].values()], "o-", label=label
            )
        axes[0].set_xlabel("joints N")
        axes[0].set_ylabel("one solve, 100 updates (s)")
        axes[0].legend()
        b = report["babbling"]
        good = {k: r for k, r in b["workers"].items() if "error" not in r}
        axes[1].bar(range(len(good)), [r["goals_per_s"] for r in good.values()])
        axes[1].set_xticks(
            range(len(good)), [k.split(" (")[0] for k in good], rotation=20, fontsize=7
        )
        axes[1].set_yscale("log")
        axes[1].set_ylabel("babbled goals / s")
        curve = b["learning_curve"]
        n = [r["babbled_goals"] for r in curve]
        axes[2].loglog(n, [r["fit_s"] for r in curve], "o-", label="fitting time (s)")
        axes[2].set_xlabel("babbled goals")
        twin = axes[2].twinx()
        twin.semilogx(
            n,
            [100 * r["one_shot_success_rate"] for r in curve],
            "s--",
            color="C1",
            label="one-shot within R_c (%)",
        )
        twin.set_ylabel("one-shot within R_c (%)")
        axes[2].set_ylabel("fitting time (s)")
        for ax in axes:
            ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        path = folder / "peers_solve_babble_scaling.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
