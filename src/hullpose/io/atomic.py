"""Files written atomically: to a temporary file beside the target, then renamed over it, so that a crash
midway leaves the old file (or none), never a truncated one. Every final output of hullpose goes this way."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable


def write_atomically(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write`` on a temporary file next to ``path`` (same suffix, so writers that go by it still
    work), then rename it over ``path``; the temporary file is removed if ``write`` fails."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`write_atomically`), newlines as given."""
    write_atomically(path, lambda tmp: tmp.write_text(text, newline=""))
