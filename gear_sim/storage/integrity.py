"""Is a recording all there and undamaged?  The checks every reader makes before it believes a file.

:func:`check_complete` finds the footer and the closing magic, or else walks
the records (:mod:`.records`) to name the byte where the file is cut off or
damaged.  :func:`check_summary_crc` checks the footer's summary CRC, which
mcap's reader does not check (``mcap.reader`` 1.6 reads the footer's
``summary_crc`` and never compares it).  Every error is a
:class:`BagReadError` with the command that rebuilds a valid file from the
intact chunks (no ROS imports).  On a cut-off file mcap's ``SeekingReader``
reads the last bytes as a footer and reports a record length out of range;
:func:`check_complete` names the byte instead (``test_sim_storage_reader``).
"""
from __future__ import annotations

import mmap
import os
import struct
import zlib
from pathlib import Path
from typing import Optional

from mcap.opcode import Opcode
from mcap.stream_reader import MAGIC_SIZE
from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC

from gear_sim.storage.records import RecordCut, is_record_type, opcode_name, walk


class BagReadError(RuntimeError):
    """A recording cannot be read (missing, not MCAP, no summary, ...)."""


#: the footer record: opcode, length, summary_start, summary_offset_start, summary_crc
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4


def recover_hint(p: Path) -> str:
    """The command that makes a valid file of every intact chunk of ``p``."""
    return f"'gear-sim recover {p} -o FIXED.mcap' writes a valid file of every intact chunk, skipping the damaged ones"


def _footer(f, size: int) -> Optional[bytes]:
    """The footer record that ends at the closing magic of the ``size``-byte file ``f``, if one is there."""
    footer_at = size - MAGIC_SIZE - _FOOTER_SIZE
    if footer_at < MAGIC_SIZE:
        return None
    f.seek(footer_at)
    footer = f.read(_FOOTER_SIZE)
    f.seek(0)
    if (len(footer) == _FOOTER_SIZE and footer[0] == Opcode.FOOTER
            and struct.unpack_from("<Q", footer, 1)[0] == _FOOTER_SIZE - 9):
        return footer
    return None


def check_complete(p: Path, f) -> None:
    """Check that ``f`` is an MCAP file that is all there: the magic at both ends and a footer.

    A file cut off (a copy interrupted, a full disk, a kill) makes mcap's seeking reader read
    the last bytes as a footer and report a nonsense record length; this names the byte where
    the file is cut off or damaged instead. Leaves ``f`` at offset 0.

    Raises
    ------
    BagReadError : empty, not MCAP, or cut off / damaged (with the record and byte offset and
    the ``gear-sim recover`` command).
    """
    size = os.fstat(f.fileno()).st_size
    if size == 0:
        raise BagReadError(f"{p}: empty file (0 bytes): not an MCAP recording")
    f.seek(0)
    head = f.read(MAGIC_SIZE)
    f.seek(0)
    if not MCAP_MAGIC.startswith(head):
        raise BagReadError(f"{p}: not an MCAP file (it does not start with the MCAP magic)")
    if size < MAGIC_SIZE:
        raise BagReadError(f"{p}: cut off at byte {size}: the file ends inside the MCAP magic; "
                           "not a usable recording")
    f.seek(size - MAGIC_SIZE)
    tail = f.read(MAGIC_SIZE)
    if tail == MCAP_MAGIC and _footer(f, size) is not None:
        return
    f.seek(0)
    raise BagReadError(f"{p}: cut off or damaged {_where_cut(f, size)}; {recover_hint(p)}")


def _where_cut(f, size: int) -> str:
    """Where a file without its footer goes wrong, walking its records from the start."""
    with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        try:
            for pos, opcode, length in walk(mm, MAGIC_SIZE, size):
                if not is_record_type(opcode):
                    return f"at byte {pos}: no valid record there ({opcode_name(opcode)})"
                if opcode == Opcode.FOOTER:
                    return f"at byte {pos + 9 + length}: the footer is not followed by the closing MCAP magic"
        except RecordCut as cut:
            if cut.opcode is None:
                return f"at byte {cut.pos}: the file ends inside a record header ({cut.have} of 9 bytes)"
            if not is_record_type(cut.opcode):
                return f"at byte {cut.pos}: no valid record there ({opcode_name(cut.opcode)})"
            return (f"at byte {cut.pos}: the file ends inside a {opcode_name(cut.opcode)} record "
                    f"({cut.have} of its {cut.need} bytes are there)")
    return f"at byte {size}: the file ends after a complete record but has no footer"


def summary_crc(buf, summary_start: int, footer_at: int) -> int:
    """What the footer at ``footer_at`` of ``buf`` (bytes, mmap) should hold as its summary CRC: crc32 of
    the summary section and of the footer up to that field."""
    return zlib.crc32(buf[summary_start:footer_at + _FOOTER_SIZE - 4])


def check_summary_crc(p: Path, f) -> None:
    """Check the footer's summary CRC (crc32 of the summary section and the footer up to the CRC).

    Does nothing for a file without a footer, a summary or a summary CRC (the reader
    reports those itself); leaves ``f`` at offset 0.

    Raises
    ------
    BagReadError : the CRC does not match, naming the byte range of the summary.
    """
    size = os.fstat(f.fileno()).st_size
    footer_at = size - MAGIC_SIZE - _FOOTER_SIZE
    footer = _footer(f, size)
    if footer is None:
        return
    summary_start, _, stored = struct.unpack_from("<QQI", footer, 9)
    if stored == 0 or summary_start == 0:
        return
    if not MAGIC_SIZE <= summary_start <= footer_at:
        raise BagReadError(f"{p}: damaged footer at byte {footer_at}: summary start {summary_start} is outside "
                           f"the file; {recover_hint(p)}")
    with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        crc = summary_crc(mm, summary_start, footer_at)
    if crc != stored:
        raise BagReadError(f"{p}: damaged: the summary section (bytes {summary_start}-{footer_at + _FOOTER_SIZE}) "
                           f"fails its CRC check (stored {stored:#010x}, computed {crc:#010x}); {recover_hint(p)}")
