"""The summary table of a run: one row function per part (each takes the part's results and
a :class:`Rows` to add to), and the table as text and as Markdown. Which function belongs
to which part is said once, in :data:`bench.sections.SECTIONS`."""

from __future__ import annotations

import math
import sys

COLUMNS = ("what", "figure", "baseline", "ratio", "target", "met")


def _f(x, fmt="{:.3g}") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return fmt.format(x)


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else float("nan")


class Rows(list):
    """The table's rows, each a dict of :data:`COLUMNS`."""

    def row(self, what, figure, baseline="—", ratio="—", target="—", met=None) -> None:
        self.append({"what": what, "figure": figure, "baseline": baseline, "ratio": ratio,
                     "target": target, "met": "—" if met is None else ("yes" if met else "NO")})

    def skipped(self, what: str, sec: dict) -> None:
        self.row(what, "skipped: " + sec.get("skipped", "failed: " + sec.get("error", "?").splitlines()[0]))


def step_rows(s: dict, t: Rows) -> None:
    us = s["us_per_step"]
    twor = us["twor_sim"]["median"]
    base = []
    if "mujoco" in us:
        base.append(f"MuJoCo mj_step {us['mujoco']['median']:.2f} µs")
    if "pinocchio" in us:
        base.append(f"Pinocchio aba-RK4 {us['pinocchio']['median']:.2f} µs")
    ratio = s.get("ratio_vs_mujoco")
    t.row("RK4 step, one arm (µs)", f"{twor:.2f}", "; ".join(base) or "—",
          _f(ratio, "{:.2f}× MuJoCo"), "≤ 0.75× MuJoCo", None if ratio is None else ratio <= 0.75)
    if "pinocchio" in us:
        t.row("  vs Pinocchio aba-RK4", f"{twor:.2f}", f"{us['pinocchio']['median']:.2f} µs",
              _f(s.get("ratio_vs_pinocchio"), "{:.2f}×"))
    if "mujoco_nstep" in us:
        t.row("  vs MuJoCo mj_step(nstep) C loop", f"{twor:.2f}", f"{us['mujoco_nstep']['median']:.2f} µs",
              _f(s.get("ratio_vs_mujoco_nstep"), "{:.2f}×"))
    tc = s["trajectory_check"]
    devs = [f"{k} {v['position_rad']:.1e} rad" for k, v in tc.items() if isinstance(v, dict)]
    t.row("  same arm? max |Δθ| over 1 s", ", ".join(devs) or "—", "twor_sim RK4", "—",
          f"≤ {tc['tolerance']:.0e} rad", tc["same_arm"])
    for name, label in (("simulator_step_1000", "Simulator.step(1000), per step (µs)"),
                        ("simulator_step_1", "Simulator.step(1), per call (µs)")):
        v = us[name]["median"]
        t.row(label, f"{v:.2f}", f"raw RK4 step {twor:.2f} µs", f"{v / twor:.2f}×")


def batch_rows(b: dict, t: Rows) -> None:
    single = b["single_arm_loop_arm_steps_per_s"]
    for n, v in b["by_n_arms"].items():
        target = "≥ 2e6 arm-steps/s" if n == "100000" else "—"
        met = v["arm_steps_per_s"] >= 2e6 if n == "100000" else None
        t.row(f"batch RK4, N = {int(n):,} (arm-steps/s)", f"{v['arm_steps_per_s']:.3g}",
              f"single-arm loop {single:.3g}", f"{v['ratio_vs_single_arm_loop']:.3g}×", target, met)


def gym_rows(g: dict, t: Rows) -> None:
    rates = g["rates"]
    base = rates.get("Reacher-v5", {}).get("env_steps_per_s")
    shown = f"Reacher-v5 {base:.3g}" if base else "Reacher-v5 —"
    for name, v in rates.items():
        if name == "Reacher-v5":
            continue
        r = v["ratio_vs_reacher_v5"]
        target, met = "—", None
        if name == "twor_sim Reach-v0":
            target, met = "≥ Reacher-v5", None if r is None else r >= 1.0
        elif name.startswith("twor_sim Reach-v0 vector N=65536") and "imperfect" not in name:
            target, met = "≥ 1e6 env-steps/s", v["env_steps_per_s"] >= 1e6
        t.row(f"{name} (env-steps/s)", f"{v['env_steps_per_s']:.3g}", shown, _f(r, "{:.3g}×"), target, met)
    if base:
        t.row("Reacher-v5 (env-steps/s)", f"{base:.3g}", "—")


def node_cpu_rows(c: dict, t: Rows) -> None:
    sim, naive = c["simulator_node"]["cpu_percent"], c["naive_node"]["cpu_percent"]
    ratio = c["ratio_vs_naive"]
    wakes = c["simulator_node"].get("wakeups_per_s")
    t.row("simulator_node CPU at defaults (% of a core)", f"{sim:.1f}", f"naive node {naive:.1f}",
          f"{ratio:.3f} (1/{1 / ratio:.1f})" if ratio > 0 else "0", "≤ 5 and ≤ 1/8 of naive",
          sim <= 5.0 and ratio <= 1 / 8)
    fr = c["ratio_vs_floor"]
    t.row("  vs CPU floor: rclpy timer node publishing a JointState, 100 Hz", f"{sim:.1f}",
          f"floor {c['cpu_floor']['cpu_percent']:.1f}", f"{fr:.2f}× floor", "—")
    if "cpu_strict_floor" in c:
        sr = c["ratio_vs_strict_floor"]
        t.row("  vs strict CPU floor: sleeping thread publishing, no executor", f"{sim:.1f}",
              f"floor {c['cpu_strict_floor']['cpu_percent']:.1f}", f"{sr:.2f}× floor", "≤ 1.25× floor",
              sr <= 1.25)
    if "cpu_floor_events" in c:
        fe = c["cpu_floor_events"]["cpu_percent"]
        t.row("  CPU floor on EventsExecutor: the same timer node", f"{fe:.1f}",
              f"SingleThreadedExecutor {c['cpu_floor']['cpu_percent']:.1f}",
              f"{_ratio(fe, c['cpu_floor']['cpu_percent']):.2f}×", "reported")
    if "cpu_physics_floor" in c:
        pf = c["cpu_physics_floor"]["cpu_percent"]
        t.row("  physics floor: that thread also stepping each sample (10 RK4 steps)", f"{pf:.1f}",
              f"strict floor {c['cpu_strict_floor']['cpu_percent']:.1f}",
              f"{c['physics_floor_vs_strict_floor']:.2f}× floor", "—")
        for case, label in (("_single", "SingleThreadedExecutor"), ("_events", "EventsExecutor")):
            if f"cpu_physics_floor{case}" in c:
                t.row(f"  physics floor beside an idle {label}",
                      f"{c[f'cpu_physics_floor{case}']['cpu_percent']:.1f}",
                      f"strict floor {c['cpu_strict_floor']['cpu_percent']:.1f}",
                      f"{c[f'physics_floor{case}_vs_strict_floor']:.2f}× floor", "reported")
        target = "cpu_physics_floor_events" in c  # (issue 19's target, set with the executors' floors)
        r = c["ratio_vs_physics_floor"]
        t.row("  vs physics floor (what the node costs beyond publishing and physics)", f"{sim:.1f}",
              f"floor {pf:.1f}", f"{r:.2f}× floor", "≤ 1.15× floor" if target else "—",
              r <= 1.15 if target else None)
    ev = c.get("simulator_node_events")
    if ev is not None:
        r = ev["ratio_vs_physics_floor"]
        t.row("simulator_node on EventsExecutor (TWOR_SIM_EXECUTOR=events), CPU at defaults",
              f"{ev['cpu_percent']:.1f}",
              f"physics floor {c['cpu_physics_floor']['cpu_percent']:.1f}; "
              f"on SingleThreadedExecutor {sim:.1f}",
              f"{r:.2f}× floor", "≤ 1.15× floor", r <= 1.15)
        t.row("  vs physics floor beside an idle EventsExecutor", f"{ev['cpu_percent']:.1f}",
              f"floor {c['cpu_physics_floor_events']['cpu_percent']:.1f}",
              f"{ev['ratio_vs_physics_floor_events']:.2f}× floor", "reported")
    if "ratio_vs_physics_floor_single" in c.get("simulator_node", {}):
        t.row("  simulator_node (SingleThreadedExecutor) vs physics floor beside an idle one", f"{sim:.1f}",
              f"floor {c['cpu_physics_floor_single']['cpu_percent']:.1f}",
              f"{c['simulator_node']['ratio_vs_physics_floor_single']:.2f}× floor", "reported")
    if wakes is not None:
        floor_w = [r["wakeups_per_s"] for r in c.get("cpu_strict_floor", {}).get("runs", [])]
        by = ", ".join(f"{k} {v:g}" for k, v in sorted(c["simulator_node"]["wakeups_per_s_by_thread"].items(),
                                                       key=lambda kv: -kv[1]))
        t.row("  thread wake-ups per s (simulator_node)", f"{wakes:.0f} ({by})",
              f"strict floor {sum(floor_w) / len(floor_w):.0f}" if floor_w else "—")


def realtime_rows(rt: dict, t: Rows) -> None:
    t.row("real time, 10 kHz physics / 1 kHz pub: sim/wall", f"{rt['sim_per_wall']:.5f}", "wall clock",
          "—", "1.000 ± 0.001", abs(rt["sim_per_wall"] - 1.0) <= 0.001)
    p99 = rt["interval_ms"]["p99"]
    floor = rt["timer_floor"]["interval_ms"]["p99"]
    t.row("  p99 interval between messages, received (ms)", f"{p99:.3f}",
          f"bare 1 kHz sleep loop p99 {floor:.3f}", f"{p99 / floor:.2f}×", "≤ 1.1", p99 <= 1.1)
    t.row("  p99 interval, at the publisher (ms)", f"{rt['interval_ms_source']['p99']:.3f}",
          f"p50 {rt['interval_ms_source']['p50']:.3f}, max {rt['interval_ms_source']['max']:.2f}")


_FAST_FLOORS = (("floor", "no executor"), ("floor_single", "beside a SingleThreadedExecutor"),
                ("floor_events", "beside an EventsExecutor"))


def fast_rows(f: dict, t: Rows) -> None:
    v = f["sim_seconds_per_wall_second"]
    t.row("fast mode (rtf 0, /clock): sim s per wall s", f"{v:.1f}", "real time 1.0", f"{v:.1f}×", "≥ 100",
          v >= 100)
    cases = ((f, "best-effort subscriber"),
             (f.get("events"), "best-effort subscriber, node on EventsExecutor"),
             (f.get("subscriber_attached"), "reliable subscriber attached"),
             (f.get("subscriber_attached_events"), "reliable subscriber attached, node on EventsExecutor"))
    for case, label in cases:
        if case is None:
            continue
        fr, fl = case["ratio_vs_floor"], case["floor"]
        floors = [(k, lab) for k, lab in _FAST_FLOORS if f"ratio_vs_{k}" in case]
        if floors:
            shown = "; ".join(f"{lab.removeprefix('beside an ').removeprefix('beside a ')} "
                              f"{case[k]['sim_seconds_per_wall_second']:.1f}" for k, lab in floors)
            t.row(f"  vs the faster fast-mode floor (step + publish back to back), {label}",
                  f"{case['sim_seconds_per_wall_second']:.1f}", f"floors: {shown}", f"{fr:.2f}× floor",
                  "≥ 0.9× floor", fr >= 0.9)
        else:  # (a results file from before the executors' floors)
            t.row(f"  vs fast-mode floor (step + publish back to back, one thread), {label}",
                  f"{case['sim_seconds_per_wall_second']:.1f}",
                  f"floor {fl['sim_seconds_per_wall_second']:.1f}", f"{fr:.2f}× floor", "≥ 0.9× floor",
                  fr >= 0.9)
        if "cpu_ratio_vs_floor" in case:
            best = case.get("faster_floor", ["floor"])
            ref = case[best[0]] if best[0] in case else fl
            t.row("    CPU per simulated second (ms)", f"{case['cpu_ms_per_sim_second']:.1f}",
                  f"faster floor {ref['cpu_ms_per_sim_second']:.1f}",
                  f"{case['cpu_ratio_vs_floor']:.2f} (floor / node)", "reported")


def latency_rows(la: dict, t: Rows) -> None:
    for label in ("defaults", "publish_1kHz"):
        v = la[label]
        a, re_ = v["applied_ms"], v["reaction_ms"]
        pub = 1000.0 / v["params"].get("publish_rate", 100.0)
        t.row(f"closed loop, {label}: state published → applied (ms)",
              f"p50 {a['p50']:.2f}, p99 {a['p99']:.2f}", f"publish period {pub:g}", f"{a['p50'] / pub:.2f}×",
              "reported")
        t.row("  state published → command published (ms)", f"p50 {re_['p50']:.2f}, p99 {re_['p99']:.2f}",
              f"{v['commands']} commands, {v['superseded_commands']} superseded", "—", "reported")


def memory_rows(m: dict, t: Rows) -> None:
    for name in ("simulator_node", "gravity_compensation_node"):
        v = m[name]
        t.row(f"RSS {name}, {m['end_at_s'] / 60:.3g} min vs {m['reference_at_s'] / 60:.2g} min fast (MiB)",
              f"{v['rss_end_mib']:.1f}", f"{v['rss_ref_mib']:.1f}", f"{v['growth_percent']:+.2f}%",
              "within 5%", abs(v["growth_percent"]) <= 5.0)


#: The ping-pong floors of the lockstep part, as the table names them.
PINGPONG_FLOORS = (
    ("floor_two_processes", "two processes, SingleThreadedExecutor"),
    ("floor_two_processes_events", "two processes, EventsExecutor"),
    ("floor_one_process", "one process, SingleThreadedExecutor"),
    ("floor_one_process_events", "one process, EventsExecutor"),
    ("floor_answer_path", "two processes, each on a subscription thread"),
    ("floor_answer_path_physics", "two processes, each on a subscription thread, the pinging side stepping "
                                  "the sample's physics"),
)
_EXECUTOR = {"floor_two_processes": "SingleThreadedExecutor", "floor_two_processes_events": "EventsExecutor",
             "floor_one_process": "SingleThreadedExecutor", "floor_one_process_events": "EventsExecutor"}


def lockstep_rows(ls: dict, t: Rows) -> None:
    for key, label in PINGPONG_FLOORS:
        if key not in ls:
            continue
        fl = ls[key]
        t.row(f"ping-pong, {label}: round trips per wall s", f"{fl['round_trips_per_s']:.0f}",
              f"= {fl['sim_seconds_per_wall_second']:.2f} sim s/wall s at 100 Hz", "—", "reported")
    lk = ls["lockstep"]
    for key, label, target, single_target in (
            ("two_processes", "controller out of process", 1.0, 2.0),
            ("two_processes_events", "controller out of process, both nodes on EventsExecutor", 1.0, 2.0),
            ("one_process", "controller in process", 0.9, None)):
        if key not in lk:
            continue
        v = lk[key]
        sim = v["sim_seconds_per_wall_second"]
        floors = [k for k in _EXECUTOR if f"ratio_vs_{k}" in v]
        if not floors:  # (a results file from before both executors were measured)
            floors = ["floor_two_processes" if key.startswith("two") else "floor_one_process"]
            v = {**v, f"ratio_vs_{floors[0]}": v["ratio_vs_floor"]}
        shown = ", ".join(f"{_EXECUTOR[k].removesuffix('Executor')} "
                          f"{ls[k]['sim_seconds_per_wall_second']:.2f}" for k in floors)
        t.row(f"lockstep loop (rtf 0), {label}: sim s per wall s", f"{sim:.2f}",
              f"faster ping-pong floor ({shown})", f"{v['ratio_vs_floor']:.2f}× floor",
              f"≥ {target}× the faster floor", v["ratio_vs_floor"] >= target)
        for k in floors:
            single = _EXECUTOR[k] == "SingleThreadedExecutor"
            goal = single_target if single else None
            t.row(f"  vs the {_EXECUTOR[k]} ping-pong floor", f"{sim:.2f}",
                  f"floor {ls[k]['sim_seconds_per_wall_second']:.2f}", f"{v[f'ratio_vs_{k}']:.2f}× floor",
                  f"≥ {goal}× floor" if goal else "reported",
                  v[f"ratio_vs_{k}"] >= goal if goal else None)
        if "ratio_vs_floor_answer_path" in v or "ratio_vs_answer_path_floor" in v:
            r = v.get("ratio_vs_floor_answer_path", v.get("ratio_vs_answer_path_floor"))
            t.row("  vs ping-pong on subscription threads (the least this design can do)", f"{sim:.2f}",
                  f"floor {ls['floor_answer_path']['sim_seconds_per_wall_second']:.2f}", f"{r:.2f}× floor",
                  "reported")
        if "ratio_vs_floor_answer_path_physics" in v:
            t.row("  vs that ping-pong with the sample's physics (the least this loop can do)", f"{sim:.2f}",
                  f"floor {ls['floor_answer_path_physics']['sim_seconds_per_wall_second']:.2f}",
                  f"{v['ratio_vs_floor_answer_path_physics']:.2f}× floor", "reported")


def controllers_rows(c: dict, t: Rows) -> None:
    echo = c["echo"]
    t.row("echo node (fixed answer): CPU per answer (µs)", f"{echo['answerer_us_per_answer']:.0f}",
          f"{echo['round_trips_per_s']:.0f} round trips/s", "—", "reported")
    for name in ("gravity_compensation", "computed_torque"):
        v = c[name]
        t.row(f"  {name}: CPU per answer (µs)", f"{v['answerer_us_per_answer']:.0f}",
              f"echo {echo['answerer_us_per_answer']:.0f} µs; {v['round_trips_per_s']:.0f} round trips/s",
              f"{v['ratio_vs_echo']:.2f}× echo", "reported")


def fleet_rows(fl: dict, t: Rows) -> None:
    for mode in fl["modes"]:
        m = fl.get(mode, {})
        if "largest_n_kept" not in m:
            continue
        n = m["largest_n_kept"]
        tried = ", ".join(f"{k}{'✔' if v['ok'] else '✘'}" for k, v in m["runs"].items())
        best = m["runs"].get(str(n), {})
        cpu = best.get("cpu_percent_of_one_core")
        t.row(f"fleet, {mode.replace('_', ' ')}: most arms in real time, all held", str(n),
              f"tried {tried}" + (f"; CPU {cpu:.0f}% of a core at {n}" if cpu is not None else ""),
              "—", "≥ 16 arms", n >= 16)


def print_table(rows: list, file=sys.stdout) -> None:
    widths = {c: max(len(c), *(len(str(r[c])) for r in rows)) for c in COLUMNS}
    print("  ".join(c.ljust(widths[c]) for c in COLUMNS), file=file)
    print("  ".join("-" * widths[c] for c in COLUMNS), file=file)
    for r in rows:
        print("  ".join(str(r[c]).ljust(widths[c]) for c in COLUMNS), file=file)


def markdown_table(rows: list) -> str:
    out = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        out.append("| " + " | ".join(str(r[c]).replace("|", "\\|") for c in COLUMNS) + " |")
    return "\n".join(out)
