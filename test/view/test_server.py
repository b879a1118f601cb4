"""The viewer's server logs: which websockets errors :func:`twor_sim.view.server.serve`
keeps quiet (they are no error of the page), against the errors viser really raises."""

import logging
import sys

import pytest

viser = pytest.importorskip("viser")

from twor_sim.view.server import _QUIET_PROBES  # noqa: E402


def _record(message: str, error: BaseException | None = None) -> logging.LogRecord:
    exc_info = (type(error), error, error.__traceback__) if error is not None else None
    return logging.LogRecord("websockets.server", logging.ERROR, __file__, 1, message, None, exc_info)


def _raised(fn) -> BaseException:
    try:
        fn()
    except Exception:
        return sys.exc_info()[1]
    raise AssertionError("did not raise")


def test_a_page_that_connects_while_viser_builds_its_server_is_not_an_error():
    """viser serves before its server is built: the connection handler's AttributeError
    (its own "partially constructed" shim, raised here for real) is dropped; the page's
    client reconnects."""
    half_built = viser.ViserServer.__new__(viser.ViserServer)
    error = _raised(lambda: half_built._event_loop)
    assert not _QUIET_PROBES.filter(_record("connection handler failed", error))


def test_other_handler_errors_and_other_messages_are_kept():
    assert _QUIET_PROBES.filter(_record("connection handler failed", _raised(lambda: {}["x"])))
    assert _QUIET_PROBES.filter(_record("connection handler failed", _raised(lambda: None.x)))
    assert _QUIET_PROBES.filter(_record("connection handler failed"))
    assert _QUIET_PROBES.filter(_record("server listening on 127.0.0.1:8080"))
    assert not _QUIET_PROBES.filter(_record("opening handshake failed", _raised(lambda: {}["x"])))
