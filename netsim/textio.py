"""Reading a user's text file safely: bounded in size, any common encoding, one-line errors.

Test data and results come from many tools: UTF-8 (with or without a byte-order mark), UTF-16
with a byte-order mark (Windows exports), or 8-bit Latin-1 / Windows-1252 text.  :func:`read_text`
decodes all of these; binary data, a folder, a device or a FIFO (``/dev/zero``) and files larger
than :data:`MAX_BYTES` are refused with a :class:`~netsim.errors.NetsimError` instead of a
``UnicodeDecodeError``, an endless read or a ``MemoryError``.
"""

from __future__ import annotations

import codecs
import os
import stat
from pathlib import Path

from netsim.errors import NetsimError

MAX_BYTES = 50 * 2**20  # about 2 million samples of a two-column CSV
# C0 control characters that never occur in text (tab, LF, VT, FF, CR do), and DEL: deleted
_CONTROL = dict.fromkeys([c for c in range(32) if c not in (9, 10, 11, 12, 13)] + [127])


def read_text(path: str | Path, what: str = "file", max_bytes: int = MAX_BYTES) -> str:
    """The text of the regular file ``path``; ``what`` names it in messages ("pulse CSV")."""
    p = Path(path)
    src = str(p)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise NetsimError("no such file", src) from None
    except OSError as exc:
        raise NetsimError(f"cannot read the {what}: {exc.strerror}", src) from None
    if stat.S_ISDIR(st.st_mode):
        raise NetsimError(f"is a folder; netsim expected the {what} here", src)
    if not stat.S_ISREG(st.st_mode):
        raise NetsimError(f"is not a regular file (a device or a pipe); give a {what}", src)
    too_big = NetsimError(
        f"is larger than the {max_bytes / 2**20:g} MB netsim reads as a {what} "
        f"({st.st_size / 2**20:.0f} MB); cut or decimate it first",
        src,
    )
    if st.st_size > max_bytes:
        raise too_big
    try:
        with open(p, "rb") as fh:
            raw = fh.read(min(st.st_size, max_bytes) + 1)  # read(n) allocates n bytes
    except OSError as exc:
        raise NetsimError(f"cannot read the {what}: {exc.strerror}", src) from None
    if len(raw) > max_bytes:  # it grew since the stat
        raise too_big
    return decode(raw, src, what)


def decode(raw: bytes, src: str, what: str = "file") -> str:
    """Text from bytes: UTF-8 (BOM or not), UTF-16 with a BOM, else Latin-1; never binary."""
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        try:
            text = raw.decode("utf-16")
        except UnicodeDecodeError as exc:
            raise NetsimError(
                f"is not valid UTF-16 text (byte {exc.start}); save the {what} as UTF-8", src
            ) from None
    else:
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            # plain 8-bit text (Latin-1, Windows-1252): every byte is a character
            text = raw.decode("latin-1")
    sample = text[:65536]
    controls = len(sample) - len(sample.translate(_CONTROL))
    if "\0" in sample or controls > len(sample) // 100:
        raise NetsimError(
            f"is not a text file (binary data, or UTF-16 without a byte-order mark); "
            f"save the {what} as UTF-8 or Latin-1 text",
            src,
        )
    return text
