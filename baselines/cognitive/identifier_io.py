"""The posture identifier's weights file: a byte-for-byte reproducible ``.npz``.

:func:`save_identifier` writes an :class:`~baselines.cognitive.identifier.ElmanParams` (eqs. 4–5)
and a JSON metadata record; :func:`load_identifier` reads it back, checking every entry, and
:func:`load_identifier_metadata` reads the record alone. The shipped weights are
:data:`DEFAULT_WEIGHTS`, written by ``python -m baselines.cognitive.train_identifier``.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from baselines.cognitive.identifier import (
    INCREMENT_NAMES,
    INPUT_NAMES,
    NETWORK_INPUT_NAMES,
    OUTPUT_NAMES,
    ElmanParams,
    expected_shapes,
)

FORMAT_VERSION = 1
DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "data" / "identifier.npz"


def save_identifier(
    path: str | Path, params: ElmanParams, metadata: Mapping[str, Any] | None = None
) -> None:
    """Write the network to a ``.npz`` file, byte-for-byte reproducibly.

    The archive holds the arrays of :class:`ElmanParams`, ``alpha``, ``activation``,
    ``hidden_size``, ``format_version`` and ``metadata`` (a JSON string: input/output names and
    whatever the caller adds, e.g. the training configuration and results). Entries carry a
    fixed timestamp so that equal parameters give identical files.
    """
    meta = {
        "input_names": INPUT_NAMES,
        "network_input_names": NETWORK_INPUT_NAMES,
        "increment_names": INCREMENT_NAMES,
        "output_names": OUTPUT_NAMES,
        **(metadata or {}),
    }
    entries: dict[str, np.ndarray] = {
        name: np.asarray(getattr(params, name)) for name in expected_shapes(params.hidden_size)
    }
    entries.update(
        alpha=np.asarray(params.alpha),
        activation=np.asarray(params.activation),
        hidden_size=np.asarray(params.hidden_size),
        format_version=np.asarray(FORMAT_VERSION),
        metadata=np.asarray(json.dumps(meta, sort_keys=True)),
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as archive:
        for name, arr in entries.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asarray(arr, order="C"), allow_pickle=False)
            archive.writestr(
                zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), buffer.getvalue()
            )


def _read_archive(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise
    except Exception as error:
        raise ValueError(f"{path}: not a readable identifier weights file ({error})") from error


def load_identifier(path: str | Path | None = None) -> ElmanParams:
    """Load a network written by :func:`save_identifier`.

    Args:
        path: the ``.npz`` file; the shipped ``baselines/cognitive/data/identifier.npz`` if None.

    Raises:
        ValueError: the file is corrupted, misses an entry, has another format version, or holds
            an array whose shape does not match the network's hidden size (the message names the
            file and the entry).
    """
    file = DEFAULT_WEIGHTS if path is None else Path(path)
    data = _read_archive(file)
    required = ("format_version", "hidden_size", "alpha", "activation", *expected_shapes(1).keys())
    missing = [name for name in required if name not in data]
    if missing:
        raise ValueError(f"{file}: missing entries {missing} (a weights file holds {required})")
    try:
        version = int(data["format_version"])
        hidden = int(data["hidden_size"])
        alpha = float(data["alpha"])
        activation = str(data["activation"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{file}: malformed scalar entry ({error})") from error
    if version != FORMAT_VERSION:
        raise ValueError(f"{file}: format version {version}, this code reads {FORMAT_VERSION}")
    if hidden < 1:
        raise ValueError(f"{file}: hidden_size must be >= 1, got {hidden}")
    arrays = {}
    for name, shape in expected_shapes(hidden).items():
        if data[name].shape != shape:
            raise ValueError(
                f"{file}: entry {name!r} has shape {data[name].shape}, expected "
                f"{shape} for hidden_size {hidden}"
            )
        arrays[name] = data[name].astype(np.float64)
    try:
        return ElmanParams(**arrays, alpha=alpha, activation=activation)  # type: ignore[arg-type]
    except ValueError as error:
        raise ValueError(f"{file}: {error}") from error


def load_identifier_metadata(path: str | Path | None = None) -> dict[str, Any]:
    """The JSON metadata of a weights file (training configuration, reported errors, names)."""
    file = DEFAULT_WEIGHTS if path is None else Path(path)
    data = _read_archive(file)
    if "metadata" not in data:
        raise ValueError(f"{file}: missing entry 'metadata'")
    try:
        meta = json.loads(str(data["metadata"]))
    except json.JSONDecodeError as error:
        raise ValueError(f"{file}: metadata is not valid JSON ({error})") from error
    if not isinstance(meta, dict):
        raise ValueError(f"{file}: metadata must be a JSON object, got {type(meta).__name__}")
    return meta
