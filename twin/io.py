"""Writing results: atomically (never a partial file or run folder) and reproducibly."""

from __future__ import annotations

import io
import json
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    # np.savez stamps the current time into the zip; a fixed stamp keeps equal inputs
    # byte-identical on disk.
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_STORED) as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            payload = io.BytesIO()
            np.lib.format.write_array(payload, array, allow_pickle=False)
            archive.writestr(info, payload.getvalue())
    return buffer.getvalue()


def atomic_write_bytes(path: Path, payload: bytes) -> None:
    """Write via a temporary file in the same folder and rename: never a partial file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as out:
            out.write(payload)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise




def json_bytes(payload) -> bytes:
    return (json.dumps(payload, indent=2, sort_keys=True) + "\n").encode()


def write_run_dir(out_dir: Path, files: dict[str, bytes]) -> None:
    """Put every file of a run in place, or none of them.

    A new folder is assembled beside its final name and renamed into place; into an
    existing folder each file is replaced atomically."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    if out_dir.exists():
        for name, payload in files.items():
            atomic_write_bytes(out_dir / name, payload)
        return
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        for name, payload in files.items():
            (staging / name).write_bytes(payload)
        os.replace(staging, out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def check_writable(out_dir: Path) -> None:
    """Fail before any work if the run folder cannot be created or written."""
    out_dir = Path(out_dir)
    probe_root = out_dir if out_dir.exists() else out_dir.parent
    probe_root.mkdir(parents=True, exist_ok=True)
    handle, probe = tempfile.mkstemp(prefix=".write-probe.", dir=probe_root)
    os.close(handle)
    os.unlink(probe)
