"""Small helpers to rewrite the command lines handed to rl-zoo3's entry points."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator, Sequence


def has_flag(argv: Sequence[str], *names: str) -> bool:
    """Whether one of ``names`` (``--flag`` or ``--flag=value``) is in ``argv``.

    :param argv: the arguments.
    :param names: the flag's spellings.
    """
    return any(arg == name or arg.startswith(f"{name}=") for arg in argv for name in names)


def flag_value(argv: Sequence[str], *names: str) -> str | None:
    """The value of the first of ``names`` in ``argv`` (``--flag value`` or ``--flag=value``), ``None`` if absent.

    :param argv: the arguments.
    :param names: the flag's spellings.
    """
    for i, arg in enumerate(argv):
        for name in names:
            if arg == name and i + 1 < len(argv):
                return argv[i + 1]
            if arg.startswith(f"{name}="):
                return arg.split("=", 1)[1]
    return None


def pop_option(argv: list[str], name: str) -> str | None:
    """Remove ``name value`` (or ``name=value``) from ``argv`` and return the value (``None`` if absent).

    :param argv: the arguments (modified in place).
    :param name: the option.
    :raises SystemExit: if the option has no value.
    """
    for i, arg in enumerate(argv):
        if arg == name:
            if i + 1 >= len(argv):
                raise SystemExit(f"{name} needs a value")
            value = argv[i + 1]
            del argv[i : i + 2]
            return value
        if arg.startswith(f"{name}="):
            del argv[i]
            return arg.split("=", 1)[1]
    return None


def pop_switch(argv: list[str], name: str) -> bool:
    """Remove the switch ``name`` from ``argv``; return whether it was there.

    :param argv: the arguments (modified in place).
    :param name: the switch.
    """
    found = name in argv
    while name in argv:
        argv.remove(name)
    return found


def ensure_gym_package(argv: list[str], package: str = "peril_envs") -> list[str]:
    """``argv`` with ``package`` among the values of ``--gym-packages`` (the flag is added if absent).

    :param argv: the arguments.
    :param package: the module to import.
    """
    argv = list(argv)
    for i, arg in enumerate(argv):
        if arg == "--gym-packages":
            values = []
            for value in argv[i + 1 :]:
                if value.startswith("-"):
                    break
                values.append(value)
            if package not in values:
                argv.insert(i + 1, package)
            return argv
    return [*argv, "--gym-packages", package]


@contextlib.contextmanager
def patched_argv(argv: Sequence[str]) -> Iterator[None]:
    """Temporarily replace ``sys.argv`` (the zoo's entry points parse it).

    :param argv: the new ``sys.argv`` (program name first).
    """
    saved = sys.argv
    sys.argv = list(argv)
    try:
        yield
    finally:
        sys.argv = saved


def with_run_defaults(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--algo peril`` and ``--folder logs`` added where they are not given (enjoy, record_video).

    :param argv: the arguments.
    """
    args = list(argv)
    if not has_flag(args, "--algo"):
        args = ["--algo", "peril", *args]
    if not has_flag(args, "-f", "--folder"):
        args += ["--folder", "logs"]
    return args
