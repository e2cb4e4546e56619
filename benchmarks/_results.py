"""Write one benchmark's section of ``benchmarks/RESULTS.md`` without touching the others."""

from __future__ import annotations

import json
import os
import platform
import re
import time
from pathlib import Path

from gp_ctc.files import write_text_atomic

__all__ = ["RESULTS_PATH", "State", "fmt_values", "machine_line", "write_section"]

RESULTS_PATH = Path(__file__).with_name("RESULTS.md")
_HEADER = (
    "# Benchmark results\n\n"
    "Each section is rewritten by the script named in it; figures are measured on the machine "
    "named in the section, never edited by hand.\n"
)


def fmt_values(values, spec: str = ".3g") -> str:
    """Per-joint figures as ``a / b / c`` in one number format."""
    return " / ".join(format(v, spec) for v in values)


def machine_line() -> str:
    """One line naming the machine, interpreter and date of a measurement."""
    return (
        f"{platform.node() or 'machine'} · {os.cpu_count()} cores · "
        f"Python {platform.python_version()} · {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )


def write_section(name: str, markdown: str, path: Path = RESULTS_PATH) -> None:
    """Replace (or append) the section ``name`` of the results file, atomically.

    Args:
        name: Section key, e.g. ``"gp"``; the section sits between HTML comment markers.
        markdown: Body of the section, starting with its own ``##`` heading.
        path: Results file.
    """
    begin, end = f"<!-- begin {name} -->", f"<!-- end {name} -->"
    block = f"{begin}\n{markdown.strip()}\n{end}"
    text = path.read_text() if path.exists() else _HEADER
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else f"{text.rstrip()}\n\n{block}\n"
    write_text_atomic(path, text)


class State:
    """A long study's finished runs by key, in a JSON file written whole (atomically) after
    each run, so that an interrupted study resumes where it stopped."""

    def __init__(self, path: Path, fresh: bool) -> None:
        self.path = path
        self.runs: dict = {}
        if path.exists() and not fresh:
            self.runs = json.loads(path.read_text())
        path.parent.mkdir(parents=True, exist_ok=True)

    def get(self, key: str):
        return self.runs.get(key)

    def put(self, key: str, value) -> None:
        self.runs[key] = value
        self._write()

    def drop(self, key: str) -> None:
        """Forget a finished run (it is run again)."""
        self.runs.pop(key, None)
        self._write()

    def _write(self) -> None:
        write_text_atomic(self.path, json.dumps(self.runs, indent=1) + "\n")
