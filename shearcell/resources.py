"""Files shipped with the package: deck templates (``decks/``) and schemas (``config/``)."""
from __future__ import annotations

from functools import lru_cache
from importlib import resources

import yaml


def deck_template_dir(engine: str = "lammps"):
    """Folder of the Jinja2 templates of one engine (an importlib Traversable)."""
    return resources.files("shearcell.decks") / engine


@lru_cache(maxsize=None)
def schema(name: str) -> dict:
    """The JSON schema ``config/<name>.schema.yaml`` as a dict."""
    text = (resources.files("shearcell.schemas") / f"{name}.schema.yaml").read_text()
    return yaml.safe_load(text)


def schema_path(name: str) -> str:
    """Filesystem path of a schema (for Snakemake's ``validate``)."""
    return str(resources.files("shearcell.schemas") / f"{name}.schema.yaml")
