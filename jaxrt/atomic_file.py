"""Replace a file in one step: a reader (a resumed run, a plot script, another
process) sees the old content or the new, never half of a file."""

from __future__ import annotations

import os
import threading
from pathlib import Path

__all__ = ["replace_file"]


def replace_file(path: str | os.PathLike, data: str | bytes) -> None:
    """Write `data` (text as UTF-8, its newlines untranslated) to a temporary file
    beside `path` and rename it over `path`.  The temporary name holds the process and thread, so concurrent
    writers of one path never share it; the last rename wins."""
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}-{threading.get_ident()}.tmp")
    try:
        tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
