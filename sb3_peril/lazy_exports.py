"""A package's public names imported from their modules on first use (PEP 562), so that importing the package (and
with it the ``sb3-peril`` command line, whose help needs none of them) does not import torch, rl-zoo3 or Optuna."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(
    package: str, namespace: dict[str, Any], modules: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package`` that import each name of ``modules`` when first asked for.

    :param package: the package's ``__name__``, for the error of an unknown name.
    :param namespace: the package's ``globals()``, where a name, once imported, is kept.
    :param modules: each public name and the module that defines it.
    """

    def __getattr__(name: str) -> Any:
        """The public name ``name``, imported from its module the first time it is asked for."""
        if name not in modules:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(modules[name]), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *modules})

    return __getattr__, __dir__
