"""Serving the browser view, without ROS: :func:`serve` checks the address, imports viser (only
here: the package works without it) and starts the server quietly. A problem raises
:class:`~twor_sim.validation.InvalidValue` naming ``host`` or ``port``, or :class:`ServeError`,
before anything is served.
"""

from __future__ import annotations

import contextlib
import io
import logging
import socket
import threading

from ..validation import InvalidValue

__all__ = ["ServeError", "check_bindable", "import_viser", "serve", "stop", "page_url"]


class ServeError(ValueError):
    """The page cannot be served (viser missing, the port not usable); the message says why."""


class _QuietProbes(logging.Filter):
    """Drops two websockets errors (with their tracebacks) that are no error of the page:
    "opening handshake failed", a TCP connection that closes without a request (a port probe,
    a health check); and "connection handler failed" of a page that connected while viser was
    still building its server (viser 1.1.1 serves before it sets the attributes its connection
    handler reads: AttributeError "... partially constructed ..."). That page's client
    reconnects (a reopened tab does so the moment the viewer is back); seen under a CPU hog."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if message == "connection handler failed" and record.exc_info:
            error = record.exc_info[1]
            return not (isinstance(error, AttributeError) and "partially constructed" in str(error))
        return "opening handshake failed" not in message


_QUIET_PROBES = _QuietProbes()


def check_bindable(host: str) -> None:
    """Raise :class:`InvalidValue` (field ``host``) unless this machine can serve on ``host``.

    >>> check_bindable("127.0.0.1")
    """
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
        with socket.socket(infos[0][0], socket.SOCK_STREAM) as s:
            s.bind(infos[0][4])
    except OSError as e:
        raise InvalidValue("host", f"must be an address of this machine (got '{host}': {e.strerror or e})"
                           ) from None


def import_viser():
    """The viser module; :class:`ServeError` (saying how to install it) where it is missing."""
    try:
        import viser
    except ImportError as e:
        raise ServeError(f"the viewer needs the viser package (pip install viser): {e}") from None
    return viser


def serve(host: str, port: int):
    """A started ``viser.ViserServer`` on ``host``, ``port`` (0: any free port; if taken,
    viser takes the next free one). ``host`` is checked first (:func:`check_bindable`): on
    an address not of this machine viser would retry port after port for ever. Raises
    :class:`ServeError` (viser missing, or the server failed to start) or
    :class:`~twor_sim.validation.InvalidValue` (``host``)."""
    viser = import_viser()
    logging.getLogger("websockets.server").addFilter(_QUIET_PROBES)
    check_bindable(host)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner
            return viser.ViserServer(host=host, port=port, verbose=False)
    except (OSError, RuntimeError) as e:
        raise ServeError(f"cannot serve the page on host '{host}', port {port}: {e}") from None


#: Wall seconds a stop waits for viser's server to stop.
STOP_TIMEOUT = 2.0


def stop(server, timeout: float = STOP_TIMEOUT) -> None:
    """Stop ``server`` quietly (viser prints "Server stopped"), waiting at most ``timeout``:
    with a page in the middle of connecting, viser's stop can wait for the websocket
    handshake (seen under a CPU hog), and a process's stop must stay bounded (viser's
    threads touch no ROS; the process ends after its nodes)."""
    with contextlib.redirect_stdout(io.StringIO()):
        stopper = threading.Thread(target=server.stop, name="viser_stop", daemon=True)
        stopper.start()
        stopper.join(timeout)


def page_url(host: str, port: int) -> str:
    """The URL to open for a page served on ``host``, ``port`` (every interface: loopback's).

    >>> page_url("0.0.0.0", 8080), page_url("::1", 8081), page_url("localhost", 80)
    ('http://127.0.0.1:8080/', 'http://[::1]:8081/', 'http://localhost:80/')
    """
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else (f"[{host}]" if ":" in host else host)
    return f"http://{shown}:{port}/"
