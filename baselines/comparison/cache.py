"""Finished episodes of the comparison, kept so that a rerun runs only those whose inputs changed.

``python -m baselines.compare`` keeps every episode's :class:`~baselines.comparison.jobs.JobResult`
(all of it but the recorded arrays) in ``<out>/cache/episodes.jsonl`` and, on the next run into
the same folder, reuses each one whose job and fingerprint match, unless ``--no-reuse``. The
jobs that keep their episode for the figures also keep its arrays, in
``<out>/cache/arrays/<digest>.npz`` (the entry names the file): they are reused only when that
file is there and reads back, so a rerun draws the same figures without running them.

**Fingerprint** of a job (:class:`Fingerprints`): a SHA-256 over

* the code hash (:func:`code_hash`): the bytes and paths of every file under ``gym_cnc/`` and
  ``baselines/`` (data files such as ``baselines/cognitive/data/identifier.npz`` included)
  except the shipped models, the training hyperparameters, the tuners' records
  (:data:`RECORDS`) and the modules that only report, train or tune (:data:`REPORT_ONLY`), and
  the versions of Python and of the libraries an episode's numbers can depend on
  (:data:`LIBRARIES`);
* for an RL job, the bytes and names of the files of the model folder it loads.

Any change to the code reruns every episode once; a new model reruns only the jobs that load it.

**File.** One JSON object a line: first a header (:data:`FORMAT`, :data:`VERSION` and the code
hash), then one entry per job: its key (policy, scenario, episode seed, training seed), its
fingerprint, the result's fields and, for a figure episode, ``arrays``: the name of its array file
(``numpy.savez`` of the :class:`~gym_cnc.evaluation.Episode` fields and the followed reference,
written before the entry, to a temporary name then renamed; the arrays of entries no longer kept are
deleted when the file is written). Floats are written as Python's ``repr`` (NaN and infinities as
``NaN``/``Infinity``), so they read back bit for bit; a result that would not read back exactly is
not kept. The file is rewritten whole, to a temporary name then renamed, during the run (so that an
interrupted run leaves the episodes it finished) and at its end; a file that is not ours or does not
parse is reported and ignored, never deleted (the next write replaces it).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import platform
import re
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from baselines import files
from baselines.comparison.jobs import Job, JobResult, rl_algo, trained_on
from baselines.comparison.scenarios import SCENARIOS
from gym_cnc.evaluation import Episode

FORMAT = "gym-cnc comparison episode cache"
VERSION = 1
CACHE_FILE = Path("cache") / "episodes.jsonl"
ROOT = Path(__file__).resolve().parent.parent.parent
PACKAGES = ("gym_cnc", "baselines")
# Under baselines/: what no episode's numbers depend on (hashed per job, or training only).
SKIPPED_DIRS = ("baselines/models", "baselines/hyperparams")
# The tuners' records: what every candidate scored, written by `python -m
# baselines.cognitive.tune` and `python -m baselines.mpc.tune`; the options' defaults are in
# the code, and tests/test_compare_cache.py checks that a job's process opens neither file.
RECORDS = ("baselines/cognitive/data/tuning.json", "baselines/mpc/data/tuning.json")
# Modules an episode never imports: they report, train or tune (their outputs, such as
# baselines/cognitive/data/identifier.npz, are hashed). tests/test_compare_cache.py checks that
# a job's process imports none of them.
REPORT_ONLY = (
    "baselines/compare.py",
    "baselines/comparison/report.py",
    "baselines/comparison/summary.py",
    "baselines/comparison/figures.py",
    "baselines/rl/training.py",
    "baselines/rl/rundir.py",
    "baselines/rl/checkpoint.py",
    "baselines/rl/warmstart.py",
    "baselines/rl/callbacks.py",
    "baselines/rl/sweep.py",
    "baselines/rl/zoo.py",
    "baselines/rl/curves.py",
    "baselines/cognitive/tune.py",
    "baselines/cognitive/train_identifier.py",
    "baselines/mpc/tune.py",
    "gym_cnc/cli.py",
)
LIBRARIES = (
    "numpy",
    "scipy",
    "gymnasium",
    "torch",
    "stable-baselines3",
    "casadi",
)
# The JobResult fields kept: all but the job (the entry's key) and the recorded arrays.
UNKEPT = ("job", "episode", "followed")
Key = tuple[str, str, int, int | None]
# The folder of the figure episodes' arrays, beside the cache file, and their file names.
ARRAYS_DIR = "arrays"
_ARRAYS_NAME = re.compile(r"[0-9a-f]{32}\.npz")
_EPISODE_FLAGS = ("terminated", "truncated")


def versions() -> dict[str, str]:
    """Python's version, the machine type and each of :data:`LIBRARIES`' ("absent" if missing)."""
    out = {"python": platform.python_version(), "machine": platform.machine()}
    for name in LIBRARIES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def code_files(root: Path = ROOT) -> list[Path]:
    """The files the code hash covers, relative to ``root``, sorted (module docstring)."""
    out = []
    for package in PACKAGES:
        for path in (root / package).rglob("*"):
            relative = path.relative_to(root)
            name = relative.as_posix()
            if (
                not path.is_file()
                or "__pycache__" in relative.parts
                or path.suffix == ".pyc"
                or name in REPORT_ONLY
                or name in RECORDS
                or any(name.startswith(f"{d}/") for d in SKIPPED_DIRS)
            ):
                continue
            out.append(relative)
    return sorted(out)


def _hash_files(folder: Path, names: Iterable[Path]) -> str:
    digest = hashlib.sha256()
    for name in names:
        digest.update(name.as_posix().encode() + b"\0")
        digest.update(hashlib.sha256((folder / name).read_bytes()).digest())
    return digest.hexdigest()


def code_hash(root: Path = ROOT) -> str:
    """The SHA-256 of :func:`code_files` (paths and bytes) and :func:`versions`."""
    digest = hashlib.sha256(_hash_files(root, code_files(root)).encode())
    digest.update(json.dumps(versions(), sort_keys=True).encode())
    return digest.hexdigest()


def model_hash(folder: Path) -> str:
    """The SHA-256 of the files of a model folder (paths and bytes); "absent" if none."""
    names = sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())
    return _hash_files(folder, names) if names else "absent"


class Fingerprints:
    """The fingerprint of each job of a run: the code hash and, for an RL job, its model's.

    Model folders are hashed once each.
    """

    def __init__(self, code: str) -> None:
        self.code = code
        self._models: dict[Path, str] = {}

    def model_dir(self, job: Job) -> Path | None:
        """The model folder ``job`` loads; None for a scripted policy."""
        algo = rl_algo(job.policy)
        model_id = trained_on(job.policy, SCENARIOS[job.scenario])
        if algo is None or model_id is None:
            return None
        from baselines.rl.policy import shipped_model_dir

        return shipped_model_dir(algo, model_id, job.train_seed)

    def __call__(self, job: Job) -> str:
        """``job``'s fingerprint (hex SHA-256)."""
        folder = self.model_dir(job)
        model = "scripted"
        if folder is not None:
            if folder not in self._models:
                self._models[folder] = model_hash(folder)
            model = self._models[folder]
        return hashlib.sha256(f"{self.code}\0{model}".encode()).hexdigest()


def key(job: Job) -> Key:
    """What identifies a job's episode: (policy, scenario, episode seed, training seed)."""
    return (job.policy, job.scenario, job.episode_seed, job.train_seed)


def _kept_fields() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(JobResult) if f.name not in UNKEPT)


def _entry(result: JobResult, fingerprint: str) -> dict[str, Any]:
    policy, scenario, episode_seed, train_seed = key(result.job)
    return {
        "policy": policy,
        "scenario": scenario,
        "episode_seed": episode_seed,
        "train_seed": train_seed,
        "fingerprint": fingerprint,
        "result": {name: getattr(result, name) for name in _kept_fields()},
    }


def _restore(job: Job, fields: dict[str, Any]) -> JobResult:
    """The result of ``job`` from its kept fields (JSON arrays were tuples)."""
    values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}
    return JobResult(job=job, **values)


def arrays_name(job: Job, fingerprint: str) -> str:
    """The file name of ``job``'s figure-episode arrays under ``fingerprint``."""
    digest = hashlib.sha256(f"{key(job)!r}\0{fingerprint}".encode()).hexdigest()
    return f"{digest[:32]}.npz"


def save_arrays(path: Path, episode: Episode, followed: np.ndarray | None) -> None:
    """Write the episode's arrays (and the followed reference, if any) to ``path`` atomically."""
    arrays: dict[str, np.ndarray] = {}
    for field in dataclasses.fields(Episode):
        value = getattr(episode, field.name)
        arrays[field.name] = np.asarray(value)
    if followed is not None:
        arrays["followed"] = np.asarray(followed)
    with files.atomic_path(path) as temporary, temporary.open("wb") as handle:
        np.savez(handle, allow_pickle=False, **arrays)


def load_arrays(path: Path) -> tuple[Episode, np.ndarray | None]:
    """The episode and followed reference of :func:`save_arrays`.

    Raises:
        OSError, ValueError, KeyError: a missing, unreadable or foreign file.
    """
    with np.load(path, allow_pickle=False) as data:
        values = {field.name: data[field.name] for field in dataclasses.fields(Episode)}
        followed = data["followed"] if "followed" in data.files else None
    for flag in _EPISODE_FLAGS:
        values[flag] = bool(values[flag])
    return Episode(**values), followed


def _line(entry: dict[str, Any]) -> str:
    return json.dumps(entry, ensure_ascii=False, separators=(",", ":"))


class CorruptCache(ValueError):
    """A cache file that is not ours or does not parse."""


def _entries(path: Path) -> tuple[str, Iterator[dict[str, Any]]]:
    """The code hash of the cache file ``path`` and its entries, checked as they are read.

    Raises:
        CorruptCache: no header of ours, a line that is no JSON or an entry of another shape.
    """
    lines = path.read_text(encoding="utf-8").splitlines()
    try:
        header = json.loads(lines[0]) if lines else None
    except json.JSONDecodeError as error:
        raise CorruptCache(f"its first line is not JSON ({error})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise CorruptCache(f"no {FORMAT!r} header")
    if header.get("version") != VERSION or not isinstance(header.get("code"), str):
        raise CorruptCache(f"format version {header.get('version')!r}, expected {VERSION}")
    fields = set(_kept_fields())

    def read() -> Iterator[dict[str, Any]]:
        for number, line in enumerate(lines[1:], start=2):
            try:
                entry = json.loads(line)
            except json.JSONDecodeError as error:
                raise CorruptCache(f"line {number} is not JSON ({error})") from None
            if (
                not isinstance(entry, dict)
                or not isinstance(entry.get("policy"), str)
                or not isinstance(entry.get("scenario"), str)
                or not isinstance(entry.get("episode_seed"), int)
                or not isinstance(entry.get("train_seed"), int | None)
                or not isinstance(entry.get("fingerprint"), str)
                or not isinstance(entry.get("result"), dict)
                or set(entry["result"]) != fields
                or not isinstance(entry.get("arrays"), str | None)
            ):
                raise CorruptCache(f"line {number} is no entry of this version")
            yield entry

    return header["code"], read()


class EpisodeCache:
    """The kept results of one output folder, by job key.

    Args:
        path: the cache file (``<out>/cache/episodes.jsonl``).
        code: this run's code hash (:func:`code_hash`).
        read: read the file's entries (False for ``--no-reuse``: nothing is reused, and the
            file written holds this run's episodes only).
    """

    def __init__(self, path: Path, code: str, read: bool = True) -> None:
        self.path = path
        self.code = code
        self.arrays = path.parent / ARRAYS_DIR
        self.entries: dict[Key, dict[str, Any]] = {}
        if read and path.is_file():
            self._read()

    def _read(self) -> None:
        try:
            code, entries = _entries(self.path)
            if code != self.code:
                return  # written by other code: no entry can match
            for entry in entries:
                entry_key = (
                    entry["policy"],
                    entry["scenario"],
                    entry["episode_seed"],
                    entry["train_seed"],
                )
                self.entries[entry_key] = entry
        except (CorruptCache, OSError, UnicodeDecodeError) as error:
            self.entries = {}
            warnings.warn(
                f"{self.path}: not a readable episode cache ({error}); ignored, every episode"
                " runs and the file is replaced at the end",
                stacklevel=2,
            )

    def get(self, job: Job, fingerprint: str) -> JobResult | None:
        """The kept result of ``job`` if its fingerprint matches; None otherwise.

        A job that keeps its episode is reused only with its arrays (read back whole).
        """
        entry = self.entries.get(key(job))
        if entry is None or entry["fingerprint"] != fingerprint:
            return None
        result = _restore(job, entry["result"])
        if not job.keep_episode:
            return result
        name = entry.get("arrays")
        if name is None or name != arrays_name(job, fingerprint):
            return None
        try:
            episode, followed = load_arrays(self.arrays / name)
        except (OSError, ValueError, KeyError, TypeError):
            return None  # missing or damaged: the job runs again and rewrites it
        return dataclasses.replace(result, episode=episode, followed=followed)

    def put(self, result: JobResult, fingerprint: str) -> bool:
        """Keep ``result``; False (and nothing kept) if it would not read back exactly."""
        entry = _entry(result, fingerprint)
        try:
            back = json.loads(_line(entry))
        except (TypeError, ValueError):
            return False
        restored = _restore(result.job, back["result"])
        if any(repr(getattr(restored, n)) != repr(getattr(result, n)) for n in _kept_fields()):
            return False
        if result.episode is not None:
            name = arrays_name(result.job, fingerprint)
            try:
                save_arrays(self.arrays / name, result.episode, result.followed)
            except OSError:
                return False
            back["arrays"] = name
        self.entries[key(result.job)] = back
        return True

    def write(self) -> Path:
        """Write every kept entry (atomically), sorted by key; returns the file."""
        header = {"format": FORMAT, "version": VERSION, "code": self.code}
        ordered = sorted(self.entries.items(), key=lambda item: repr(item[0]))
        lines = [_line(header), *(_line(entry) for _, entry in ordered)]
        files.write_text(self.path, "\n".join(lines) + "\n")
        self._delete_unkept_arrays()
        # Not a result to commit (as pytest does for its cache folder).
        ignore = self.path.parent / ".gitignore"
        if not ignore.exists():
            files.write_text(ignore, "# written by python -m baselines.compare\n*\n")
        return self.path

    def _delete_unkept_arrays(self) -> None:
        """Delete the array files (ours by their names) that no kept entry names."""
        if not self.arrays.is_dir():
            return
        named = {entry.get("arrays") for entry in self.entries.values()}
        for path in self.arrays.iterdir():
            if _ARRAYS_NAME.fullmatch(path.name) and path.name not in named and path.is_file():
                path.unlink(missing_ok=True)
