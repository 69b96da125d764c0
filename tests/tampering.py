"""What a tampered model folder could hold: the payloads the loading tests plant."""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

MARKER = "pwned.txt"  # a payload that ran leaves this file behind


class RunsCode:
    """Unpickling this creates a file: what a tampered zip entry could do instead."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (Path.touch, (self.path,))


class Raw(bytes):
    """A pickle written by hand (opcodes no ``pickle.dumps`` of a real object gives)."""


def tamper(zip_path: Path, out: Path, entry: str, payload: object) -> None:
    """Copy an SB3 zip to ``out`` with one pickled entry of ``data`` replaced
    (``payload`` pickled, or a :class:`Raw` pickle as it is)."""
    with zipfile.ZipFile(zip_path) as source, zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "data":
                values = json.loads(data)
                raw = payload if isinstance(payload, Raw) else pickle.dumps(payload)
                values[entry][":serialized:"] = base64.b64encode(raw).decode()
                data = json.dumps(values).encode()
            target.writestr(item, data)


def edit_data(zip_path: Path, **changes: object) -> None:
    """Set plain (JSON) entries of an SB3 zip's ``data`` in place, as a text editor could."""
    out = zip_path.with_suffix(".edited")
    with zipfile.ZipFile(zip_path) as source, zipfile.ZipFile(out, "w") as target:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "data":
                data = json.dumps({**json.loads(data), **changes}).encode()
            target.writestr(item, data)
    out.replace(zip_path)
