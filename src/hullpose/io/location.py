"""Where a capture lives: a local path or a URL that fsspec understands.

A cluster's workers open the capture themselves from shared storage, so a capture is named by a path or
a URL (``file:///data/walk``) that every machine resolves the same way. Frames are decoded by OpenCV,
which reads local files only, so the URL must resolve to a local (or mounted) folder.
"""

from __future__ import annotations

from pathlib import Path

from hullpose.errors import CaptureError


def is_url(location: str | Path) -> bool:
    """Whether ``location`` is a URL (``protocol://...``) rather than a plain path."""
    return "://" in str(location)


def local_path(location: str | Path) -> Path:
    """The local folder ``location`` names: a path as it is, a URL through fsspec (``file://`` and any
    other protocol whose file system is local). Raises :class:`CaptureError` naming the URL otherwise."""
    if not is_url(location):
        return Path(location)
    import fsspec
    from fsspec.implementations.local import LocalFileSystem

    try:
        fs, path = fsspec.core.url_to_fs(str(location))
    except (ValueError, ImportError) as exc:  # an unknown protocol, or one whose package is not installed
        raise CaptureError(f"{location}: not a capture location fsspec can open ({exc})") from None
    if not isinstance(fs, LocalFileSystem):
        raise CaptureError(
            f"{location}: frames are decoded from local files; mount the {fs.protocol} storage and give its path "
            "(or a file:// URL) instead"
        )
    return Path(path)
