"""Writing results: atomically, reproducibly, one writer at a time.

A result folder is complete and consistent, or visibly not: its files are staged in a
hidden sibling folder and swapped in whole at the end, so a folder under its final name
always holds the files of one finished run. A kill at any moment leaves at most a hidden
`.NAME.staging-*` or `.NAME.old-*` sibling, which the next writer of NAME removes. A lock
file beside the folder keeps two writers out of one folder. Files get the usual modes
(0644 and 0755, less the umask), and equal inputs give equal bytes.
"""

from __future__ import annotations

import errno
import fcntl
import io
import json
import math
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.core.errors import OutputError


def write_npz(handle, arrays: dict[str, np.ndarray], compress: bool = False) -> None:
    """An .npz archive of the arrays, streamed into a binary file (each array in 16 MiB
    pieces: no copy of the payload is ever held). np.savez stamps the current time into
    the zip; a fixed stamp keeps equal inputs byte-identical on disk."""
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(handle, "w", compression=method) as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            with archive.open(info, "w", force_zip64=array.nbytes > 2**31 - 2**24) as entry:
                np.lib.format.write_array(entry, array, allow_pickle=False)


def npz_bytes(arrays: dict[str, np.ndarray], compress: bool = False) -> bytes:
    buffer = io.BytesIO()
    write_npz(buffer, arrays, compress)
    return buffer.getvalue()


@dataclass(frozen=True, eq=False)
class NpzPayload:
    """A file's content that is written when the folder is, not held as bytes: a long
    run's trajectory would otherwise sit in memory twice (arrays and archive)."""

    arrays: dict[str, np.ndarray]
    compress: bool = False

    def write_to(self, handle) -> None:
        write_npz(handle, self.arrays, self.compress)

    def __bytes__(self) -> bytes:
        return npz_bytes(self.arrays, self.compress)


Payload = bytes | NpzPayload


def _write_payload(handle, payload: Payload) -> None:
    if isinstance(payload, NpzPayload):
        payload.write_to(handle)
    else:
        handle.write(payload)


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def _io_error(path: Path, exc: OSError) -> OutputError:
    if exc.errno == errno.ENOSPC:
        return OutputError(f"{path}: no space left on the device; nothing was replaced")
    return OutputError(f"{path}: cannot write there ({exc.strerror or exc})")


def atomic_write_bytes(path: Path, payload: Payload) -> None:
    """Write via a temporary file in the same folder and rename: never a partial file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    except OSError as exc:
        raise _io_error(path, exc) from None
    try:
        with os.fdopen(handle, "wb") as out:
            _write_payload(out, payload)
            out.flush()
            os.fsync(out.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise _io_error(path, exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def strict_json(payload):
    """The payload with every non-finite float as null: JSON has no NaN or Infinity."""
    if isinstance(payload, float):
        return payload if math.isfinite(payload) else None
    if isinstance(payload, dict):
        return {k: strict_json(v) for k, v in payload.items()}
    if isinstance(payload, (list, tuple)):
        return [strict_json(v) for v in payload]
    if isinstance(payload, np.generic):
        return strict_json(payload.item())
    return payload


def json_bytes(payload, sort_keys: bool = True) -> bytes:
    return (json.dumps(strict_json(payload), indent=2, sort_keys=sort_keys, allow_nan=False) + "\n").encode()


# Less free space than this is refused before any work: even a validation's report needs it.
MIN_FREE_BYTES = 32 * 2**20


class OutputFolder:
    """The folder a command writes, held for the command's whole run.

    Entering takes the folder's lock (another writer gets OutputError at once), removes
    what killed writers left behind and checks that the parent is writable, all before any
    long work. `commit(files)` puts a whole new folder in place of the old one;
    `update(files)` replaces files one by one inside it (for resumable work whose rows
    live in the folder). A command that fails with an error leaves no folder it created
    (a killed one leaves its rows, to resume); a commit killed between its two renames
    leaves the previous folder as a hidden copy, which the next writer puts back first."""

    def __init__(self, path: Path):
        # --out naming a link writes the folder it points to (the link stays a link)
        self.path = Path(path).resolve() if Path(path).is_symlink() else Path(path)
        self._lock = None
        self._created = False

    def _sibling(self, tag: str) -> Path:
        return self.path.parent / f".{self.path.name}.{tag}"

    def __enter__(self) -> "OutputFolder":
        parent = self.path.parent
        lock_path = self._sibling("lock")
        while True:
            try:
                parent.mkdir(parents=True, exist_ok=True)
                handle = open(lock_path, "a")
            except OSError as exc:
                raise _io_error(self.path, exc) from None
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                raise OutputError(f"{self.path}: another spindle-twin process is writing there") from None
            # The lock file is removed on release; a lock taken on a file that was removed
            # meanwhile guards nothing, so take it again on the current one.
            try:
                same = os.fstat(handle.fileno()).st_ino == os.stat(lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._lock = handle
                break
            handle.close()
        for stale in parent.glob(f".{self.path.name}.staging-*"):
            shutil.rmtree(stale, ignore_errors=True)
        olds = sorted(parent.glob(f".{self.path.name}.old-*"), key=lambda p: p.stat().st_mtime)
        if olds and not self.path.exists():
            # killed between a commit's two renames: the previous run is the newest old copy
            os.replace(olds.pop(), self.path)
        for stale in olds:
            shutil.rmtree(stale, ignore_errors=True)
        self._created = not self.path.exists()
        if self.path.exists() and not self.path.is_dir():
            self.__exit__(None, None, None)
            raise OutputError(f"{self.path}: exists and is not a folder")
        try:
            probe = tempfile.NamedTemporaryFile(dir=parent, prefix=f".{self.path.name}.probe-")
            probe.close()
            free = shutil.disk_usage(parent).free
        except OSError as exc:
            self.__exit__(None, None, None)
            raise _io_error(self.path, exc) from None
        if free < MIN_FREE_BYTES:
            self.__exit__(None, None, None)
            raise OutputError(f"{self.path}: only {free / 2**20:.1f} MiB free there; a result folder needs "
                              f"at least {MIN_FREE_BYTES / 2**20:.0f} MiB")
        return self

    def __exit__(self, kind=None, *exc) -> None:
        if kind is not None and issubclass(kind, Exception) and self._created:
            # failed before its end: a folder this command created holds no result
            shutil.rmtree(self.path, ignore_errors=True)
        if self._lock is not None:
            self._sibling("lock").unlink(missing_ok=True)
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def commit(self, files: dict[str, Payload]) -> None:
        staging = self._sibling(f"staging-{os.getpid()}")
        old = self._sibling(f"old-{os.getpid()}")
        try:
            shutil.rmtree(staging, ignore_errors=True)
            os.mkdir(staging)
            for name, payload in files.items():
                with open(staging / name, "wb") as out:
                    _write_payload(out, payload)
                    out.flush()
                    os.fsync(out.fileno())
            if self.path.exists():
                os.replace(self.path, old)
            os.replace(staging, self.path)
        except OSError as exc:
            shutil.rmtree(staging, ignore_errors=True)
            if old.exists() and not self.path.exists():
                os.replace(old, self.path)  # put the previous, complete folder back
            raise _io_error(self.path, exc) from None
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        shutil.rmtree(old, ignore_errors=True)

    def update(self, files: dict[str, Payload]) -> None:
        for name, payload in files.items():
            atomic_write_bytes(self.path / name, payload)

    def remove(self, *names: str) -> None:
        for name in names:
            (self.path / name).unlink(missing_ok=True)
