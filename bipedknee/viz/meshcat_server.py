"""Meshcat servers for the replay: started on 127.0.0.1 only, checked, and stopped.

meshcat 0.3.2's own launcher serves HTTP on every interface and ``Visualizer.close()`` is broken;
this module starts the ZMQ-WebSocket bridge as a subprocess bound to 127.0.0.1, reads its
addresses, checks that a given server answers (meshcat would hang), and terminates it. The server
also ends by itself once the process that started it is gone (killed, even with SIGKILL): a
watchdog thread in it checks its parent pid (:mod:`bipedknee._lifetime`). Linux's parent-death
signal is not used there: it fires when the starting *thread* ends, and a server started from a
short-lived thread must outlive it.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import select
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from typing import TYPE_CHECKING

import numpy as np

from .. import _lifetime
from ..exceptions import InvalidInput, ReplayError

if TYPE_CHECKING:  # pragma: no cover
    import meshcat

#: Seconds to wait for a Meshcat server to start or answer.
SERVER_TIMEOUT = 30.0

#: The first HTTP port a server started without a port tries: meshcat's bridge takes the first
#: free port from its ``DEFAULT_FILESERVER_PORT`` upward (``meshcat.servers.zmqserver``, not
#: imported here: it loads tornado).
FIRST_PORT = 7000


def close_viewer(vis: meshcat.Visualizer) -> None:
    """Stop the Meshcat server started for a Visualizer and close its connection.

    ``Visualizer.close()`` is broken in meshcat 0.3.2; this terminates ``vis.window.server_proc``
    (if bipedknee or meshcat started one) and closes the ZMQ socket. Calling it twice is harmless.
    """
    window = getattr(vis, "window", None)
    proc = getattr(window, "server_proc", None)
    if proc is not None:
        terminate(proc)
    sock = getattr(window, "zmq_socket", None)
    if sock is not None and not sock.closed:
        sock.close(linger=0)


def check_server_arguments(zmq_url, port) -> None:
    if port is None:
        return
    if isinstance(port, bool) or not isinstance(port, (int, np.integer)) or not 1 <= port <= 65535:
        raise InvalidInput("port", port, "an integer in 1-65535")
    if zmq_url is not None:
        raise InvalidInput("port", port, "None when zmq_url names a running server")
    check_port_free(int(port))


def check_port_free(port: int) -> None:
    """Raise ReplayError if ``127.0.0.1:port`` cannot be bound (as the server will bind it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as tornado does
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as exc:
            raise ReplayError(
                f"port {port} on 127.0.0.1 is already in use ({exc.strerror or exc}); "
                "choose another --port or leave it out to take a free one",
                port=port,
            ) from exc


_SERVER_CODE = """
import importlib.util
import sys

# end with the process that started this server, however it ends (bipedknee._lifetime, loaded
# by file path: importing the package would cost a second)
spec = importlib.util.spec_from_file_location("_bipedknee_lifetime", sys.argv[3])
lifetime = importlib.util.module_from_spec(spec)
spec.loader.exec_module(lifetime)
lifetime.end_with_parent(int(sys.argv[2]), death_signal=False)

from meshcat.servers.zmqserver import ZMQWebSocketBridge

class LocalBridge(ZMQWebSocketBridge):
    # meshcat's bridge serves HTTP on every interface; serve on 127.0.0.1 only
    def make_app(self):
        app = super().make_app()
        listen = app.listen
        app.listen = lambda port, **kw: listen(port, address="127.0.0.1", **kw)
        return app

port = None if sys.argv[1] == "auto" else int(sys.argv[1])
bridge = LocalBridge(host="127.0.0.1", port=port)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""


def import_meshcat():
    try:
        with warnings.catch_warnings():  # meshcat 0.3.2 imports a deprecated pyzmq module
            warnings.filterwarnings("ignore", category=DeprecationWarning, module="meshcat")
            warnings.filterwarnings("ignore", message=".*zmq.eventloop.ioloop.*")
            import meshcat
            import meshcat.animation  # noqa: F401
            import meshcat.geometry  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            "bipedknee's replay needs meshcat: pip install meshcat (or pip install bipedknee)"
        ) from exc
    return meshcat


def connect(zmq_url: str | None, port: int | None, announce: bool = True):
    """A Visualizer on a running server (``zmq_url``) or on a new local server."""
    meshcat = import_meshcat()
    if zmq_url is not None:
        _check_answers(zmq_url)
        return meshcat.Visualizer(zmq_url=zmq_url)
    proc, zmq_url, web_url = _start_server(port)
    try:
        if announce:  # meshcat prints the URL
            vis = meshcat.Visualizer(zmq_url=zmq_url)
        else:
            with contextlib.redirect_stdout(io.StringIO()):
                vis = meshcat.Visualizer(zmq_url=zmq_url)
    except BaseException:
        terminate(proc)
        raise
    vis.window.server_proc = proc
    vis.window.web_url = web_url
    return vis


def _start_server(port: int | None) -> tuple[subprocess.Popen, str, str]:
    """Start a Meshcat server subprocess on 127.0.0.1 and read its addresses."""
    with tempfile.TemporaryFile() as errors:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-u",
                "-c",
                _SERVER_CODE,
                "auto" if port is None else str(port),
                str(os.getpid()),
                _lifetime.__file__,
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=errors,
            start_new_session=True,  # Ctrl-C in a notebook does not kill it; close_viewer does
        )
        atexit.register(terminate, proc)
        try:
            lines = _read_addresses(proc)
        except BaseException as exc:
            terminate(proc)
            if isinstance(exc, TimeoutError):
                raise ReplayError(
                    f"the Meshcat server did not start within {SERVER_TIMEOUT:g} s", port=port
                ) from None
            if isinstance(exc, EOFError):
                raise ReplayError(_server_failure(proc, errors, port), port=port) from None
            raise
    return proc, lines["zmq_url"], lines["web_url"]


def _read_addresses(proc: subprocess.Popen) -> dict[str, str]:
    """The ``zmq_url=`` and ``web_url=`` lines the server prints.

    Raises:
        TimeoutError: Not within SERVER_TIMEOUT.
        EOFError: The server closed its output (it exited).
    """
    fd = proc.stdout.fileno()
    buffer = b""
    lines: dict[str, str] = {}
    deadline = time.monotonic() + SERVER_TIMEOUT
    while not {"zmq_url", "web_url"} <= lines.keys():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError
        ready, _, _ = select.select([fd], [], [], remaining)
        if not ready:
            continue
        chunk = os.read(fd, 4096)
        if not chunk:
            raise EOFError
        buffer += chunk
        *complete, buffer = buffer.split(b"\n")
        for line in complete:
            key, _, value = line.decode("utf-8", "replace").strip().partition("=")
            if value:
                lines[key] = value
    return lines


def _server_failure(proc: subprocess.Popen, errors, port: int | None) -> str:
    errors.seek(0)
    tail = errors.read().decode("utf-8", "replace").strip().splitlines()[-2:]
    where = f" on port {port}" if port is not None else ""
    return f"the Meshcat server{where} exited with code {proc.returncode}: " + " | ".join(tail)


def _check_answers(zmq_url: str) -> None:
    """Raise ReplayError unless a Meshcat server answers at ``zmq_url`` (meshcat would hang)."""
    import zmq

    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, int(1000 * min(SERVER_TIMEOUT, 5.0)))
    try:
        sock.connect(zmq_url)
        sock.send(b"url")
        sock.recv()
    except zmq.ZMQError as exc:
        raise ReplayError(f"no Meshcat server answers at {zmq_url} ({exc})", url=zmq_url) from exc
    finally:
        sock.close()


def terminate(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if proc.stdout is not None and not proc.stdout.closed:
        proc.stdout.close()
