"""A local stand-in for the MAST Kepler archive, for tests of phasemod.io.mast.

:func:`build_mirror` lays simulated Kepler FITS files out as the archive does,
``{root}/{kic9[0:4]}/{kic9}/kplr{kic9}-{stamp}_llc.fits``, with an HTML index
in every directory and one short-cadence file per star that a downloader must
skip. :class:`MastMirror` serves such a tree from a threaded HTTP server on
127.0.0.1 (a free port chosen by the system), counts requests, records the
largest number served at once, and misbehaves on demand (:meth:`MastMirror.fault`):
slow, trickling, dropped, oversize or mislabelled responses, error statuses
with ``Retry-After``, redirects. With a certificate (:func:`self_signed_certificate`)
it serves HTTPS as ``localhost``. Nothing here touches the network beyond 127.0.0.1.

TESS: :func:`build_tess_mirror` lays TESS light curves out in the archive's TESS
layout under ``{root}/tess`` (SPOC, served as ``/missions/tess``: ``tid/s{sector}/``
and the TIC id in four parts) and ``{root}/hlsps`` (TESS-SPOC and QLP FFI light
curves, served as ``/hlsps``), with decoy target-pixel files a downloader must skip;
:attr:`MastMirror.tess_base_url` and :attr:`MastMirror.hlsp_base_url` address them.
"""

from __future__ import annotations

import html
import shutil
import socket
import ssl
import subprocess
import sys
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
#: URL paths of the TESS trees, served from ``{root}/tess`` and ``{root}/hlsps``.
TESS_PREFIX = "/missions/tess"
HLSP_PREFIX = "/hlsps"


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


def fake_tess_lightcurve(tic: int, sectors=(14, 15), cadence_s: float = 120.0, days: float | None = 4.0,
                         seed: int = 0):
    """A small TESS light curve: one mode at 15.3 c/d plus noise, with ``sector`` and ``cadence`` columns.

    With ``days`` only the first ``days`` of each sector are kept, so the files stay small.
    """
    from phasemod.simulate.timestamps import tess_timestamps

    t, sector, cadence = tess_timestamps(sectors, cadence_s)
    if days is not None:
        first = {s: t[sector == s].min() for s in np.unique(sector)}
        keep = np.array([ti - first[si] < days for ti, si in zip(t, sector)])
        t, sector, cadence = t[keep], sector[keep], cadence[keep]
    rng = target_rng(seed, f"TIC {tic}", "mast-mirror")
    flux = 2.0 * np.cos(2 * np.pi * 15.3 * t) + rng.normal(0.0, 0.1, t.size)
    return make_lightcurve(t, flux, np.full(t.size, 0.1), -1, sector=sector, cadence=cadence)


def tess_folder(root, tic: int, sector: int, product: str) -> Path:
    """The folder of one star's files of one sector and product in a TESS mirror tree."""
    t = f"{int(tic):016d}"
    parts = (t[0:4], t[4:8], t[8:12], t[12:16])
    if product == "spoc":
        return Path(root, "tess", "tid", f"s{sector:04d}", *parts)
    if product == "tess-spoc":
        return Path(root, "hlsps", "tess-spoc", f"s{sector:04d}", "target", *parts)
    return Path(root, "hlsps", "qlp", f"s{sector:04d}", *parts)


def write_tess_star(root, tic: int, products: dict) -> list[Path]:
    """Write one TESS star into the mirror: ``products`` maps 'spoc' / 'tess-spoc' / 'qlp' to a light curve.

    Each sector's files go to its own folder (:func:`tess_folder`); SPOC folders also get a
    decoy target-pixel file (``*_tp.fits``), which a downloader must skip.
    """
    from phasemod.simulate.writers import write_tess_fits

    written = []
    for product, lc in products.items():
        for sector in np.unique(lc["sector"]):
            part = lc[lc["sector"] == sector].reset_index(drop=True)
            folder = tess_folder(root, tic, int(sector), product)
            paths = write_tess_fits(part, folder, tic, product)
            written.extend(paths)
            if product == "spoc":
                decoy = folder / paths[0].name.replace("_lc.fits", "_tp.fits").replace("_fast-lc", "_fast-tp")
                decoy.write_bytes(b"SIMPLE  =                    T" + b" " * 2850)
    return sorted(written)


def build_tess_mirror(root, stars: dict) -> dict:
    """Build the TESS trees of a mirror (with HTML indexes): TIC id -> {product: light curve}.

    Returns TIC id -> list of its light-curve files.
    """
    root = Path(root)
    files = {tic: write_tess_star(root, tic, products) for tic, products in stars.items()}
    for sub, prefix in (("tess", TESS_PREFIX), ("hlsps", HLSP_PREFIX)):
        base = root / sub
        if not base.is_dir():
            continue
        for directory in sorted({p for p in base.rglob("*") if p.is_dir()} | {base}):
            rel = directory.relative_to(base).as_posix()
            _write_index(directory, f"{prefix}/{rel}/" if rel != "." else f"{prefix}/")
    return files


# ---------------------------------------------------------------------------
# The server
# ---------------------------------------------------------------------------


@dataclass
class Fault:
    """One way of misbehaving, applied to the next ``times`` requests of a name.

    kind : ``"slow"`` (sleep ``delay`` s before answering, then answer
    normally), ``"drop"`` (announce the full Content-Length, send ``fraction``
    of the body, close), ``"status"`` (answer HTTP ``code``, with a
    ``Retry-After: retry_after`` header if given), ``"garbage"`` (HTTP 200
    with junk bytes of the file's length), ``"flip"`` (the file with one byte
    of its data inverted: still valid FITS, only the checksum can tell),
    ``"drip"`` (one byte every ``delay`` s, of the headers or the body as
    ``phase`` says, for at most ``duration`` s, then close), ``"big"`` (the
    file padded with zeros to ``size`` bytes; Content-Length as ``announce``
    says: True the true length, None none (the end is the close), an int that
    number), ``"redirect"`` (HTTP 302 to ``location``, whether or not the path exists).
    """

    kind: str
    times: int | None = 1  # None: for ever
    delay: float = 1.0
    fraction: float = 0.5
    code: int = 500
    retry_after: str | None = None
    phase: str = "body"
    duration: float = 5.0
    size: int = 0
    announce: bool | int | None = True
    location: str = ""


@dataclass
class Record:
    """One request seen by the mirror (times from time.monotonic [s])."""

    path: str
    name: str
    start: float
    end: float = float("nan")
    status: int = 0
    fault: str = ""
    sent: int = 0  # body bytes handed to the socket


@dataclass
class _State:
    root: Path
    latency: float = 0.0
    lock: threading.Lock = field(default_factory=threading.Lock)
    faults: dict = field(default_factory=dict)
    records: list = field(default_factory=list)
    active: int = 0
    max_active: int = 0
    connections: int = 0  # TCP connections accepted (a failed TLS handshake sends no request)


class _Handler(BaseHTTPRequestHandler):
    server_version = "MastMirror/1.0"
    state: _State  # set on a subclass per server

    timeout = 10.0  # [s] per socket operation, so no handler thread outlives a test for long

    def log_message(self, format, *args):  # keep pytest output clean
        pass

    def setup(self):
        super().setup()
        if isinstance(self.connection, ssl.SSLSocket):
            self.connection.do_handshake()  # here, in the handler thread, not in accept()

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
        fault = self._take_fault(record.name)
        record.fault = fault.kind if fault else ""
        if fault is not None and fault.kind == "redirect":
            record.status = 302
            self.send_response(302)
            self.send_header("Location", fault.location)
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        trees = ((URL_PREFIX, state.root), (TESS_PREFIX, state.root / "tess"), (HLSP_PREFIX, state.root / "hlsps"))
        tree = next(((p, r) for p, r in trees if path == p or path.startswith(p + "/")), None)
        if tree is None:
            return self._status(record, 404)
        prefix, root = tree
        rel = path[len(prefix) :].strip("/")
        target = (root / rel).resolve()
        if root.resolve() not in (target, *target.parents):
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

        if target.suffix == ".fits" and state.latency:
            time.sleep(state.latency)
        if fault is not None and fault.kind == "slow":
            time.sleep(fault.delay)
        if fault is not None and fault.kind == "status":
            return self._status(record, fault.code, fault.retry_after)
        if fault is not None and fault.kind == "drip" and fault.phase == "headers":
            return self._drip_headers(record, fault)

        body = target.read_bytes()
        if fault is not None and fault.kind == "big":
            return self._big(record, fault, body)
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
            record.sent = int(len(body) * fault.fraction)
            self.wfile.flush()
            self.close_connection = True
            self.connection.shutdown(socket.SHUT_RDWR)
            return
        if fault is not None and fault.kind == "drip":
            return self._drip(record, fault, body)
        self.wfile.write(body)
        record.sent = len(body)

    def _status(self, record: Record, code: int, retry_after: str | None = None) -> None:
        record.status = code
        if retry_after is None:
            return self.send_error(code)
        self.send_response(code)
        self.send_header("Retry-After", retry_after)
        self.send_header("Content-Length", "0")
        self.end_headers()

    def _drip(self, record: Record, fault: Fault, body: bytes) -> None:
        """Send the body one byte every ``fault.delay`` s, for at most ``fault.duration`` s."""
        end = time.monotonic() + fault.duration
        for i in range(len(body)):
            if time.monotonic() > end:
                break
            self.wfile.write(body[i : i + 1])
            record.sent += 1
            time.sleep(fault.delay)
        self.close_connection = True

    def _drip_headers(self, record: Record, fault: Fault) -> None:
        """A status line, then an endless header one byte every ``fault.delay`` s (at most ``fault.duration`` s)."""
        record.status = 200
        self.wfile.write(b"HTTP/1.0 200 OK\r\nX-Padding: ")
        end = time.monotonic() + fault.duration
        while time.monotonic() < end:
            self.wfile.write(b"a")
            time.sleep(fault.delay)
        self.close_connection = True

    def _big(self, record: Record, fault: Fault, body: bytes) -> None:
        """The file padded with zeros to ``fault.size`` bytes, sent in 1-MiB blocks."""
        size = max(fault.size, len(body))
        record.status = 200
        self.send_response(200)
        self.send_header("Content-Type", "application/fits")
        if fault.announce is True:
            self.send_header("Content-Length", str(size))
        elif fault.announce is not None:
            self.send_header("Content-Length", str(fault.announce))
        self.end_headers()
        self.close_connection = True
        self.wfile.write(body)
        record.sent = len(body)
        zeros = bytes(1 << 20)
        while record.sent < size:
            block = zeros[: size - record.sent]
            self.wfile.write(block)
            record.sent += len(block)


class _Server(ThreadingHTTPServer):
    """Counts connections; with a TLS context, wraps each one (handshake in the handler thread)."""

    def __init__(self, address, handler, state: _State, tls: ssl.SSLContext | None):
        self.state = state
        self.tls = tls
        super().__init__(address, handler)

    def get_request(self):
        sock, address = super().get_request()
        with self.state.lock:
            self.state.connections += 1
        if self.tls is not None:
            sock = self.tls.wrap_socket(sock, server_side=True, do_handshake_on_connect=False)
        return sock, address

    def handle_error(self, request, client_address):
        # A client that refuses our certificate or hangs up is what the TLS tests want.
        if not isinstance(sys.exc_info()[1], OSError):
            super().handle_error(request, client_address)


def self_signed_certificate(directory) -> Path | None:
    """A PEM file with a private key and a self-signed certificate for ``localhost``.

    Python's own test certificate where the installation ships it, else one
    made with the ``openssl`` command; None if neither is available.
    """
    shipped = [Path(ssl.__file__).parent / "test" / sub / "keycert.pem" for sub in ("certdata", "")]
    for path in shipped:
        if path.is_file():
            return path
    openssl = shutil.which("openssl")
    if openssl is None:
        return None
    key, cert = Path(directory) / "key.pem", Path(directory) / "cert.pem"
    made = subprocess.run(
        [openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=localhost",
         "-addext", "subjectAltName=DNS:localhost", "-keyout", str(key), "-out", str(cert)],
        capture_output=True, timeout=60, check=False,
    )
    if made.returncode != 0:
        return None
    both = Path(directory) / "keycert.pem"
    both.write_bytes(key.read_bytes() + cert.read_bytes())
    return both


class MastMirror:
    """HTTP(S) server on 127.0.0.1 that serves a mirror tree; use as a context manager.

    Parameters
    ----------
    root : path
        Mirror root, as written by :func:`build_mirror`.
    latency : float, optional
        Extra delay before every FITS response [s] (makes concurrency visible).
    certificate : path, optional
        PEM file with key and certificate (:func:`self_signed_certificate`):
        serve HTTPS, addressed as ``localhost`` (the name in the certificate).
    """

    def __init__(self, root, latency: float = 0.0, certificate=None):
        self.state = _State(root=Path(root), latency=latency)
        handler = type("Handler", (_Handler,), {"state": self.state})
        tls = None
        if certificate is not None:
            tls = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            tls.load_cert_chain(str(certificate))
        self.scheme = "https" if tls else "http"
        self.host = "localhost" if tls else "127.0.0.1"
        self._server = _Server(("127.0.0.1", 0), handler, self.state, tls)
        self._server.daemon_threads = True
        self._server.block_on_close = False
        self.port = self._server.server_address[1]
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05})
        self._thread.daemon = True

    @property
    def base_url(self) -> str:
        """What to pass as ``base_url`` to the downloader."""
        return f"{self.scheme}://{self.host}:{self.port}{URL_PREFIX}"

    @property
    def tess_base_url(self) -> str:
        """What to pass as ``tess_base_url`` to the TESS downloader."""
        return f"{self.scheme}://{self.host}:{self.port}{TESS_PREFIX}"

    @property
    def hlsp_base_url(self) -> str:
        """What to pass as ``hlsp_base_url`` to the TESS downloader."""
        return f"{self.scheme}://{self.host}:{self.port}{HLSP_PREFIX}"

    def fault(self, name: str, kind: str, times: int | None = 1, **params) -> None:
        """Misbehave on the next ``times`` requests whose last path part is ``name``.

        Faults queue up per name and are used in the order given. See :class:`Fault`.
        """
        if kind not in {"slow", "drop", "status", "garbage", "flip", "drip", "big", "redirect"}:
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
    def connections(self) -> int:
        """TCP connections accepted so far."""
        with self.state.lock:
            return self.state.connections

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
