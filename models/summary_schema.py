"""The ``summary.json`` document's version, units and JSON Schema.

:func:`phsym.models.scenario.summary` starts every document with :func:`header`; the schema file
``models/schemas/summary.schema.json`` (installed as package data) describes the whole
document and :func:`validate` checks one against it (needs the ``jsonschema`` package).

Examples
--------
>>> header()["schema"]
'phsym-summary/1'
>>> header()["units"]["final_error"]["velocity"]
'm/s'
"""

from __future__ import annotations

import copy
import json
from functools import cache
from pathlib import Path
from typing import Any

__all__ = ["SCHEMA_PATH", "SCHEMA_VERSION", "UNITS", "header", "schema", "validate"]

SCHEMA_VERSION = "phsym-summary/1"
"""Bumped whenever a key is renamed, removed or changes meaning or unit."""

UNITS: dict[str, Any] = {
    "t": "s",
    "q_x": "m",
    "q_y": "m",
    "phi": "rad",
    "v_f": "m/s",
    "v_phi": "rad/s",
    "z_x": "m",
    "z_y": "m",
    "zd_x": "m",
    "zd_y": "m",
    "H": "J",
    "met_at": "s",
    "final_error": {"heading": "rad", "velocity": "m/s", "formation": "m"},
    "max_dHdt": "W",
}
"""SI units of every quantity in the document (per objective for ``final_error``)."""


def header() -> dict[str, Any]:
    """The first two keys of every ``summary.json``: ``schema`` and ``units`` (a fresh copy)."""
    return {"schema": SCHEMA_VERSION, "units": copy.deepcopy(UNITS)}


SCHEMA_PATH = Path(__file__).resolve().parent / "schemas" / "summary.schema.json"


@cache
def schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of ``summary.json``."""
    return json.loads(SCHEMA_PATH.read_text())


def validate(doc: Any) -> None:
    """Check ``doc`` (a parsed ``summary.json``) against the schema.

    Raises
    ------
    jsonschema.ValidationError
        The first violation, naming the offending path in the document.
    ImportError
        ``jsonschema`` is not installed (``pip install jsonschema``).
    """
    import jsonschema

    jsonschema.validate(doc, schema(), cls=jsonschema.Draft202012Validator)
