"""A local stand-in for the MAST Kepler archive, for tests of phasemod.io.mast.

:func:`build_mirror` lays simulated Kepler FITS files out as the archive does,
``{root}/{kic9[0:4]}/{kic9}/kplr{kic9}-{stamp}_llc.fits``, with an HTML index
in every directory and one short-cadence file per star that a downloader must
skip. :class:`MastMirror` serves such a tree from a threaded HTTP server on
127.0.0.1 (a free port chosen by the system), counts requests, records the
largest number served at once, and misbehaves on demand (:meth:`MastMirror.fault`).
Nothing here touches the network beyond 127.0.0.1.
"""

from __future__ import annotations

import html
import socket
import threading
import time
import urllib.parse
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np

from phasemod.constants import BKJD_TO_CATALOGUE, KEPLER_LC_CADENCE
from phasemod.io.canonical import make_lightcurve
from phasemod.seeding import target_rng

#: URL path under which the mirror root is served (as on the real archive).
URL_PREFIX = "/pub/kepler/lightcurves"


# ---------------------------------------------------------------------------
# The mirror directory
# ---------------------------------------------------------------------------


def fake_lightcurve(kic: int, quarters=(1, 2, 3), n_per_quarter: int = 200, seed: int = 0):
    """A small canonical light curve: one delta Scuti-like mode plus noise.

    Quarter q starts at BKJD 120 + 90 (q - 1) and has ``n_per_quarter``
    long-cadence points, so the files are tiny (about 20 kB).
    """
    rng = target_rng(seed, str(kic), "mast-mirror")
    times, quarter = [], []
    for q in quarters:
        t0 = BKJD_TO_CATALOGUE + 120.0 + 90.0 * (q - 1)
        times.append(t0 + KEPLER_LC_CADENCE * np.arange(n_per_quarter))
        quarter.append(np.full(n_per_quarter, q))
    time_ = np.concatenate(times)
    flux = 2.0 * np.cos(2 * np.pi * 15.3 * time_) + rng.normal(0.0, 0.1, time_.size)
    return make_lightcurve(time_, flux, np.full(time_.size, 0.1), np.concatenate(quarter))


def _index_html(title: str, entries: list[tuple[str, str]]) -> str:
    """An Apache-style index, written with the quirks real listings have.

    Every second link is an upper-case ``<A HREF=...>`` with single quotes;
    there are sort links with query strings and a parent-directory link.
    """
    rows = [
        '<tr><th><a href="?C=N;O=D">Name</a></th><th><a href="?C=M;O=A">Last modified</a></th></tr>',
        '<tr><td><a href="../">Parent Directory</a></td><td>&nbsp;</td></tr>',
    ]
    for i, (href, text) in enumerate(entries):
        if i % 2:
            link = f"<A HREF='{html.escape(href)}'>{html.escape(text)}</A>"
        else:
            link = f'<a href="{html.escape(href)}">{html.escape(text)}</a>'
        rows.append(f"<tr><td>{link}</td><td align=right>2016-03-08 12:00 </td></tr>")
    body = "\n".join(rows)
    return (
        "<!DOCTYPE HTML PUBLIC \"-//W3C//DTD HTML 3.2 Final//EN\">\n<html>\n<head>\n"
        f"<title>Index of {html.escape(title)}</title>\n</head>\n<body>\n"
        f"<h1>Index of {html.escape(title)}</h1>\n<table>\n{body}\n</table>\n</body></html>\n"
    )


def _write_index(directory: Path, url_path: str) -> None:
    entries = []
    for child in sorted(directory.iterdir()):
        if child.name == "index.html" or child.name.startswith("."):
            continue
        name = child.name + ("/" if child.is_dir() else "")
        entries.append((name, name))
    (directory / "index.html").write_text(_index_html(url_path, entries))


def write_star(root, kic: int, lc, short_cadence: bool = True) -> list[Path]:
    """Write one star's FITS files into the mirror tree.

    Uses :func:`phasemod.simulate.writers.write_kepler_fits`: one long-cadence
    file per quarter, named as on the archive. With ``short_cadence`` the
    first quarter is also written as a ``_slc.fits`` file, which a downloader
    must skip.

    Returns
    -------
    list of pathlib.Path
        The long-cadence files, sorted by name.
    """
    from phasemod.simulate.writers import write_kepler_fits

    k = f"{int(kic):09d}"
    directory = Path(root) / k[:4] / k
    llc = sorted(write_kepler_fits(lc, directory, kic))
    if short_cadence:
        first = lc[lc["quarter"] == lc["quarter"].min()].reset_index(drop=True)
        write_kepler_fits(first, directory, kic, cadence="short")
    return llc


def build_mirror(root, stars: dict) -> dict:
    """Build a mirror tree with an HTML index in every directory.

    Parameters
    ----------
    root : path
        Mirror root (served as ``{base_url}``).
    stars : dict
        Kepler ID -> canonical light curve.

    Returns
    -------
    dict
        Kepler ID -> list of its long-cadence files.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    files = {kic: write_star(root, kic, lc) for kic, lc in stars.items()}
    for directory in sorted({p for p in root.rglob("*") if p.is_dir()} | {root}):
        rel = directory.relative_to(root).as_posix()
        _write_index(directory, f"{URL_PREFIX}/{rel}/" if rel != "." else f"{URL_PREFIX}/")
    return files


# ---------------------------------------------------------------------------
# The server
# ---------------------------------------------------------------------------


@dataclass
class Fault:
    """One way of misbehaving, applied to the next ``times`` requests of a name.

    kind : ``"slow"`` (sleep ``delay`` s before answering, then answer
    normally), ``"drop"`` (announce the full Content-Length, send ``fraction``
    of the body, close), ``"status"`` (answer HTTP ``code``), ``"garbage"``
    (HTTP 200 with junk bytes of the file's length), ``"flip"`` (the file with
    one byte of its data inverted: still valid FITS, only the checksum can tell).
    """

    kind: str
    times: int | None = 1  # None: for ever
    delay: float = 1.0
    fraction: float = 0.5
    code: int = 500


@dataclass
class Record:
    """One request seen by the mirror (times from time.monotonic [s])."""

    path: str
    name: str
    start: float
    end: float = float("nan")
    status: int = 0
    fault: str = ""


@dataclass
class _State:
    root: Path
    latency: float = 0.0
    lock: threading.Lock = field(default_factory=threading.Lock)
    faults: dict = field(default_factory=dict)
    records: list = field(default_factory=list)
    active: int = 0
    max_active: int = 0


class _Handler(BaseHTTPRequestHandler):
    server_version = "MastMirror/1.0"
    state: _State  # set on a subclass per server

    def log_message(self, format, *args):  # keep pytest output clean
        pass

    def do_GET(self):
        state = self.state
        path = urllib.parse.unquote(urllib.parse.urlsplit(self.path).path)
        record = Record(path=path, name=path.rstrip("/").rsplit("/", 1)[-1], start=time.monotonic())
        with state.lock:
            state.records.append(record)
            state.active += 1
            state.max_active = max(state.max_active, state.active)
        try:
            self._serve(path, record)
        except (BrokenPipeError, ConnectionResetError, socket.timeout):
            pass  # the client gave up (e.g. its read timeout): expected in fault tests
        finally:
            with state.lock:
                state.active -= 1
                record.end = time.monotonic()

    def _take_fault(self, name: str) -> Fault | None:
        with self.state.lock:
            queue = self.state.faults.get(name, [])
            while queue:
                fault = queue[0]
                if fault.times is None:
                    return fault
                if fault.times > 0:
                    fault.times -= 1
                    return fault
                queue.pop(0)
            return None

    def _serve(self, path: str, record: Record) -> None:
        state = self.state
        if not (path == URL_PREFIX or path.startswith(URL_PREFIX + "/")):
            return self._status(record, 404)
        rel = path[len(URL_PREFIX) :].strip("/")
        target = (state.root / rel).resolve()
        if state.root.resolve() not in (target, *target.parents):
            return self._status(record, 403)
        if target.is_dir():
            if not path.endswith("/"):
                record.status = 301
                self.send_response(301)
                self.send_header("Location", path + "/")
                self.send_header("Content-Length", "0")
                self.end_headers()
                return
            target = target / "index.html"
        if not target.is_file():
            return self._status(record, 404)

        fault = self._take_fault(record.name)
        record.fault = fault.kind if fault else ""
        if target.suffix == ".fits" and state.latency:
            time.sleep(state.latency)
        if fault is not None and fault.kind == "slow":
            time.sleep(fault.delay)
        if fault is not None and fault.kind == "status":
            return self._status(record, fault.code)

        body = target.read_bytes()
        if fault is not None and fault.kind == "flip":
            body = bytearray(body)
            body[len(body) - 2880 + 100] ^= 0xFF  # a table byte in the last data block
            body = bytes(body)
        if fault is not None and fault.kind == "garbage":
            junk = b"this is not a FITS file\n" + bytes(range(256))
            body = (junk * (len(body) // len(junk) + 1))[: len(body)]
        ctype = "text/html; charset=utf-8" if target.suffix == ".html" else "application/fits"
        record.status = 200
        self.send_response(200)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if fault is not None and fault.kind == "drop":
            self.wfile.write(body[: int(len(body) * fault.fraction)])
            self.wfile.flush()
            self.close_connection = True
            self.connection.shutdown(socket.SHUT_RDWR)
            return
        self.wfile.write(body)

    def _status(self, record: Record, code: int) -> None:
        record.status = code
        self.send_error(code)


class MastMirror:
    """HTTP server on 127.0.0.1 that serves a mirror tree; use as a context manager.

    Parameters
    ----------
    root : path
        Mirror root, as written by :func:`build_mirror`.
    latency : float, optional
        Extra delay before every FITS response [s] (makes concurrency visible).
    """

    def __init__(self, root, latency: float = 0.0):
        self.state = _State(root=Path(root), latency=latency)
        handler = type("Handler", (_Handler,), {"state": self.state})
        self._server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
        self._server.daemon_threads = True
        self._server.block_on_close = False
        self.port = self._server.server_address[1]
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05})
        self._thread.daemon = True

    @property
    def base_url(self) -> str:
        """What to pass as ``base_url`` to the downloader."""
        return f"http://127.0.0.1:{self.port}{URL_PREFIX}"

    def fault(self, name: str, kind: str, times: int | None = 1, **params) -> None:
        """Misbehave on the next ``times`` requests whose last path part is ``name``.

        Faults queue up per name and are used in the order given. See :class:`Fault`.
        """
        if kind not in {"slow", "drop", "status", "garbage", "flip"}:
            raise ValueError(f"unknown fault {kind!r}")
        with self.state.lock:
            self.state.faults.setdefault(name, []).append(Fault(kind, times, **params))

    @property
    def records(self) -> list[Record]:
        with self.state.lock:
            return list(self.state.records)

    def file_requests(self, name: str | None = None) -> list[Record]:
        """Requests for FITS files (all, or those of one file name)."""
        return [r for r in self.records if r.name.endswith(".fits") and (name is None or r.name == name)]

    @property
    def max_concurrent(self) -> int:
        """Largest number of requests being served at the same time."""
        with self.state.lock:
            return self.state.max_active

    def reset_counts(self) -> None:
        with self.state.lock:
            self.state.records.clear()
            self.state.max_active = 0

    def __enter__(self) -> "MastMirror":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=5)
