"""Numbers the project measured, read from the files that the benchmarks wrote (``bench/results``,
installed as the package data ``shearcell.measured``): a measured constant is never copied into
the code. Each file records the command that produced it."""
from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

from .errors import ShearcellError

PACKAGE = "shearcell.measured"


def path(name: str) -> Path:
    """The path of ``bench/results/<name>.json`` as installed."""
    return Path(str(resources.files(PACKAGE) / f"{name}.json"))


@lru_cache(maxsize=None)
def load(name: str) -> dict:
    """``bench/results/<name>.json``; ShearcellError naming the file and the command that writes it."""
    p = path(name)
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise ShearcellError(f"{p}: the measured results '{name}' cannot be read ({exc}); "
                             f"python bench/bench_{name}.py writes them") from None
