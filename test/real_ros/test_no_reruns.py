"""No test passes by being run again (issue 35): no ``flaky``/``reruns`` marker under test/ and no
rerun plugin in the requirements. A test that races waits for the condition it relies on."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
MARKERS = ("mark." + "flaky", "reruns" + "=")  # (split: this file does not match itself)


def test_no_test_is_marked_to_rerun_and_no_rerun_plugin_is_required():
    marked = [f"{p.relative_to(REPO)}:{i}" for p in sorted((REPO / "test").rglob("*.py"))
              for i, line in enumerate(p.read_text().splitlines(), 1) if any(m in line for m in MARKERS)]
    assert marked == []
    for req in sorted(REPO.glob("**/requirements*.txt")):
        if ".venv" not in req.parts:
            assert "rerunfailures" not in req.read_text(), req
