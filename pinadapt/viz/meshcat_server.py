"""A meshcat server that listens on 127.0.0.1 only, run as a child process and always shut down.

meshcat's own launcher (``meshcat.Visualizer()`` without a URL) binds its ZMQ
socket to 127.0.0.1 but its web server (tornado's ``Application.listen(port)``)
to every interface, and it stops the child only in an ``atexit`` hook. Here
the child (``python -m pinadapt.viz.meshcat_server``) subclasses meshcat's
``ZMQWebSocketBridge`` so that both sockets bind to 127.0.0.1, and
:class:`LocalMeshcatServer` stops it when its ``with`` block ends, even on
error or Ctrl-C.

Ports: meshcat's defaults, ZMQ from 6000 and HTTP from 7000, taking the next
free port when one is in use.
"""

from __future__ import annotations

import contextlib
import io
import os
import selectors
import subprocess
import sys
import tempfile
import time
import warnings
from types import TracebackType
from typing import IO, Any

from pinadapt.errors import ViewerError

HOST = "127.0.0.1"

#: A request the child answers at once with the number of connected browser pages.
CLIENTS_COMMAND = b"pinadapt_clients"

#: How long to wait for the child to report its URLs [s].
START_TIMEOUT_S = 30.0

INSTALL_HINT = "meshcat is not installed: pip install meshcat (needed for --view and --record)"


def require_meshcat() -> Any:
    """Import meshcat (lazily: the CLI must start fast), or raise ViewerError with an install hint."""
    try:
        with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.visualizer  # imports IPython and PIL, which meshcat needs
    except ImportError as exc:
        raise ViewerError(f"{INSTALL_HINT} ({exc})") from None
    return meshcat


class LocalMeshcatServer:
    """Context manager: a meshcat server on 127.0.0.1 in a child process.

    Usage::

        with LocalMeshcatServer() as server:
            vis = server.visualizer()     # a meshcat.Visualizer connected to it
            ...                           # the browser URL is server.web_url

    Attributes:
        zmq_url: the ZMQ URL the client talks to (tcp://127.0.0.1:PORT).
        web_url: the page to open in a browser (http://127.0.0.1:PORT/static/).
        pid: the child's process id.
    """

    def __init__(self, *, start_timeout: float = START_TIMEOUT_S) -> None:
        self._timeout = start_timeout
        self._proc: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None
        self._clients: list[Any] = []
        self.zmq_url = ""
        self.web_url = ""
        self.pid = 0

    def __enter__(self) -> LocalMeshcatServer:
        require_meshcat()
        self._log = tempfile.TemporaryFile()
        self._proc = subprocess.Popen(
            [sys.executable, "-u", "-m", "pinadapt.viz.meshcat_server"],
            stdin=subprocess.PIPE,  # never written: the child exits when it closes (see _serve)
            stdout=subprocess.PIPE,
            stderr=self._log,
        )
        self.pid = self._proc.pid
        try:
            self.zmq_url, self.web_url = self._read_urls(self._proc)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def _read_urls(self, proc: subprocess.Popen[bytes]) -> tuple[str, str]:
        stdout = proc.stdout
        if stdout is None:  # pragma: no cover - Popen(stdout=PIPE) always sets it
            raise ViewerError("the meshcat server has no output pipe")
        urls: dict[str, str] = {}
        deadline = time.monotonic() + self._timeout
        with selectors.DefaultSelector() as sel:
            sel.register(stdout, selectors.EVENT_READ)
            while len(urls) < 2:
                left = deadline - time.monotonic()
                if left <= 0 or not sel.select(timeout=left):
                    raise ViewerError(f"the meshcat server did not start within {self._timeout:g} s")
                line = stdout.readline().decode("utf-8", "replace").strip()
                if not line:  # EOF: the child exited
                    raise ViewerError(f"the meshcat server exited at start: {self._log_tail()}")
                key, _, value = line.partition("=")
                if key in ("zmq_url", "web_url"):
                    urls[key] = value
        return urls["zmq_url"], urls["web_url"]

    def _log_tail(self) -> str:
        if self._log is None:
            return ""
        self._log.seek(0)
        lines = self._log.read().decode("utf-8", "replace").strip().splitlines()
        return lines[-1] if lines else "(no output)"

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server (meshcat's URL banner suppressed)."""
        meshcat = require_meshcat()
        with contextlib.redirect_stdout(io.StringIO()):  # it prints the URL; --json owns stdout
            vis = meshcat.Visualizer(zmq_url=self.zmq_url)
        vis.window.zmq_socket.setsockopt(_zmq().LINGER, 0)
        self._clients.append(vis)
        return vis

    def browsers(self, vis: Any) -> int:
        """Number of browser pages connected to the server now."""
        vis.window.zmq_socket.send(CLIENTS_COMMAND)
        return int(vis.window.zmq_socket.recv())

    def wait_for_browser(self, vis: Any, timeout: float | None = None, poll_s: float = 0.2) -> bool:
        """Block until a browser has the page open; False if ``timeout`` [s] passed first.

        Polls the server (meshcat's own ``wait`` command cannot time out: the
        server answers it only once a browser connects, and answers nothing
        else until then). Ctrl-C interrupts the wait (KeyboardInterrupt).
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.browsers(vis) == 0:
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(poll_s)
        return True

    def close(self) -> None:
        """Close the clients' sockets and stop the child (terminate, then kill after 5 s)."""
        for vis in self._clients:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        self._clients.clear()
        proc, self._proc = self._proc, None
        if proc is not None:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            for pipe in (proc.stdin, proc.stdout):
                if pipe is not None:
                    pipe.close()
        if self._log is not None:
            self._log.close()
            self._log = None


def _zmq() -> Any:
    import zmq

    return zmq


def _serve() -> None:
    """The child: meshcat's ZMQ/websocket bridge with both sockets on 127.0.0.1.

    It also exits when its stdin reaches end of file, which happens when the
    parent closes it or dies in any way (even SIGKILL): no stray server.
    """
    import functools
    import threading

    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LocalBridge(ZMQWebSocketBridge):
        def make_app(self) -> Any:
            app = super().make_app()
            # meshcat calls app.listen(port); tornado's default address is every interface
            app.listen = functools.partial(app.listen, address=HOST)
            return app

        def handle_zmq(self, frames: list[bytes]) -> None:
            if frames[0] == CLIENTS_COMMAND:
                self.zmq_socket.send(str(len(self.websocket_pool)).encode())
            else:
                super().handle_zmq(frames)

    bridge = LocalBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    sys.stdout.flush()
    os.dup2(2, 1)  # anything printed later goes to the log, never fills the parent's pipe

    def exit_with_parent() -> None:
        sys.stdin.buffer.read()  # returns at end of file
        os._exit(0)

    threading.Thread(target=exit_with_parent, daemon=True).start()
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


if __name__ == "__main__":
    _serve()
