"""Result objects of the studies (ROSS `results.py` idiom): frozen, with `to_dict()` (what
the JSON file holds), `save(dir)` / `load(dir)`, `to_dataframe()` where the result is a
table, `plot_*()` returning matplotlib Figures, and `_repr_html_` for Jupyter. The CLI
writes exactly what `save` writes."""

from __future__ import annotations

import html
import json
from pathlib import Path

from twin.core.errors import ResultFolderError
from twin.core.io import OutputFolder, json_bytes


class Result:
    """Base of every study result. Subclasses name their JSON file (FILE), build it from
    to_dict() and back with from_dict(), and may add files (figures, tables)."""

    FILE = "result.json"

    def to_dict(self) -> dict:
        raise NotImplementedError

    @classmethod
    def from_dict(cls, data: dict) -> "Result":
        raise NotImplementedError

    def files(self) -> dict[str, bytes]:
        return {self.FILE: json_bytes(self.to_dict())}

    def save(self, directory) -> Path:
        """Write the result's folder whole (see twin.core.io.OutputFolder)."""
        directory = Path(directory)
        with OutputFolder(directory) as folder:
            folder.commit(self.files())
        return directory

    @classmethod
    def load(cls, directory) -> "Result":
        path = Path(directory) / cls.FILE
        try:
            return cls.from_dict(json.loads(path.read_text()))
        except (OSError, json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ResultFolderError(f"{path}: not a saved {cls.__name__} ({exc})") from None

    def headline(self) -> list[tuple[str, object]]:
        """(label, value) pairs a notebook shows first."""
        return []

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>"
                       for k, v in self.headline())
        return f"<table><caption>{html.escape(type(self).__name__)}</caption>{rows}</table>"


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def rows_dataframe(rows: list[dict]):
    import pandas as pd

    return pd.DataFrame(rows)
