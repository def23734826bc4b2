"""Registration of the project's algorithms with rl-zoo3, which has no plugin mechanism."""

from __future__ import annotations

from sb3_peril.zoo.algorithms import ZOO_ALGOS
from sb3_peril.zoo.search_space import convert_peril_params, sampler_for


def register() -> None:
    """Register the project's algorithms with rl-zoo3 (idempotent).

    Puts :data:`ZOO_ALGOS` into ``rl_zoo3.ALGOS`` and their samplers/converters into
    ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``, and imports ``peril_envs`` (which
    registers the environment ids). Call it before the zoo's entry points.
    """
    import rl_zoo3.hyperparams_opt as zoo_opt
    from rl_zoo3.utils import ALGOS

    import peril_envs  # noqa: F401

    for name, cls in ZOO_ALGOS.items():
        ALGOS[name] = cls
        zoo_opt.HYPERPARAMS_SAMPLER[name] = sampler_for(name)  # type: ignore[assignment]
        zoo_opt.HYPERPARAMS_CONVERTER[name] = convert_peril_params  # type: ignore[assignment]
