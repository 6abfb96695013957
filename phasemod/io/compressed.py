"""Text inputs that may be compressed: gzip, xz or bzip2, told by their first bytes.

A light curve or RV table is often kept compressed (``lc.txt.gz``, ``lc.txt.xz``);
the text readers take the decompressed bytes from :func:`read_text_bytes`,
whatever the file is called.  Decompression is capped so that a small
malicious file cannot fill the memory.
"""

from __future__ import annotations

import bz2
import gzip
import lzma
from pathlib import Path

__all__ = ["MAX_DECOMPRESSED_BYTES", "COMPRESSIONS", "compression_of", "read_text_bytes"]

#: The most bytes one compressed text input may decompress to (2 GiB).
MAX_DECOMPRESSED_BYTES = 2 * 1024**3

#: Compression formats by their magic bytes, and the module that opens them.
COMPRESSIONS = {
    "gzip": (b"\x1f\x8b", gzip),
    "xz": (b"\xfd7zXZ\x00", lzma),
    "bzip2": (b"BZh", bz2),
}


def compression_of(head: bytes) -> str | None:
    """``"gzip"``, ``"xz"``, ``"bzip2"`` or None, from a file's first bytes."""
    for name, (magic, _) in COMPRESSIONS.items():
        if head.startswith(magic):
            return name
    return None


def read_text_bytes(path, limit: int = MAX_DECOMPRESSED_BYTES) -> bytes:
    """The bytes of a text file, decompressed if it is gzip, xz or bzip2.

    Parameters
    ----------
    path : str or pathlib.Path
    limit : int, optional
        Most bytes a compressed file may decompress to.

    Returns
    -------
    bytes

    Raises
    ------
    OSError
        The file cannot be read.
    ValueError
        A compressed file that is corrupt, truncated, or larger than ``limit`` when decompressed.
    """
    path = Path(path)
    with open(path, "rb") as fh:
        kind = compression_of(fh.read(6))
    if kind is None:
        return path.read_bytes()
    opener = COMPRESSIONS[kind][1]
    try:
        with opener.open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except (OSError, EOFError, lzma.LZMAError) as exc:
        raise ValueError(f"{path}: corrupt or truncated {kind} file ({exc})") from None
    if len(data) > limit:
        raise ValueError(f"{path}: decompresses to more than {limit} bytes")
    return data
