"""A value already written as JSON, passed through unchanged where JSON is stored or sent.

A worker writes its plan's result with pydantic's serialiser (``model_dump_json``, about ten
times faster than ``json.dumps`` of the same dict); the text crosses the pipe as one string
and the store writes it as it is, so the API process neither pickles, encodes nor decodes the
result on a job's way to the database.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class JsonText:
    """JSON text of one value (an object)."""

    text: str

    def value(self) -> Any:
        return json.loads(self.text)


def dumps(value: dict[str, Any] | JsonText) -> str:
    """``value`` as JSON text: a :class:`JsonText` as it is, anything else by ``json.dumps``."""
    return value.text if isinstance(value, JsonText) else json.dumps(value)
