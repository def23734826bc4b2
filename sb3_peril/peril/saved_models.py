"""Checks of the files :meth:`PERIL.load <sb3_peril.PERIL.load>` and :meth:`PERIL.load_replay_buffer
<sb3_peril.PERIL.load_replay_buffer>` read: a missing, truncated or foreign file gets an error that names it, before
anything is loaded.

A saved model is SB3's zip archive: a ``data`` entry (the model's attributes as JSON, read here as plain JSON: nothing
is unpickled) and one ``.pth`` entry per state dict. Its attributes record the sb3-peril version that saved it
(:data:`VERSION_ATTRIBUTE`), as saved task buffers do: a file is loaded by the version that saved it only, so that
every option a model has is in its file, and a file of another version (or of none, saved before sb3-peril recorded
it) is refused with both versions named. A path is resolved as SB3 resolves it: the file as given, else the path with
``.zip`` (``.pkl`` for task buffers) appended.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import pickle
import zipfile
import zlib
from typing import Any

from stable_baselines3.common.save_util import load_from_pkl

from sb3_peril import __version__
from sb3_peril.peril.task_buffers import TaskBuffers

#: the archive entries of every saved model
MODEL_ENTRIES = ("data", "policy.pth")
#: attributes in the ``data`` of every saved PERIL model (0.1.0 on) and of no SB3 algorithm
PERIL_ATTRIBUTES = ("latent_dim", "max_context_size", "train_tasks", "test_tasks")
#: the attribute of a saved model's ``data`` that records the sb3-peril version that saved it
VERSION_ATTRIBUTE = "sb3_peril_version"
#: what unpickling a corrupt, truncated or foreign file raises
UNPICKLING_ERRORS = (
    pickle.UnpicklingError,
    EOFError,
    AttributeError,
    ImportError,
    IndexError,
    KeyError,
    TypeError,
    ValueError,
)

PathOrStream = str | os.PathLike[str] | io.BufferedIOBase


def resolve_path(path: str | os.PathLike[str], suffix: str, caller: str) -> pathlib.Path:
    """The file ``path`` names, found as SB3 finds it: ``path`` itself, else ``path`` with ``.suffix`` appended.

    :param path: the path given by the user.
    :param suffix: the suffix SB3 tries next (``zip`` or ``pkl``).
    :param caller: the method named in the error messages.
    :return: the existing file.
    :raises FileNotFoundError: naming ``path`` as given when neither file exists.
    :raises ValueError: when ``path`` is a folder.
    """
    given = pathlib.Path(path)
    for candidate in (given, pathlib.Path(f"{given}.{suffix}")):
        if candidate.is_file():
            return candidate
    if given.is_dir():
        raise ValueError(f"{caller}: {str(path)!r} is a folder, not a file")
    also = "" if given.suffix else f" (nor {str(given) + '.' + suffix!r})"
    raise FileNotFoundError(f"{caller}: no such file {str(path)!r}{also}")


def _model_data(file: pathlib.Path | io.BufferedIOBase, name: str) -> dict[str, Any]:
    """The ``data`` entry of a saved model, as plain JSON, after checking the archive is complete."""
    problem = f"PERIL.load: {name} is not a complete saved PERIL model"
    try:
        with zipfile.ZipFile(file) as archive:
            missing = [entry for entry in MODEL_ENTRIES if entry not in archive.namelist()]
            if missing:
                raise ValueError(f"{problem}: the archive has no {' or '.join(missing)} entry (a truncated file?)")
            corrupt = archive.testzip()
            if corrupt is not None:
                raise ValueError(f"{problem}: its entry {corrupt!r} is corrupt")
            data = json.loads(archive.read("data").decode())
    except (zipfile.BadZipFile, zlib.error, EOFError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{problem} (a zip file saved by PERIL.save): {error}") from error
    if not isinstance(data, dict):
        raise ValueError(f"{problem}: its data entry holds a {type(data).__name__}, not the model's attributes")
    return data


def _check_is_peril(data: dict[str, Any], name: str) -> None:
    """Raise when the saved attributes are not a PERIL model's; name the algorithm when it is SB3's (or sb3-contrib's)."""
    missing = [attribute for attribute in PERIL_ATTRIBUTES if attribute not in data]
    if not missing:
        return
    policy = data.get("policy_class")
    module = str(policy.get("__module__", "")) if isinstance(policy, dict) else ""
    parts = module.split(".")
    if len(parts) == 3 and parts[2] == "policies" and parts[1] != "common":
        algorithm = parts[1].upper()
        raise TypeError(
            f"PERIL.load: {name} holds a {algorithm} model (policy from {module}), not a PERIL model: "
            f"load it with {algorithm}.load"
        )
    raise TypeError(
        f"PERIL.load: {name} holds a model of another algorithm, not a PERIL model (its data has no {', '.join(missing)})"
    )


def _check_version(saved: str | None, caller: str, holds: str, verb: str = "records") -> None:
    """Raise unless ``saved``, the sb3-peril version that a file records, is this one.

    :param saved: the recorded version (``None``: the file records none).
    :param caller: the loading function, which the message starts with.
    :param holds: what the file holds, named with the file (``"'m.zip' holds a PERIL model"``).
    :param verb: ``"records"``, or ``"record"`` after a plural ``holds``.
    :raises ValueError: for another version or none, with both named.
    """
    if saved == __version__:
        return
    if saved is None:
        by, remedy = "no version (saved before sb3-peril recorded it)", "train it again with this one"
    else:
        by, remedy = f"sb3-peril {saved}", f"load it with sb3-peril {saved}, or train it again with this one"
    raise ValueError(
        f"{caller}: {holds} that {verb} {by}; this is sb3-peril {__version__}, which loads what sb3-peril "
        f"{__version__} saved only: {remedy}"
    )


def checked_model_file(path: PathOrStream) -> pathlib.Path | io.BufferedIOBase:
    """The file to give SB3's ``load``, checked to hold a complete saved PERIL model.

    :param path: a path (as SB3's ``load`` takes it: ``.zip`` is appended when the file is not found as given) or an
        open binary stream (checked when seekable, then rewound).
    :return: the existing file of ``path``, or the stream ``path``.
    :raises FileNotFoundError: for a missing file, named as given.
    :raises ValueError: for a file that is not a complete saved model (not a zip archive, truncated, corrupt), or a
        model saved by another sb3-peril version (or by one that recorded none).
    :raises TypeError: for a model saved by another algorithm (e.g. SB3's ``SAC``).
    """
    if isinstance(path, (str, os.PathLike)):
        file = resolve_path(path, "zip", "PERIL.load")
        _check_saved_model(_model_data(file, repr(str(path))), repr(str(path)))
        return file
    if isinstance(path, io.IOBase) and path.seekable():
        start = path.tell()
        try:
            data = _model_data(path, "the stream")
        finally:
            path.seek(start)
        _check_saved_model(data, "the stream")
    return path


def _check_saved_model(data: dict[str, Any], name: str) -> None:
    """Raise unless the saved attributes are a PERIL model's, saved by this sb3-peril version."""
    _check_is_peril(data, name)
    _check_version(data.get(VERSION_ATTRIBUTE), "PERIL.load", f"{name} holds a PERIL model")


def load_task_buffers(path: PathOrStream, n_tasks: int, verbose: int = 0) -> TaskBuffers:
    """Task buffers saved by :meth:`PERIL.save_replay_buffer <sb3_peril.PERIL.save_replay_buffer>`, checked.

    :param path: a path (``.pkl`` is appended when the file is not found as given) or an open binary stream.
    :param n_tasks: the model's number of training tasks (``0``: not checked).
    :param verbose: SB3's verbosity.
    :raises FileNotFoundError: for a missing file, named as given.
    :raises ValueError: for a file that cannot be unpickled, buffers of another number of tasks, or buffers saved by
        another sb3-peril version (or by one that recorded none).
    :raises TypeError: for a file that holds something else.
    """
    name = repr(str(path)) if isinstance(path, (str, os.PathLike)) else "the stream"
    file = resolve_path(path, "pkl", "load_replay_buffer") if isinstance(path, (str, os.PathLike)) else path
    try:
        buffers = load_from_pkl(file, verbose)
    except UNPICKLING_ERRORS as error:
        raise ValueError(
            f"load_replay_buffer: {name} is not a complete task buffers file saved by PERIL.save_replay_buffer "
            f"({type(error).__name__}: {error})"
        ) from error
    if not isinstance(buffers, TaskBuffers):
        raise TypeError(f"load_replay_buffer: {name} does not hold PERIL TaskBuffers but a {type(buffers).__name__}")
    saved = getattr(buffers, VERSION_ATTRIBUTE, None)
    _check_version(saved, "load_replay_buffer", f"{name} holds PERIL TaskBuffers", "record")
    if n_tasks and buffers.n_tasks != n_tasks:
        raise ValueError(f"load_replay_buffer: the buffers in {name} hold {buffers.n_tasks} tasks, the model has {n_tasks}")
    return buffers
