"""Download Kepler long-cadence and TESS light curves from the MAST archive.

TESS (:func:`download_tess_lightcurves`, at the end of this module): one
folder per star, sector and product in the archive's TESS layout, SPOC
``{tess_base_url}/tid/s{sector:04d}/{tic16[0:4]}/{tic16[4:8]}/{tic16[8:12]}/{tic16[12:16]}/``
and the FFI light curves under ``{hlsp_base_url}/tess-spoc/`` and ``qlp/``,
cached in ``{cache_dir}/tic{tic16}/`` with the same transfers, checks and
manifest as the Kepler files below.

The archive keeps one directory per star,
``{base_url}/{kic9[0:4]}/{kic9}/``, where ``kic9`` is the Kepler Input
Catalogue number zero-padded to nine digits. Its HTML index lists one FITS
file per quarter (``kplr009651065-2009131105131_llc.fits``) beside the
short-cadence files (``*_slc.fits``), which this module skips.

Downloaded files are cached as ``{cache_dir}/{kic9}/{file name}``. Every file
is written to a temporary file in the same directory, flushed to disk and
renamed, so a final name never holds half a file; temporary ``.part`` files
that a killed download left behind are removed by a later download of the
same star (:func:`clean_stale_parts`). A file is kept only if it opens as a
FITS light curve with the expected columns. After a complete
download a small manifest (``manifest.json``: file names and SHA-256) is
written beside the files, so a re-run neither downloads nor lists anything
and works without network access.

For compute nodes without internet, :func:`download_targets` fills the cache
for a whole list of stars (on a node with internet; the workflow's
``download`` target), and ``offline=True`` (setting ``mast.offline``) makes
:func:`download_kepler_lightcurves` read the cache only: it never opens a
connection and never writes to the cache, and a star without a complete
manifest there is an error that says what to run.

Only the standard library is used for HTTP (:mod:`urllib.request`). What a
server can do to a download is bounded: every request has an overall
deadline besides the per-read timeout, every response body a size cap
(announced or counted), redirects never leave TLS (checked at every hop),
certificate failures are final rather than retried, and retries wait with
jitter and as long as a 429/503 ``Retry-After`` asks (up to a cap).

Example
-------
>>> result = download_kepler_lightcurves(9651065, "cache/mast")  # doctest: +SKIP
>>> result.paths[:1]                                              # doctest: +SKIP
[PosixPath('cache/mast/009651065/kplr009651065-2009131105131_llc.fits')]
"""

from __future__ import annotations

import codecs
import email.utils
import functools
import hashlib
import http.client
import io
import json
import logging
import os
import random
import re
import socket
import ssl
import stat
import tempfile
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
import warnings
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
from astropy.io import fits

from phasemod import __version__
from phasemod.config import defaults
from phasemod.io.canonical import LightCurveError
from phasemod.io.errors import IngestError
from phasemod.io.fits_structure import read_fits_bytes
from phasemod.tables import as_if_created

try:
    import fcntl
except ImportError:  # not POSIX: stale .part files are then judged by their age alone
    fcntl = None

#: Root of the MAST Kepler light-curve tree. The survey configuration may
#: point elsewhere (a mirror, a local test server); this is the only place the
#: archive's address is written down.
DEFAULT_BASE_URL = "https://archive.stsci.edu/pub/kepler/lightcurves"

#: Default (connect, read) socket timeouts [s]. The read timeout applies to
#: each blocking read, not to the whole transfer.
DEFAULT_TIMEOUT = (10.0, 60.0)
#: Default number of retries after a failed request (so 1 + 4 attempts).
DEFAULT_RETRIES = 4
#: Default base delay of the exponential backoff [s]: waits up to 1, 2, 4, 8 s
#: (each drawn between half and all of that, so that clients spread out).
DEFAULT_BACKOFF = 1.0
#: Default number of files transferred at the same time.
DEFAULT_MAX_WORKERS = 4

_MAST = defaults("mast")
#: Default longest wait between retries [s]; a 429/503 whose Retry-After asks
#: for more is not retried.
DEFAULT_MAX_BACKOFF = float(_MAST["max_backoff"])
#: Default overall deadline of one request [s], connection to last byte.
DEFAULT_DEADLINE = float(_MAST["deadline"])
#: Default size cap of one response body [MB = 1e6 bytes]. Kepler long-cadence
#: files are ~0.5 MB, TESS 20-s SPOC files up to ~30 MB: 200 MB leaves a wide
#: margin and still stops a runaway or hostile response long before a disk fills.
DEFAULT_MAX_FILE_MB = float(_MAST["max_file_mb"])
#: Default age [s] after which an unlocked ``.part`` file is a killed download's.
DEFAULT_STALE_PART_AGE = float(_MAST["stale_part_age"])

#: Name of the cache manifest inside ``{cache_dir}/{kic9}/``.
MANIFEST_NAME = "manifest.json"

#: Columns a usable light-curve table must have: modern MAST layout, and the
#: legacy layout of the first public releases (2010).
REQUIRED_COLUMNS = {
    "modern": ("TIME", "PDCSAP_FLUX", "SAP_QUALITY"),
    "legacy": ("BARYTIME", "AP_CORR_FLUX"),
}

#: HTTP status codes worth retrying (server overloaded or temporarily broken).
RETRY_STATUS = frozenset({408, 425, 429, 500, 502, 503, 504})
#: Of those, the ones whose ``Retry-After`` header is honoured (RFC 9110 10.2.3).
RETRY_AFTER_STATUS = frozenset({429, 503})
#: Most redirects followed for one request.
MAX_REDIRECTS = 5

# \Z, not $ (which also matches before a trailing newline); ASCII: \d is not any Unicode digit.
_LLC_NAME = re.compile(r"^kplr(\d{9})-(\d{13})_llc\.fits\Z", re.IGNORECASE | re.ASCII)
# Temporary files of this module: mkstemp(prefix=".{name}.", suffix=".part").
_PART_NAME = re.compile(r"^\..+\.part\Z", re.DOTALL)
_DIGITS = re.compile(r"[0-9]+\Z")
# A whole number as pandas writes an integer column that had blanks: "9651065.0".
_WHOLE = re.compile(r"([0-9]+)(?:\.0*)?\Z", re.ASCII)
_CHUNK = 1 << 16
_USER_AGENT = f"phasemod/{__version__} (Kepler light-curve download; Python urllib)"

logger = logging.getLogger(__name__)


class DownloadError(LightCurveError):
    """A target whose light curves cannot be fetched; the message says why.

    Attributes
    ----------
    result : DownloadResult or None
        What was achieved before the failure (files already cached, messages).
    """

    def __init__(self, message: str, result: "DownloadResult | None" = None):
        super().__init__(message)
        self.result = result


@dataclass
class DownloadResult:
    """Outcome of :func:`download_kepler_lightcurves` for one star.

    Attributes
    ----------
    kic : int
        Kepler ID.
    url : str
        The star's archive directory.
    paths : list of pathlib.Path
        Local long-cadence files that are present and valid, sorted by name
        (i.e. by time of observation).
    n_downloaded, n_cached, n_failed : int
        Files fetched in this call, found valid in the cache, and not obtained.
    sha256 : dict
        File name -> SHA-256 hex digest of every file in ``paths``.
    failed : dict
        File name -> reason, for every file not obtained.
    messages : list of str
        Human-readable log of what happened (retries, refetches, failures).
    tic : int or None
        TESS Input Catalog id, for :func:`download_tess_lightcurves` (``kic`` is then None).
    sectors : dict
        TESS: sector -> product of the files in ``paths``.
    """

    kic: int
    url: str
    paths: list = field(default_factory=list)
    n_downloaded: int = 0
    n_cached: int = 0
    n_failed: int = 0
    sha256: dict = field(default_factory=dict)
    failed: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)
    tic: int | None = None
    sectors: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------
# Names and addresses
# ---------------------------------------------------------------------------


def normalize_kic(kic) -> int:
    """Return a Kepler ID as a positive int.

    Accepts ints, integral floats (as pandas reads a column with blanks) and
    strings such as ``"9651065"``, ``"9651065.0"``, ``"KIC 9651065"`` or
    ``"kplr009651065"``.
    """
    value = _catalogue_id(kic, r"^\s*(kic|kplr)[\s_-]*", "a Kepler ID")
    if not 0 < value < 10**9:
        raise DownloadError(f"Kepler ID out of range (1 to 999999999): {kic!r}")
    return value


def _catalogue_id(value, prefix: str, what: str) -> int:
    """A catalogue number from an int, an integral float or a string with an optional ``prefix`` (a regex)."""
    if isinstance(value, str):
        match = _WHOLE.match(re.sub(prefix, "", value.strip(), flags=re.IGNORECASE))
        if not match:
            raise DownloadError(f"not {what}: {value!r}")
        return int(match.group(1))
    try:
        as_float = float(value)
    except (TypeError, ValueError):
        raise DownloadError(f"not {what}: {value!r}") from None
    if as_float != as_float or as_float != int(as_float):
        raise DownloadError(f"not {what}: {value!r}")
    return int(as_float)


def kic9(kic) -> str:
    """The Kepler ID zero-padded to nine digits, as in archive paths."""
    return f"{normalize_kic(kic):09d}"


def target_url(kic, base_url: str = DEFAULT_BASE_URL) -> str:
    """URL of the archive directory of one star (ends with ``/``)."""
    k = kic9(kic)
    return f"{base_url.rstrip('/')}/{k[:4]}/{k}/"


# ---------------------------------------------------------------------------
# Directory listing
# ---------------------------------------------------------------------------


class _LinkParser(HTMLParser):
    """Collect the ``href`` of every ``<a>`` tag (html.parser is lenient)."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.hrefs: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag.lower() == "a":
            for name, value in attrs:
                if name.lower() == "href" and value:
                    self.hrefs.append(value.strip())


def _linked_names(html: str) -> list[str]:
    """Base names of every ``<a href>`` target in an HTML page."""
    parser = _LinkParser()
    parser.feed(html)
    parser.close()
    names = []
    for href in parser.hrefs:
        path = urllib.parse.unquote(urllib.parse.urlsplit(href).path)
        names.append(path.rstrip("/").rsplit("/", 1)[-1])
    return names


def parse_listing(html: str, kic=None) -> list[str]:
    """Long-cadence file names linked from an archive directory index.

    Parameters
    ----------
    html : str
        The HTML index page. Any links are accepted (relative, absolute,
        upper-case tags, unquoted attributes, query strings).
    kic : int or str, optional
        Keep only files of this star.

    Returns
    -------
    list of str
        Unique ``kplr{kic9}-{timestamp}_llc.fits`` base names, sorted, i.e. in
        order of observation. Short-cadence and other files are left out.
    """
    want = kic9(kic) if kic is not None else None
    names = set()
    for name in _linked_names(html):
        match = _LLC_NAME.match(name)
        if match and (want is None or match.group(1) == want):
            names.add(name)
    return sorted(names)


# ---------------------------------------------------------------------------
# HTTP: connect and read timeouts, an overall deadline, a size cap, safe redirects
# ---------------------------------------------------------------------------


def _split_timeout(timeout) -> tuple[float, float]:
    """(connect, read) timeouts [s] from a number or a pair."""
    if isinstance(timeout, (int, float)):
        return float(timeout), float(timeout)
    connect, read = timeout
    return float(connect), float(read)


def _shut(sock) -> None:
    """Shut a socket down so that a read blocked on it in another thread returns."""
    try:
        # The plain socket call, also for a TLS socket: SSLSocket.shutdown would
        # drop its TLS state under the reading thread.
        socket.socket.shutdown(sock, socket.SHUT_RDWR)
    except OSError:
        pass  # already closed


class _Deadline:
    """Cuts one request off a fixed time after it started.

    The per-read timeout alone never ends a response that trickles in (one
    byte every half second keeps every read short). Each connection made for
    the request (every redirect hop) is registered with :meth:`watch`; when
    the time is up a timer thread shuts them down, which wakes a read blocked
    on the status line, the headers or the body. The TCP connection and TLS
    handshake come before registration and are bounded by the connect timeout.

    Parameters
    ----------
    seconds : float
        The deadline [s], counted from ``__enter__``.
    """

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.expired = False
        self._lock = threading.Lock()
        self._sockets = []
        self._timer = threading.Timer(seconds, self._expire)
        self._timer.daemon = True

    def __enter__(self) -> _Deadline:
        self._timer.start()
        return self

    def __exit__(self, *exc) -> None:
        self._timer.cancel()
        with self._lock:
            self._sockets.clear()  # so a late timer touches nothing

    def watch(self, sock) -> None:
        with self._lock:
            if self.expired:
                _shut(sock)
            else:
                self._sockets.append(sock)

    def _expire(self) -> None:
        with self._lock:
            self.expired = True
            for sock in self._sockets:
                _shut(sock)


class _DeadlineConnection:
    """Connect with the connect timeout, then read with the read timeout under a deadline.

    Mixed into the HTTP and HTTPS connections (for HTTPS the handshake uses the connect timeout).
    """

    def __init__(self, *args, read_timeout=None, deadline=None, **kwargs):
        super().__init__(*args, **kwargs)
        self._read_timeout = read_timeout
        self._deadline = deadline

    def connect(self):
        super().connect()
        self.sock.settimeout(self._read_timeout)
        if self._deadline is not None:
            self._deadline.watch(self.sock)


class _HTTPConnection(_DeadlineConnection, http.client.HTTPConnection):
    pass


class _HTTPSConnection(_DeadlineConnection, http.client.HTTPSConnection):
    pass


class _HTTPHandler(urllib.request.HTTPHandler):
    def __init__(self, read_timeout, deadline):
        super().__init__()
        self._read_timeout = read_timeout
        self._deadline = deadline

    def http_open(self, req):
        conn = functools.partial(_HTTPConnection, read_timeout=self._read_timeout, deadline=self._deadline)
        return self.do_open(conn, req)


class _HTTPSHandler(urllib.request.HTTPSHandler):
    def __init__(self, read_timeout, deadline):
        super().__init__()
        self._read_timeout = read_timeout
        self._deadline = deadline

    def https_open(self, req):
        conn = functools.partial(
            _HTTPSConnection, read_timeout=self._read_timeout, deadline=self._deadline, context=self._context
        )
        return self.do_open(conn, req)


class _RedirectHandler(urllib.request.HTTPRedirectHandler):
    """Follow redirects to http(s) only, and never from https to http.

    Called once per hop with that hop's URL, so https -> https -> http is
    refused at its last hop. (urllib itself would follow https -> http and
    -> ftp.)
    """

    max_redirections = MAX_REDIRECTS

    def redirect_request(self, req, fp, code, msg, headers, newurl):
        old = urllib.parse.urlsplit(req.full_url).scheme.lower()
        new = urllib.parse.urlsplit(newurl).scheme.lower()
        if new not in ("http", "https") or (old == "https" and new != "https"):
            fp.close()
            why = "would leave TLS" if old == "https" else "is not HTTP"
            raise _Permanent(f"refused redirect (HTTP {code}) from {req.full_url} to {newurl}: it {why}")
        return super().redirect_request(req, fp, code, msg, headers, newurl)


#: TLS failures a retry can mend: the peer closed or reset the connection.
_TRANSIENT_TLS = (ssl.SSLEOFError, ssl.SSLZeroReturnError, ssl.SSLSyscallError,
                  ssl.SSLWantReadError, ssl.SSLWantWriteError)


def _permanent_tls_error(exc: BaseException) -> bool:
    """True for a certificate or TLS set-up failure, which repeating cannot mend.

    An untrusted, expired or self-signed certificate, a wrong host name, no
    common protocol version: all fail the same way every time, and retrying
    them only hammers a misconfigured (or impersonated) server.
    """
    if isinstance(exc, ssl.SSLCertVerificationError):
        return True
    if isinstance(exc, urllib.error.URLError) and isinstance(exc.reason, ssl.SSLError):
        # Raised while connecting, i.e. in the handshake (a TLS error while
        # reading the body arrives unwrapped and is treated as a dropped line).
        return not isinstance(exc.reason, _TRANSIENT_TLS)
    return False


def retry_after_seconds(value, now: datetime | None = None) -> float | None:
    """The wait [s] a ``Retry-After`` header asks for, or None if absent or unreadable.

    Parameters
    ----------
    value : str or None
        The header: delay-seconds (``"120"``) or an HTTP date
        (``"Wed, 21 Oct 2015 07:28:00 GMT"``).
    now : datetime, optional
        Current time for a date (default: now, UTC).

    Returns
    -------
    float or None
        Seconds from ``now``, at least 0.
    """
    if value is None:
        return None
    text = str(value).strip()
    if _DIGITS.match(text):
        return float(text)
    try:
        when = email.utils.parsedate_to_datetime(text)
    except (TypeError, ValueError, IndexError, OverflowError):
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    now = now or datetime.now(UTC)
    return max(0.0, (when - now).total_seconds())


class _Client:
    """Opens URLs with the configured timeouts, deadline, size cap and retries."""

    def __init__(self, timeout, retries, backoff, note, deadline=DEFAULT_DEADLINE,
                 max_file_mb=DEFAULT_MAX_FILE_MB, max_backoff=DEFAULT_MAX_BACKOFF):
        self.connect_timeout, self.read_timeout = _split_timeout(timeout)
        self.retries = int(retries)
        self.backoff = float(backoff)
        self.max_backoff = float(max_backoff)
        self.deadline = float(deadline)
        self.max_file_mb = float(max_file_mb)
        self.max_bytes = int(self.max_file_mb * 1e6)
        self.note = note
        if self.retries < 0 or self.backoff < 0 or self.max_backoff < 0:
            raise ValueError("retries, backoff and max_backoff must be >= 0")
        if min(self.connect_timeout, self.read_timeout, self.deadline, self.max_file_mb) <= 0:
            raise ValueError("timeouts, deadline and max_file_mb must be > 0")
        self._rng = random.Random()  # jitter only: waits need not be reproducible

    def open(self, url: str, deadline: _Deadline | None = None):
        """One GET request; the response must be closed by the caller."""
        opener = urllib.request.build_opener(
            _HTTPHandler(self.read_timeout, deadline), _HTTPSHandler(self.read_timeout, deadline),
            _RedirectHandler(),
        )
        request = urllib.request.Request(url, headers={"User-Agent": _USER_AGENT})
        return opener.open(request, timeout=self.connect_timeout)

    def get(self, url: str, sink) -> tuple[int, object]:
        """One GET of ``url`` under the deadline; the body goes to ``sink(block)``.

        Returns
        -------
        (int, email.message.Message)
            Bytes received and the response headers.

        Raises
        ------
        _Permanent
            The body is larger than the cap (announced, or counted as it came).
        _Transient
            The deadline passed, or the connection closed before the announced length.
        """
        deadline = _Deadline(self.deadline)
        try:
            with deadline, self.open(url, deadline) as response:
                return self._copy_body(response, deadline, sink), response.headers
        except Exception:
            # Whatever the cut-off socket made the reader raise, the reason is the deadline.
            if deadline.expired:
                raise _Transient(f"timed out: no complete response within the deadline of {self.deadline:g} s") from None
            raise

    def _copy_body(self, response, deadline: _Deadline, sink) -> int:
        limit = f"the limit of {self.max_file_mb:g} MB (mast.max_file_mb)"
        length = (response.headers.get("Content-Length") or "").strip()
        expected = int(length) if _DIGITS.match(length) else None
        if expected is not None and expected > self.max_bytes:
            raise _Permanent(f"refused: the server announces {expected} bytes, more than {limit}")
        nbytes = 0
        while True:
            # read1: at most one socket read, so a trickle cannot hold one call for long.
            block = response.read1(_CHUNK)
            if deadline.expired:
                raise _Transient(f"timed out: no complete response within the deadline of {self.deadline:g} s")
            if not block:
                break
            nbytes += len(block)
            if nbytes > self.max_bytes:
                raise _Permanent(f"refused: the response ran past {limit} (no length announced)")
            sink(block)
        # http.client does not complain when the server closes early.
        if expected is not None and nbytes != expected:
            raise _Transient(f"connection closed after {nbytes} of {expected} bytes")
        return nbytes

    def delay(self, attempt: int) -> float:
        """Wait before retry number ``attempt`` (1, 2, ...) [s].

        Drawn uniformly between half and all of ``min(backoff * 2**(attempt-1),
        max_backoff)``, so that transfers that failed together do not all
        come back at the same instant.
        """
        full = min(self.backoff * 2 ** (attempt - 1), self.max_backoff)
        return full * (0.5 + 0.5 * self._rng.random())

    def with_retries(self, what: str, action):
        """Run ``action()``; retry transient failures with jittered exponential backoff.

        ``action`` raises :class:`_Transient` (or a network error) for failures
        worth retrying and anything else for permanent ones. Returns its value,
        or raises :class:`_Transient` with the last reason once retries are
        spent, or when a 429/503 asks (Retry-After) for a longer wait than
        ``max_backoff``. Certificate and TLS set-up failures raise
        :class:`_Permanent` at once.
        """
        attempts = self.retries + 1
        for attempt in range(1, attempts + 1):
            asked = None
            try:
                return action()
            except urllib.error.HTTPError as exc:
                exc.close()  # releases the connection of the error response
                if exc.code not in RETRY_STATUS:
                    raise
                reason = f"HTTP {exc.code} {exc.reason}"
                if exc.code in RETRY_AFTER_STATUS and exc.headers is not None:
                    asked = retry_after_seconds(exc.headers.get("Retry-After"))
            except _Transient as exc:
                reason = str(exc)
            except (OSError, http.client.HTTPException) as exc:
                # URLError (refused, DNS), socket timeouts, resets, IncompleteRead.
                if _permanent_tls_error(exc):
                    raise _Permanent(f"TLS failure, not retried: {_describe(exc)}") from None
                reason = _describe(exc)
            if attempt == attempts:
                raise _Transient(f"{reason} (after {attempts} attempts)")
            wait = self.delay(attempt)
            if asked is not None:
                if asked > self.max_backoff:
                    raise _Transient(
                        f"{reason}; the server asks to retry after {asked:.0f} s (Retry-After), "
                        f"longer than mast.max_backoff = {self.max_backoff:g} s: not retried"
                    )
                wait = max(wait, asked)
            self.note(f"{what}: {reason}; retry {attempt}/{self.retries} in {wait:.3g} s")
            time.sleep(wait)


class _Transient(Exception):
    """A failure that may go away if the request is repeated."""


class _Permanent(Exception):
    """A failure that repeating cannot mend (bad certificate, downgrade redirect, oversize body)."""


class _NotLightCurve(ValueError):
    """A file that is not a usable Kepler light curve (raised by check_kepler_fits)."""


def _describe(exc: BaseException) -> str:
    """Short reason for a network error."""
    if isinstance(exc, urllib.error.URLError) and not isinstance(exc, urllib.error.HTTPError):
        exc = exc.reason if isinstance(exc.reason, BaseException) else exc
    if isinstance(exc, (socket.timeout, TimeoutError)):
        return "timed out"
    return f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------------------------------
# Integrity
# ---------------------------------------------------------------------------


#: Python's warning filters are process-wide, so two transfer threads checking files at once would
#: undo each other's ``catch_warnings`` (a checksum failure then only prints a warning): one at a time.
_FITS_CHECK_LOCK = threading.Lock()


def check_kepler_fits(path, name: str | None = None, layouts: dict | None = None) -> str:
    """Check that a file is an intact Kepler light curve and return its layout.

    The file must open as FITS, be complete and end with its last HDU (the
    archive's files are exactly the size of their HDUs, so trailing bytes,
    e.g. zeros a broken transfer padded the file with, mean a bad download),
    pass its CHECKSUM/DATASUM keywords where it has them (archive files do),
    and have a binary table with the light-curve columns and at least one
    row.  Its structure is walked from the headers first
    (:func:`phasemod.io.fits_structure.read_fits_bytes`), so junk or a file
    announcing more than :data:`DEFAULT_MAX_FILE_MB` is refused after a few
    kilobytes.

    Parameters
    ----------
    path : str or pathlib.Path
        A FITS file.
    name : str, optional
        Name to use in error messages (default: the file's own name).
    layouts : dict, optional
        Layout name -> required columns (default :data:`REQUIRED_COLUMNS`,
        Kepler's; :data:`TESS_REQUIRED_COLUMNS` for TESS files).

    Returns
    -------
    str
        ``"modern"`` (TIME, PDCSAP_FLUX, SAP_QUALITY) or ``"legacy"``
        (barytime, ap_corr_flux); with ``layouts``, its key.

    Raises
    ------
    ValueError
        The message names the file and says what is wrong.
    """
    path = Path(path)
    label = name or path.name
    layouts = REQUIRED_COLUMNS if layouts is None else layouts
    try:
        with _FITS_CHECK_LOCK, warnings.catch_warnings():
            # Later filters take precedence: ignore harmless header warnings of
            # old files, but make truncation and checksum failures errors.
            warnings.filterwarnings("ignore")
            for pattern in ("(?s).*truncated", "(?s).*[Cc]hecksum verification failed",
                            "(?s).*[Dd]atasum verification failed"):
                warnings.filterwarnings("error", message=pattern)
            try:
                raw, _ = read_fits_bytes(path, int(DEFAULT_MAX_FILE_MB * 1e6))
            except IngestError as exc:
                detail = str(exc).removeprefix(f"{path}: ")
                raise _NotLightCurve(f"{label}: not a readable FITS file, damaged or truncated ({detail})") from None
            # From memory: astropy can leave a file handle open when it fails half-way.
            with fits.open(io.BytesIO(raw), memmap=False, checksum=True) as hdul:
                for hdu in hdul:
                    _ = hdu.data  # reads everything, so a short file fails here
                tables = [h for h in hdul[1:] if isinstance(h, fits.BinTableHDU)]
                if not tables:
                    raise _NotLightCurve(f"{label}: no binary-table extension")
                table = tables[0]
                columns = {c.upper() for c in table.columns.names}
                for layout, required in layouts.items():
                    if all(c in columns for c in required):
                        if table.data is None or len(table.data) == 0:
                            raise _NotLightCurve(f"{label}: light-curve table has no rows")
                        return layout
                wanted = " (or ".join(", ".join(cols) + f" [{key}]" for key, cols in layouts.items())
                raise _NotLightCurve(
                    f"{label}: table {table.name!r} lacks the columns "
                    f"{wanted}{')' * (len(layouts) - 1)}; has {sorted(columns)[:8]}"
                )
    except _NotLightCurve:
        raise
    except Warning as exc:
        text = " ".join(str(exc).split())
        raise ValueError(f"{label}: FITS file is corrupt or truncated ({text})") from None
    except Exception as exc:  # astropy raises OSError, ValueError, TypeError, ... on garbage
        text = " ".join(str(exc).split())[:200]
        raise ValueError(
            f"{label}: not a readable FITS file, damaged or truncated ({type(exc).__name__}: {text})"
        ) from None


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# ---------------------------------------------------------------------------
# Cache manifest
# ---------------------------------------------------------------------------


def _lock(fd: int) -> None:
    """Hold an exclusive lock on an open ``.part`` file: it marks the file as being written.

    The lock goes with the file descriptor, so it ends when the writer closes
    the file or dies. Where the file system has no locks, age alone tells.
    """
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            pass


def _locked(path: str) -> bool:
    """True if some process holds the lock of :func:`_lock` on ``path``."""
    if fcntl is None:
        return False
    try:
        # Read-write: where flock is emulated by POSIX locks (NFS), LOCK_EX needs it.
        fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return True  # cannot tell: leave it alone
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False  # no locks on this file system: age alone decides
    finally:
        os.close(fd)
    return False


def clean_stale_parts(directory, max_age: float = DEFAULT_STALE_PART_AGE) -> list[str]:
    """Remove the temporary ``.part`` files that killed downloads left in a cache directory.

    A transfer writes into ``.{name}.XXXXXXXX.part``, holds a lock on it while
    writing and renames or removes it when done, so only a download that was
    killed leaves one. Such a file is removed when no process holds its lock
    and it was last written more than ``max_age`` seconds ago (a live
    transfer writes at least once per read timeout, so the age also protects
    it where locks are not shared, e.g. between hosts on some network file
    systems).

    Parameters
    ----------
    directory : str or pathlib.Path
        One star's cache directory (``{cache_dir}/{kic9}``); missing is fine.
    max_age : float, optional
        Age [s] of the last write after which an unlocked ``.part`` file is stale.

    Returns
    -------
    list of str
        Names of the files removed.
    """
    try:
        entries = list(os.scandir(directory))
    except FileNotFoundError:
        return []
    now = time.time()
    removed = []
    for entry in entries:
        if not _PART_NAME.match(entry.name):
            continue
        try:
            info = entry.stat(follow_symlinks=False)
        except FileNotFoundError:
            continue  # finished meanwhile
        if not stat.S_ISREG(info.st_mode) or now - info.st_mtime <= max_age or _locked(entry.path):
            continue
        try:
            os.unlink(entry.path)
        except FileNotFoundError:
            continue
        except OSError as exc:  # e.g. another user's file on shared storage: not ours to fix
            logger.warning("cannot remove stale %s: %s", entry.path, exc)
            continue
        removed.append(entry.name)
    return sorted(removed)


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        _lock(fd)
        as_if_created(tmp)  # a cache shared by a group: readable as an ordinary file (not mkstemp's 0600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        _remove(tmp)
        raise


def _remove(path) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def _read_manifest(directory: Path, pattern=_LLC_NAME) -> dict | None:
    """The cache manifest, or None if absent or unreadable (then we list again)."""
    try:
        manifest = json.loads((directory / MANIFEST_NAME).read_text())
        files = manifest["files"]
        if isinstance(files, dict) and all(pattern.match(n) for n in files):
            return manifest
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return None


# ---------------------------------------------------------------------------
# The download
# ---------------------------------------------------------------------------


def download_kepler_lightcurves(
    kic,
    cache_dir,
    base_url: str = DEFAULT_BASE_URL,
    timeout=DEFAULT_TIMEOUT,
    retries: int = DEFAULT_RETRIES,
    backoff: float = DEFAULT_BACKOFF,
    max_workers: int = DEFAULT_MAX_WORKERS,
    log=None,
    refresh: bool = False,
    allow_partial: bool = False,
    deadline: float = DEFAULT_DEADLINE,
    max_file_mb: float = DEFAULT_MAX_FILE_MB,
    max_backoff: float = DEFAULT_MAX_BACKOFF,
    stale_part_age: float = DEFAULT_STALE_PART_AGE,
    offline: bool = False,
) -> DownloadResult:
    """Fetch all long-cadence light-curve files of one Kepler star.

    Parameters
    ----------
    kic : int or str
        Kepler ID (``9651065``, ``"KIC 9651065"``, ...).
    cache_dir : str or pathlib.Path
        Cache root; files go to ``{cache_dir}/{kic9}/{file name}``.
    base_url : str, optional
        Root of the archive tree (default :data:`DEFAULT_BASE_URL`).
    timeout : float or (float, float), optional
        Socket timeouts [s]: one number for both, or (connect, read). The read
        timeout bounds each wait for data, not the whole transfer (see ``deadline``).
    retries : int, optional
        Retries after a transient failure (timeout, dropped connection, HTTP
        408/429/5xx), per request. Certificate failures, redirects from https
        to http and oversize files are not retried.
    backoff : float, optional
        Base delay [s]; retry n waits between half and all of
        ``backoff * 2**(n-1)`` (at most ``max_backoff``), or longer if a 429
        or 503 response's ``Retry-After`` asks for it.
    max_workers : int, optional
        Most files transferred at the same time.
    log : callable or logging.Logger, optional
        Receives progress messages (``print`` works); default: this module's logger.
    refresh : bool, optional
        Ignore the cache manifest and list the archive directory again (files
        already in the cache are still not downloaded again).
    allow_partial : bool, optional
        Return normally when some (not all) files failed; ``n_failed`` and
        ``failed`` say which. By default any failed file fails the target.
    deadline : float, optional
        Overall limit of one request [s], from connection to the last byte
        (a retry starts a new one). Default :data:`DEFAULT_DEADLINE`.
    max_file_mb : float, optional
        Largest response accepted [MB = 1e6 bytes], listing or file: a larger
        announced ``Content-Length`` is refused before the body is read, a
        body without one is cut off when it passes the cap; neither is
        retried. Default :data:`DEFAULT_MAX_FILE_MB`.
    max_backoff : float, optional
        Longest wait between retries [s]; a 429/503 whose ``Retry-After`` asks
        for more fails the file at once.
    stale_part_age : float, optional
        ``.part`` files in the star's cache directory that are unlocked and
        were last written longer ago than this [s] are removed first
        (:func:`clean_stale_parts`).
    offline : bool, optional
        Read the cache only (compute nodes without internet): the files the
        star's manifest lists and that are intact on disk. No connection is
        opened and nothing in the cache is written or removed; fill the cache
        beforehand with :func:`download_targets` (``snakemake download``).
        The network settings are then unused.

    Returns
    -------
    DownloadResult

    Raises
    ------
    DownloadError
        The star has no long-cadence data at ``base_url`` (HTTP 404 or no
        ``_llc.fits`` files listed), the archive kept failing after the
        retries, a file arrived corrupt twice, or a response was refused
        (too large, an untrusted certificate, a redirect leaving TLS). The message names the star,
        the URL and the reason; ``exc.result`` holds what was achieved.
        Offline: the star is not in the cache (no manifest of a complete
        download) or a file it lists is missing or damaged there.
    """
    kic_int = normalize_kic(kic)
    name9 = f"{kic_int:09d}"
    url = target_url(kic_int, base_url)
    directory = Path(cache_dir) / name9
    result = DownloadResult(kic=kic_int, url=url)
    note = _make_note(result, f"KIC {kic_int}", log)
    max_workers = _check_workers(max_workers)
    if offline:
        if refresh:
            raise ValueError("refresh lists the archive again, which offline mode cannot do")
        return _from_cache(directory, result, note, allow_partial)
    client = _online_client(directory, note, timeout, retries, backoff, deadline, max_file_mb, max_backoff,
                            stale_part_age)

    manifest = None if refresh else _read_manifest(directory)
    if manifest is not None and manifest.get("complete"):
        names = sorted(manifest["files"])
        known = manifest["files"]
        note(f"using cached list of {len(names)} long-cadence files ({directory / MANIFEST_NAME})")
    else:
        names = _list_target(client, kic_int, url, note, result)
        known = manifest["files"] if manifest else {}

    directory.mkdir(parents=True, exist_ok=True)
    to_fetch = _keep_cached(directory, names, known, check_kepler_fits, result, note)
    _fetch_all(to_fetch, functools.partial(_fetch_verified, client, url, directory, note), max_workers, result,
               note)

    result.paths = [directory / n for n in names if n in result.sha256]
    complete = not result.failed
    manifest_out = {
        "kic": kic_int,
        "url": url,
        "complete": complete,
        "files": {n: result.sha256[n] for n in names if n in result.sha256},
        "written_by": f"phasemod {__version__}",
    }
    _atomic_write_bytes(directory / MANIFEST_NAME, json.dumps(manifest_out, indent=1).encode())
    note(
        f"{len(result.paths)} of {len(names)} long-cadence files ready "
        f"({result.n_downloaded} downloaded, {result.n_cached} cached, {result.n_failed} failed)"
    )

    if result.failed and (not allow_partial or not result.paths):
        first = next(iter(result.failed.items()))
        raise DownloadError(
            f"KIC {kic_int}: {result.n_failed} of {len(names)} long-cadence files could not be "
            f"fetched from {url}; first: {first[0]}: {first[1]}",
            result,
        )
    return result


def _from_cache(directory: Path, result: DownloadResult, note, allow_partial: bool) -> DownloadResult:
    """The offline path of :func:`download_kepler_lightcurves`: the star's verified cache, read only.

    A file counts when it is present and its SHA-256 is the one the manifest
    recorded after a verified download (else it is checked as FITS, as online).
    """
    kic = result.kic
    advice = "run `snakemake download` on a node with internet first (mast.offline is set)"
    manifest = _read_manifest(directory)
    if manifest is None or not manifest["files"]:
        raise DownloadError(f"KIC {kic}: not in the cache {directory} (no {MANIFEST_NAME}): {advice}", result)
    if not manifest.get("complete") and not allow_partial:
        raise DownloadError(
            f"KIC {kic}: not in the cache {directory}: its last download was incomplete "
            f"({MANIFEST_NAME} says so): {advice}",
            result,
        )
    names = sorted(manifest["files"])
    _read_cached(directory, names, manifest["files"], check_kepler_fits, result, note)
    result.paths = [directory / n for n in names if n in result.sha256]
    note(f"offline: {len(result.paths)} of {len(names)} long-cadence files read from the cache ({directory})")
    if result.failed and (not allow_partial or not result.paths):
        first = next(iter(result.failed.items()))
        raise DownloadError(
            f"KIC {kic}: not in the cache {directory}: {result.n_failed} of {len(names)} long-cadence "
            f"files are missing or damaged (first: {first[0]}: {first[1]}): {advice}",
            result,
        )
    return result


#: Columns of the table :func:`download_targets` returns (``tic``: TESS stars, ``kic`` then missing).
REPORT_COLUMNS = ("kic", "files", "downloaded", "status", "reason", "tic")


def download_targets(kics: Iterable, cache_dir, log=None, *, tics: Iterable = (), tic_sectors=None,
                     **settings) -> pd.DataFrame:
    """Download every star of a list into the cache, for a later offline survey.

    Meant for a node with internet (a cluster's login node: ``snakemake
    download``) before a survey on compute nodes that have none
    (``mast.offline``). Each star is fetched with
    :func:`download_kepler_lightcurves`, one after the other; a star that
    fails (not in the archive, the archive failing, a bad Kepler ID, a full
    disk) is reported and the next one is fetched.

    Parameters
    ----------
    kics : iterable
        Kepler IDs in any form :func:`normalize_kic` accepts; repeats are
        fetched once.
    cache_dir : str or pathlib.Path
        Cache root, as for :func:`download_kepler_lightcurves`.
    log : callable or logging.Logger, optional
        Receives progress messages (default: this module's logger).
    tics : iterable, optional
        TESS Input Catalog ids (:func:`normalize_tic`), fetched after the Kepler
        stars with :func:`download_tess_lightcurves`.
    tic_sectors : dict, optional
        TIC id -> the sectors to look in (a targets table's ``sectors`` column);
        default the ``tess_sectors`` setting.
    **settings
        The ``mast`` settings but ``cache_dir`` (:func:`split_settings` gives
        each downloader its own). ``offline`` is ignored: this is the step
        that goes online.

    Returns
    -------
    pandas.DataFrame
        One row per distinct star, in the order given, Kepler stars first (columns
        :data:`REPORT_COLUMNS`): ``kic`` (nullable int; missing where the
        value is not a Kepler ID, and for TESS stars), ``files`` (light-curve
        files ready in the cache), ``downloaded`` (of those, fetched now),
        ``status`` (``ok`` or ``failed``), ``reason`` (empty when ok) and ``tic``
        (nullable int, TESS stars).
    """
    kepler_settings, tess_settings = split_settings({**settings, "offline": False})
    settings = kepler_settings
    sink = _make_sink(log)
    rows, seen = [], set()

    def row(kic, got, status, reason):
        files, downloaded = (len(got.paths), got.n_downloaded) if got is not None else (0, 0)
        rows.append({"kic": kic, "files": files, "downloaded": downloaded, "status": status, "reason": reason})

    for value in kics:
        try:
            kic = normalize_kic(value)
        except DownloadError as exc:
            row(None, None, "failed", str(exc))
            continue
        if kic in seen:
            continue
        seen.add(kic)
        try:
            got = download_kepler_lightcurves(kic, cache_dir, log=log, **settings)
        except DownloadError as exc:
            row(kic, exc.result, "failed", str(exc))
        # Anything else (a full disk, a bug) is also that star's row: the other stars still get fetched.
        except Exception as exc:  # noqa: BLE001
            row(kic, None, "failed", f"{type(exc).__name__}: {exc}")
        else:
            row(kic, got, "ok", "; ".join(f"{n}: {r}" for n, r in got.failed.items()))
    seen_tic = set()
    for value in tics:
        before = len(rows)
        try:
            tic = normalize_tic(value)
        except DownloadError as exc:
            row(None, None, "failed", str(exc))
            rows[before]["tic"] = None
            continue
        if tic in seen_tic:
            continue
        seen_tic.add(tic)
        sectors = (tic_sectors or {}).get(tic)
        extra = {"sectors": sectors} if sectors else {}
        try:
            got = download_tess_lightcurves(tic, cache_dir, log=log, **{**tess_settings, **extra})
        except DownloadError as exc:
            row(None, exc.result, "failed", str(exc))
        except Exception as exc:  # noqa: BLE001 - as above: the other stars still get fetched
            row(None, None, "failed", f"{type(exc).__name__}: {exc}")
        else:
            row(None, got, "ok", "; ".join(f"{n}: {r}" for n, r in got.failed.items()))
        rows[before]["tic"] = tic
    table = pd.DataFrame(rows, columns=list(REPORT_COLUMNS))
    table = table.astype({"kic": "Int64", "files": "int64", "downloaded": "int64", "status": str, "reason": str,
                          "tic": "Int64"})
    failed = table["status"] == "failed"
    sink(f"download: {int((~failed).sum())} of {len(table)} stars in the cache {cache_dir}, {int(failed.sum())} failed")
    return table


def _make_sink(log):
    """A function(str) that forwards messages to ``log``."""
    if log is None:
        return logger.info
    if isinstance(log, logging.Logger):
        return log.info
    return log


def _make_note(result: DownloadResult, label: str, log):
    """A function(str) that records a message, prefixed with ``label``, in ``result`` and passes it on to ``log``."""
    sink = _make_sink(log)

    def note(message: str) -> None:
        message = f"{label}: {message}"
        result.messages.append(message)
        sink(message)

    return note


def _check_workers(max_workers) -> int:
    max_workers = int(max_workers)
    if max_workers < 1:
        raise ValueError("max_workers must be >= 1")
    return max_workers


def _online_client(directory: Path, note, timeout, retries, backoff, deadline, max_file_mb, max_backoff,
                   stale_part_age) -> _Client:
    """The HTTP client of one star's download, after the stale ``.part`` files of its cache folder are removed."""
    client = _Client(timeout, retries, backoff, note, deadline=deadline, max_file_mb=max_file_mb,
                     max_backoff=max_backoff)
    if float(stale_part_age) < 0:
        raise ValueError("stale_part_age must be >= 0")
    removed = clean_stale_parts(directory, float(stale_part_age))
    if removed:
        note(f"removed {len(removed)} stale temporary file(s) of killed downloads: {', '.join(removed)}")
    return client


def _keep_cached(directory: Path, names, known: dict, check, result: DownloadResult, note) -> list[str]:
    """Files already in the cache: keep those intact, return the names to fetch.

    A SHA-256 recorded (``known``) after a verified download is trusted; any
    other file is checked (``check``, the mission's FITS check) before it is
    kept, and an unusable one is removed now, so that no reader picks it up
    if the refetch fails.
    """
    to_fetch = []
    for name in names:
        path = directory / name
        if not path.is_file():
            to_fetch.append(name)
            continue
        digest = _sha256(path)
        reason = None
        if known.get(name) != digest:
            try:
                check(path)
            except ValueError as exc:
                reason = str(exc)
        if reason is None:
            result.sha256[name] = digest
            result.n_cached += 1
        else:
            note(f"cached file is unusable, fetching again: {reason}")
            _remove(path)
            to_fetch.append(name)
    return to_fetch


def _fetch_all(to_fetch, fetch, max_workers: int, result: DownloadResult, note) -> None:
    """Fetch the files ``to_fetch`` (``fetch(name)`` -> (SHA-256, reason)) in parallel, into ``result``."""
    if not to_fetch:
        return
    with ThreadPoolExecutor(max_workers=min(max_workers, len(to_fetch))) as pool:
        for name, (digest, reason) in zip(to_fetch, pool.map(fetch, to_fetch)):
            _record(result, name, digest, reason, "n_downloaded", note)


def _record(result: DownloadResult, name: str, digest, reason, counter: str, note) -> None:
    """One file's outcome: its SHA-256 and ``counter`` (``n_downloaded``, ``n_cached``) up, or a failure noted."""
    if reason is None:
        result.sha256[name] = digest
        setattr(result, counter, getattr(result, counter) + 1)
    else:
        result.failed[name] = reason
        result.n_failed += 1
        note(f"FAILED {name}: {reason}")


def _read_cached(directory: Path, names, recorded: dict, check, result: DownloadResult, note) -> None:
    """Offline: each file present and with the SHA-256 recorded (else passing ``check``) counts, the others fail."""
    for name in names:
        path = directory / name
        reason = None
        if not path.is_file():
            reason = "missing from the cache"
        else:
            digest = _sha256(path)
            if recorded[name] != digest:
                try:
                    check(path)
                except ValueError as exc:
                    reason = f"damaged in the cache: {exc}"
        _record(result, name, digest if reason is None else None, reason, "n_cached", note)


def _fetch_index(client: _Client, url: str) -> str:
    """One GET of an archive folder's listing, decoded (its charset, else UTF-8)."""
    blocks = []
    _, headers = client.get(url, blocks.append)
    charset = headers.get_content_charset() or "utf-8"
    try:
        codecs.lookup(charset)
    except LookupError:  # a charset Python does not know
        charset = "utf-8"
    return b"".join(blocks).decode(charset, errors="replace")


def _list_target(client: _Client, kic: int, url: str, note, result) -> list[str]:
    """Long-cadence file names in the star's archive directory."""
    try:
        html = client.with_retries(f"listing {url}", functools.partial(_fetch_index, client, url))
    except urllib.error.HTTPError as exc:
        if exc.code == 404:
            raise DownloadError(f"no Kepler long-cadence data for KIC {kic} at {url} (HTTP 404)", result)
        raise DownloadError(f"KIC {kic}: cannot list {url}: HTTP {exc.code} {exc.reason}", result)
    except (_Transient, _Permanent) as exc:
        raise DownloadError(f"KIC {kic}: cannot list {url}: {exc}", result)
    except ValueError as exc:  # malformed URL
        raise DownloadError(f"KIC {kic}: cannot list {url}: {exc}", result)

    names = parse_listing(html, kic)
    linked = set(_linked_names(html))
    if not names:
        raise DownloadError(
            f"no Kepler long-cadence data for KIC {kic} at {url}: the listing has no "
            f"kplr{kic:09d}-*_llc.fits files ({len(linked)} other links)",
            result,
        )
    n_short = sum(1 for n in linked if n.lower().endswith("_slc.fits"))
    note(f"{url} lists {len(names)} long-cadence files (short-cadence links skipped: {n_short})")
    return names


def _fetch_verified(client: _Client, url: str, directory: Path, note, name: str, check=None):
    """Download one file into the cache and check it (``check``, default :func:`check_kepler_fits`); fetch once more if corrupt.

    Returns
    -------
    (str or None, str or None)
        (SHA-256, None) on success, (None, reason) on failure.
    """
    file_url = url + urllib.parse.quote(name)
    final = directory / name
    reasons = []
    for attempt in (1, 2):
        try:
            tmp, digest, nbytes, seconds = client.with_retries(
                f"{name}", functools.partial(_transfer, client, file_url, directory, name)
            )
        except urllib.error.HTTPError as exc:
            return None, f"HTTP {exc.code} {exc.reason} for {file_url}"
        except (_Transient, _Permanent) as exc:
            return None, f"{exc} for {file_url}"
        except ValueError as exc:
            return None, f"{exc} for {file_url}"
        try:
            (check or check_kepler_fits)(tmp, name)
        except ValueError as exc:
            _remove(tmp)
            reasons.append(str(exc))
            if attempt == 1:
                note(f"downloaded file is corrupt, fetching once more: {exc}")
            continue
        os.replace(tmp, final)
        note(f"downloaded {name} ({nbytes} bytes in {seconds:.2f} s)")
        return digest, None
    return None, f"corrupt twice from {file_url}: {reasons[-1]}"


def _transfer(client: _Client, file_url: str, directory: Path, name: str):
    """One GET of ``file_url`` into a temporary file next to its final place.

    Returns (temporary path, SHA-256, bytes, seconds). The temporary file is
    fsynced; on any failure it is removed, so nothing partial stays behind.
    """
    start = time.monotonic()
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".part")
    try:
        _lock(fd)  # until closed: a live transfer's file is never taken for a stale one
        as_if_created(tmp)  # a cache shared by a group: readable as an ordinary file (not mkstemp's 0600)
        digest = hashlib.sha256()
        with os.fdopen(fd, "wb") as fh:

            def sink(block: bytes) -> None:
                fh.write(block)
                digest.update(block)

            nbytes, _ = client.get(file_url, sink)
            if nbytes == 0:
                raise _Transient("empty response")
            fh.flush()
            os.fsync(fh.fileno())
        return Path(tmp), digest.hexdigest(), nbytes, time.monotonic() - start
    except BaseException:
        _remove(tmp)
        raise


# ---------------------------------------------------------------------------
# TESS
# ---------------------------------------------------------------------------

#: Root of the archive's TESS mission tree (SPOC products under ``tid/``).
DEFAULT_TESS_BASE_URL = "https://archive.stsci.edu/missions/tess"
#: Root of the archive's high-level science products (``tess-spoc/``, ``qlp/``).
DEFAULT_HLSP_BASE_URL = "https://archive.stsci.edu/hlsps"
#: TESS light-curve products, in the order they are preferred for a sector: SPOC target
#: light curves (2 min, 20 s), then the FFI light curves of TESS-SPOC and QLP.
TESS_PRODUCTS = ("spoc", "tess-spoc", "qlp")
#: Default last sector searched when no sectors are given.
DEFAULT_TESS_MAX_SECTOR = int(_MAST["tess_max_sector"])

#: Columns a usable TESS light-curve table must have, per layout.
TESS_REQUIRED_COLUMNS = {
    "spoc": ("TIME", "PDCSAP_FLUX", "QUALITY"),
    "qlp": ("TIME", "SAP_FLUX", "QUALITY"),
}

#: The ``mast`` settings only the TESS downloader takes.
TESS_SETTINGS = ("tess_base_url", "hlsp_base_url", "tess_products", "tess_sectors", "tess_max_sector", "tess_fast")
#: The ``mast`` settings only the Kepler downloader takes.
KEPLER_ONLY_SETTINGS = ("base_url",)

_TESS_NAMES = {
    "spoc": re.compile(r"^tess(\d{13})-s(\d{4})-(\d{16})-(\d{4})-[a-z]_(lc|fast-lc)\.fits\Z", re.ASCII),
    "tess-spoc": re.compile(r"^hlsp_tess-spoc_tess_phot_(\d{16})-s(\d{4})_tess_v\d+_lc\.fits\Z", re.ASCII),
    "qlp": re.compile(r"^hlsp_qlp_tess_ffi_s(\d{4})-(\d{16})_tess_v\d+_llc\.fits\Z", re.ASCII),
}
_ANY_TESS_NAME = re.compile("|".join(f"(?:{p.pattern})" for p in _TESS_NAMES.values()), re.ASCII)


def split_settings(settings: dict) -> tuple[dict, dict]:
    """The ``mast`` settings as (Kepler downloader's keywords, TESS downloader's keywords)."""
    kepler = {k: v for k, v in settings.items() if k not in TESS_SETTINGS}
    tess = {k: v for k, v in settings.items() if k not in KEPLER_ONLY_SETTINGS}
    renames = {"tess_products": "products", "tess_sectors": "sectors", "tess_max_sector": "max_sector",
               "tess_fast": "fast"}
    return kepler, {renames.get(k, k): v for k, v in tess.items()}


def normalize_tic(tic) -> int:
    """A TESS Input Catalog id as a positive int (``261136679``, ``"TIC 261136679"``, ``"261136679.0"``)."""
    value = _catalogue_id(tic, r"^\s*tic[\s_-]*", "a TIC id")
    if not 0 < value < 10**16:
        raise DownloadError(f"TIC id out of range: {tic!r}")
    return value


def tess_sector_url(tic, sector: int, product: str = "spoc", base_url: str = DEFAULT_TESS_BASE_URL,
                    hlsp_base_url: str = DEFAULT_HLSP_BASE_URL) -> str:
    """The archive folder of one star's light curves of one sector and product (ends with ``/``).

    SPOC: ``{base}/tid/s{sector:04d}/{t[0:4]}/{t[4:8]}/{t[8:12]}/{t[12:16]}/``; TESS-SPOC:
    ``{hlsp}/tess-spoc/s{sector:04d}/target/{...}/``; QLP: ``{hlsp}/qlp/s{sector:04d}/{...}/``,
    ``t`` being the TIC id zero-padded to 16 digits.
    """
    t = f"{normalize_tic(tic):016d}"
    parts = f"{t[0:4]}/{t[4:8]}/{t[8:12]}/{t[12:16]}/"
    sector = int(sector)
    if product == "spoc":
        return f"{base_url.rstrip('/')}/tid/s{sector:04d}/{parts}"
    if product == "tess-spoc":
        return f"{hlsp_base_url.rstrip('/')}/tess-spoc/s{sector:04d}/target/{parts}"
    if product == "qlp":
        return f"{hlsp_base_url.rstrip('/')}/qlp/s{sector:04d}/{parts}"
    raise ValueError(f"unknown TESS product {product!r} (use one of {TESS_PRODUCTS})")


def parse_tess_listing(html: str, tic, product: str, sector: int | None = None, fast: bool = False) -> list[str]:
    """The star's light-curve files linked from one archive folder of ``product``.

    SPOC folders also hold target pixel files and validation reports (skipped) and, for
    some stars, 20-s light curves (``*_fast-lc.fits``, kept only with ``fast``).
    """
    want = f"{normalize_tic(tic):016d}"
    names = set()
    for name in _linked_names(html):
        match = _TESS_NAMES[product].match(name)
        if not match:
            continue
        groups = match.groups()
        tic_field, sector_field = {"spoc": (2, 1), "tess-spoc": (0, 1), "qlp": (1, 0)}[product]
        if groups[tic_field] != want or (sector is not None and int(groups[sector_field]) != int(sector)):
            continue
        if product == "spoc" and groups[4] == "fast-lc" and not fast:
            continue
        names.add(name)
    return sorted(names)


def check_tess_fits(path, name: str | None = None) -> str:
    """:func:`check_kepler_fits` for TESS files: intact FITS with a SPOC (PDCSAP_FLUX) or QLP (SAP_FLUX) table."""
    return check_kepler_fits(path, name, TESS_REQUIRED_COLUMNS)


def _sector_list(sectors, max_sector: int) -> list[int]:
    if sectors is None or (isinstance(sectors, str) and not sectors.strip()):
        return list(range(1, int(max_sector) + 1))
    if isinstance(sectors, (int, float)):
        return [int(sectors)]
    if isinstance(sectors, str):
        out = []
        for part in sectors.replace(",", ";").replace(" ", ";").split(";"):
            part = part.strip()
            if part and "-" in part[1:]:
                lo, hi = part.split("-", 1)
                out.extend(range(int(lo), int(hi) + 1))
            elif part:
                out.append(int(float(part)))
        sectors = out
    out = sorted({int(s) for s in sectors})
    if not out or out[0] < 1:
        raise ValueError(f"TESS sectors must be >= 1, got {sectors!r}")
    return out


def download_tess_lightcurves(
    tic,
    cache_dir,
    tess_base_url: str = DEFAULT_TESS_BASE_URL,
    hlsp_base_url: str = DEFAULT_HLSP_BASE_URL,
    products=TESS_PRODUCTS,
    sectors=None,
    max_sector: int = DEFAULT_TESS_MAX_SECTOR,
    fast: bool = False,
    timeout=DEFAULT_TIMEOUT,
    retries: int = DEFAULT_RETRIES,
    backoff: float = DEFAULT_BACKOFF,
    max_workers: int = DEFAULT_MAX_WORKERS,
    log=None,
    refresh: bool = False,
    allow_partial: bool = False,
    deadline: float = DEFAULT_DEADLINE,
    max_file_mb: float = DEFAULT_MAX_FILE_MB,
    max_backoff: float = DEFAULT_MAX_BACKOFF,
    stale_part_age: float = DEFAULT_STALE_PART_AGE,
    offline: bool = False,
) -> DownloadResult:
    """Fetch one TESS star's light curves, one product per sector, into the cache.

    For every sector asked for, the star's folder of each product
    (:func:`tess_sector_url`) is listed in the order of ``products`` until one
    has a light curve of the star (HTTP 404 or no file: not observed in that
    product); its files are fetched.  The readers keep one file per sector
    anyway (the shortest cadence), so a sector's later products are not
    fetched.  The cache, transfers, retries, size caps, checksums and offline
    mode are those of :func:`download_kepler_lightcurves`; files go to
    ``{cache_dir}/tic{tic:016d}/`` with a ``manifest.json`` that records the
    sectors and products searched (a later call that asks for more lists again).

    Parameters
    ----------
    tic : int or str
        TESS Input Catalog id.
    cache_dir : str or pathlib.Path
        Cache root (shared with the Kepler downloader).
    tess_base_url, hlsp_base_url : str, optional
        Roots of the archive's TESS mission tree and high-level products.
    products : sequence of {'spoc', 'tess-spoc', 'qlp'}, optional
        Products looked for, in order of preference.
    sectors : iterable of int or str, optional
        Sectors to look in (``"14-26"``, ``[40, 41]``); default 1 to ``max_sector``
        (one listing per sector and product: give the sectors where known).
    max_sector : int, optional
        Last sector searched when ``sectors`` is not given.
    fast : bool, optional
        Also fetch the SPOC 20-s light curves (``*_fast-lc.fits``, ~6 times the size).
    timeout, retries, backoff, max_workers, log, refresh, allow_partial, deadline, max_file_mb, \
max_backoff, stale_part_age, offline
        As :func:`download_kepler_lightcurves`.

    Returns
    -------
    DownloadResult
        ``tic`` set, ``kic`` None; ``sectors``: sector -> product of the files.

    Raises
    ------
    DownloadError
        No light curve of the star in any sector searched; a listing that kept
        failing (other than 404); files that could not be fetched; offline and
        not in the cache.
    """
    tic_int = normalize_tic(tic)
    label = f"TIC {tic_int}"
    wanted_products = [str(p) for p in products]
    bad = [p for p in wanted_products if p not in TESS_PRODUCTS]
    if bad or not wanted_products:
        raise ValueError(f"tess_products must be a non-empty list of {TESS_PRODUCTS}, got {list(products)!r}")
    wanted_sectors = _sector_list(sectors, max_sector)
    directory = Path(cache_dir) / f"tic{tic_int:016d}"
    result = DownloadResult(kic=None, url=tess_sector_url(tic_int, wanted_sectors[0], wanted_products[0],
                                                          tess_base_url, hlsp_base_url), tic=tic_int)
    note = _make_note(result, label, log)
    max_workers = _check_workers(max_workers)
    manifest = None if refresh else _read_manifest(directory, _ANY_TESS_NAME)
    covered = bool(manifest and manifest.get("complete")
                   and set(wanted_sectors) <= set(manifest.get("sectors_searched", []))
                   and wanted_products == manifest.get("products") and bool(fast) == bool(manifest.get("fast")))
    if offline:
        if refresh:
            raise ValueError("refresh lists the archive again, which offline mode cannot do")
        return _tess_from_cache(directory, manifest, covered, result, note, allow_partial, wanted_sectors)

    client = _online_client(directory, note, timeout, retries, backoff, deadline, max_file_mb, max_backoff,
                            stale_part_age)

    if covered:
        urls = {n: u for n, u in manifest["urls"].items() if int(manifest["file_sectors"][n]) in wanted_sectors}
        found = {int(s): p for s, p in manifest["sectors"].items() if int(s) in wanted_sectors}
        file_sector = {n: int(manifest["file_sectors"][n]) for n in urls}
        known = manifest["files"]
        note(f"using cached list of {len(urls)} light-curve files in {len(found)} sectors "
             f"({directory / MANIFEST_NAME})")
    else:
        urls, found, file_sector = _list_tess(client, tic_int, wanted_sectors, wanted_products, tess_base_url,
                                              hlsp_base_url, fast, max_workers, note, result)
        known = manifest["files"] if manifest else {}
    names = sorted(urls)

    directory.mkdir(parents=True, exist_ok=True)
    to_fetch = _keep_cached(directory, names, known, check_tess_fits, result, note)

    def fetch(name):
        return _fetch_verified(client, urls[name], directory, note, name, check_tess_fits)

    _fetch_all(to_fetch, fetch, max_workers, result, note)

    result.paths = [directory / n for n in names if n in result.sha256]
    result.sectors = {s: found[s] for s in sorted(found)}
    complete = not result.failed
    searched = sorted(set(wanted_sectors) | (set(manifest.get("sectors_searched", [])) if covered else set()))
    manifest_out = {
        "tic": tic_int,
        "complete": complete,
        "products": wanted_products,
        "fast": bool(fast),
        "sectors_searched": searched,
        "sectors": {str(s): p for s, p in sorted(found.items())},
        "files": {n: result.sha256[n] for n in names if n in result.sha256},
        "urls": {n: urls[n] for n in names if n in result.sha256},
        "file_sectors": {n: file_sector[n] for n in names if n in result.sha256},
        "written_by": f"phasemod {__version__}",
    }
    _atomic_write_bytes(directory / MANIFEST_NAME, json.dumps(manifest_out, indent=1).encode())
    note(f"{len(result.paths)} of {len(names)} light-curve files ready in {len(found)} sectors "
         f"({result.n_downloaded} downloaded, {result.n_cached} cached, {result.n_failed} failed)")
    if result.failed and (not allow_partial or not result.paths):
        first = next(iter(result.failed.items()))
        raise DownloadError(f"{label}: {result.n_failed} of {len(names)} light-curve files could not be fetched; "
                            f"first: {first[0]}: {first[1]}", result)
    return result


def _list_tess(client, tic, sectors, products, base_url, hlsp_base_url, fast, max_workers, note, result):
    """List the star's folders sector by sector: {name: folder url}, {sector: product}, {name: sector}."""

    def one_sector(sector):
        for product in products:
            url = tess_sector_url(tic, sector, product, base_url, hlsp_base_url)
            try:
                html = client.with_retries(f"listing {url}", functools.partial(_fetch_index, client, url))
            except urllib.error.HTTPError as exc:
                if exc.code == 404:
                    continue
                return sector, None, [], f"cannot list {url}: HTTP {exc.code} {exc.reason}"
            except (_Transient, _Permanent, ValueError) as exc:
                return sector, None, [], f"cannot list {url}: {exc}"
            names = parse_tess_listing(html, tic, product, sector, fast)
            if names:
                return sector, product, [(n, url) for n in names], None
        return sector, None, [], None

    urls, found, file_sector, errors = {}, {}, {}, []
    with ThreadPoolExecutor(max_workers=min(max_workers, len(sectors))) as pool:
        for sector, product, files, error in pool.map(one_sector, sectors):
            if error:
                errors.append(error)
            if product:
                found[sector] = product
                for name, url in files:
                    urls[name] = url
                    file_sector[name] = sector
    if errors:
        raise DownloadError(f"TIC {tic}: {len(errors)} archive folder(s) could not be listed; first: {errors[0]}",
                            result)
    if not found:
        raise DownloadError(f"no TESS light curves for TIC {tic} in sectors {sectors[0]}-{sectors[-1]} "
                            f"({', '.join(products)}; HTTP 404 or no light-curve file)", result)
    note(f"light curves in {len(found)} of {len(sectors)} sectors searched: "
         + ", ".join(f"s{s}: {p}" for s, p in sorted(found.items())))
    return urls, found, file_sector


def _tess_from_cache(directory, manifest, covered, result, note, allow_partial, sectors):
    """The offline path of :func:`download_tess_lightcurves`: the star's verified cache, read only."""
    label = f"TIC {result.tic}"
    advice = "run `snakemake download` on a node with internet first (mast.offline is set)"
    if manifest is None or not manifest["files"]:
        raise DownloadError(f"{label}: not in the cache {directory} (no {MANIFEST_NAME}): {advice}", result)
    if not covered and not (allow_partial and manifest.get("files")):
        raise DownloadError(f"{label}: not in the cache {directory}: its last download was incomplete or searched "
                            f"other sectors or products ({MANIFEST_NAME} says so): {advice}", result)
    names = sorted(n for n in manifest["files"] if int(manifest["file_sectors"][n]) in sectors)
    _read_cached(directory, names, manifest["files"], check_tess_fits, result, note)
    result.paths = [directory / n for n in names if n in result.sha256]
    result.sectors = {int(s): p for s, p in manifest["sectors"].items() if int(s) in sectors}
    note(f"offline: {len(result.paths)} of {len(names)} light-curve files read from the cache ({directory})")
    if (result.failed and (not allow_partial or not result.paths)) or not names:
        first = next(iter(result.failed.items()), ("-", "no files of these sectors"))
        raise DownloadError(f"{label}: not in the cache {directory}: {result.n_failed} of {len(names)} files are "
                            f"missing or damaged (first: {first[0]}: {first[1]}): {advice}", result)
    return result
