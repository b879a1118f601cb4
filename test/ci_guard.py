"""Under ``CI=true`` no required test skips: a skip there (a missing module, browser, tool,
ROS overlay, root) is a failure, naming what was missing. The one exception is a skip that
says where the test *is* run in the same CI run, or why this run had nothing to test
(:func:`honest_skip`). Loaded by test/conftest.py
(``pytest_plugins``); ``-p ci_guard`` elsewhere.
"""

from __future__ import annotations

import os
from typing import NoReturn

import pytest

__all__ = ["HonestSkip", "honest_skip", "in_ci"]


class HonestSkip(pytest.skip.Exception):
    """A skip that ``CI=true`` accepts (:func:`honest_skip`)."""

    __test__ = False  # (not a test class)


def honest_skip(reason: str) -> NoReturn:
    """Skip, also under ``CI=true``: ``reason`` must say where the same test runs in the
    same run, or why this run had nothing to test."""
    raise HonestSkip(reason)


def in_ci() -> bool:
    return os.environ.get("CI") == "true"


def _reason(longrepr) -> str:
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


def _failure(what: str, longrepr) -> str:
    return (f"CI=true: {what} may not skip ({_reason(longrepr)}); install what it needs "
            "(.ci/run), or skip with ci_guard.honest_skip saying where it runs")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if not (in_ci() and report.skipped) or hasattr(report, "wasxfail"):
        return
    if call.excinfo is not None and call.excinfo.errisinstance(HonestSkip):
        return
    report.outcome = "failed"
    report.longrepr = _failure(f"{item.nodeid}", report.longrepr)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if in_ci() and report.outcome == "skipped":  # a module-level importorskip
        report.outcome = "failed"
        report.longrepr = _failure(f"the tests of {collector.nodeid}", report.longrepr)
