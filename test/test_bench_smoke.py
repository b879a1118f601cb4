"""Smoke run of the benchmark suite (``python -m bench.run --quick``): it runs end to end
and writes every part to its JSON file. The figures themselves are not checked here
(benchmarks are not tests); bench/RESULTS.md has a full run."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench.sections import SECTIONS

REPO = Path(__file__).resolve().parent.parent
PARTS = tuple(SECTIONS)  # the one list of the parts


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.timeout(300)
def test_quick_benchmark_writes_every_part(tmp_path):
    out = tmp_path / "results.json"
    # ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE come from conftest.py (this test
    # run's own domain); bench.run passes them on to every process it starts.
    proc = subprocess.run([sys.executable, "-m", "bench.run", "--quick", "--output", str(out)],
                          cwd=REPO, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = json.loads(out.read_text())

    assert set(("meta", "table") + PARTS) <= set(results)
    assert results["meta"]["quick"] is True
    for part in PARTS:
        assert "error" not in results[part], f"{part}: {results[part].get('error')}"
    assert results["table"] and all(
        set(row) == {"what", "figure", "baseline", "ratio", "target", "met"} for row in results["table"])

    step = results["step"]
    assert step["us_per_step"]["twor_sim"]["median"] > 0
    assert step["trajectory_check"]["same_arm"]
    assert results["batch"]["by_n_arms"]["100000"]["arm_steps_per_s"] > 0
    for part in (name for name, section in SECTIONS.items() if section.ros):
        assert "skipped" in results[part] or len(results[part]) > 2, part
    if "cpu_floor" in results["node_cpu"]:  # the floors are measured in the same run
        assert results["node_cpu"]["cpu_floor"]["cpu_percent"] > 0
        assert results["fast"]["floor"]["sim_seconds_per_wall_second"] > 0
        assert results["lockstep"]["floor_two_processes"]["round_trips_per_s"] > 0
        assert results["node_cpu"]["cpu_strict_floor"]["cpu_percent"] > 0
        assert results["node_cpu"]["cpu_physics_floor"]["cpu_percent"] > 0
        assert results["lockstep"]["floor_one_process"]["round_trips_per_s"] > 0
        # every floor on both executors, in the same run
        assert results["node_cpu"]["cpu_floor_events"]["cpu_percent"] > 0
        assert results["node_cpu"]["cpu_physics_floor_events"]["cpu_percent"] > 0  # (_single: not --quick)
        assert results["fast"]["floor_events"]["sim_seconds_per_wall_second"] > 0
        assert results["lockstep"]["floor_two_processes_events"]["round_trips_per_s"] > 0
        assert results["fast"]["events"]["sim_seconds_per_wall_second"] > 0
        assert results["node_cpu"]["simulator_node_events"]["cpu_percent"] > 0
        assert results["controllers"]["echo"]["answerer_us_per_answer"] > 0
    for mode in results["fleet"].get("modes", {}):
        assert results["fleet"][mode]["runs"], mode


def test_a_results_run_replaces_only_the_head_of_results_md(tmp_path):
    """``--results-md`` rewrites the run's table and keeps every ``## `` section after it."""
    from bench.run import with_kept_sections

    md = tmp_path / "RESULTS.md"
    md.write_text("# old head\n\n| old | table |\n\n## Written by hand\n\nkept.\n\n## Another\n\nkept too.\n")
    out = with_kept_sections("# new head\n\n| new | table |\n", md)
    assert out == "# new head\n\n| new | table |\n\n## Written by hand\n\nkept.\n\n## Another\n\nkept too.\n"
    assert with_kept_sections("# head\n", tmp_path / "none.md") == "# head\n"
