"""The project's algorithms as rl-zoo3 algorithms: PERIL and its baselines, each fixing its preset.

Each is a small :class:`~sb3_peril.PERIL` subclass that fixes ``variant`` (one of :data:`sb3_peril.PRESETS`); it also
accepts ``demonstrations`` as a Minari dataset id or folder (see :mod:`sb3_peril.minari_demos`), so a YAML entry can
say ``demonstrations: peril/Peg2D/expert-k3-train-v0``; without ``train_tasks`` the dataset's tasks become the
training tasks. :data:`ZOO_ALGOS` maps each ``--algo`` name to its class.
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

from sb3_peril import PERIL, Demonstrations
from sb3_peril.peril.task_setup import any_env_id, check_demonstrations


def _load_dataset_demonstrations(value: Any, env: Any = None) -> list[Demonstrations] | None:
    """Demonstrations from a Minari dataset id or folder (``None`` if ``value`` is not a string or path), refused
    when they were recorded on another env than ``env``'s.

    :param value: a ``demonstrations`` argument.
    :param env: the model's env (an id, an env or a VecEnv; ``None``: not checked).
    """
    if isinstance(value, (str, os.PathLike)):
        from sb3_peril.minari_demos import load_demonstrations

        return load_demonstrations(value, env_id=any_env_id(env))
    return None


class ZooPERIL(PERIL):
    """:class:`~sb3_peril.PERIL` with a fixed ``variant``, as registered in rl-zoo3 (``--algo peril``).

    Accepts everything :class:`~sb3_peril.PERIL` accepts, and ``demonstrations`` given as a Minari dataset id or
    folder written by ``sb3-peril demos`` (its tasks become ``train_tasks`` unless those are given).

    :param env: the environment (see :class:`~sb3_peril.PERIL`).
    :param policy: the policy.
    :param variant: must be ``None`` or the class's variant (it is fixed by the class).
    :param demonstrations: as :class:`~sb3_peril.PERIL`, or a Minari dataset id / folder.
    :param kwargs: the other arguments of :class:`~sb3_peril.PERIL`.
    """

    #: the preset of this zoo algorithm
    zoo_variant: ClassVar[str] = "peril"

    def __init__(
        self,
        env: Any = None,
        policy: Any = "MlpPolicy",
        variant: str | None = None,
        demonstrations: Any = None,
        **kwargs: Any,
    ) -> None:
        if variant is not None and str(variant).lower() != self.zoo_variant:
            raise ValueError(
                f"variant: {type(self).__name__} (rl-zoo3 algo {self.zoo_variant!r}) is the {self.zoo_variant!r} preset, "
                f"got variant={variant!r}; use --algo {variant} instead"
            )
        loaded = _load_dataset_demonstrations(demonstrations, env)
        if loaded is not None:
            demonstrations = loaded
            if kwargs.get("train_tasks") is None:
                kwargs["train_tasks"] = [d.task for d in loaded]
            else:
                demonstrations = {d.task: d for d in loaded}
        super().__init__(env=env, policy=policy, variant=self.zoo_variant, demonstrations=demonstrations, **kwargs)

    @classmethod
    def load(cls, path: Any, env: Any = None, device: Any = "auto", **kwargs: Any) -> Any:  # type: ignore[override]
        """:meth:`PERIL.load <stable_baselines3.common.base_class.BaseAlgorithm.load>`, with dataset demonstrations.

        rl-zoo3 passes the YAML's hyperparameters when it continues training (``-i``): a ``demonstrations`` dataset
        id or folder is loaded here, ``variant`` must match the class.

        :param path: the saved model.
        :param env: the environment.
        :param device: the device.
        :param kwargs: attributes to overwrite after loading (as SB3).
        """
        variant = kwargs.pop("variant", None)
        if variant is not None and str(variant).lower() != cls.zoo_variant:
            raise ValueError(f"variant: {cls.__name__} is the {cls.zoo_variant!r} preset, got variant={variant!r}")
        loaded = _load_dataset_demonstrations(kwargs.get("demonstrations"), env)
        if loaded is not None:
            kwargs["demonstrations"] = loaded
        model = super().load(path, env=env, device=device, **kwargs)
        if loaded is not None and model.train_tasks:
            demos = {d.task: d for d in loaded}
            model.demonstrations = check_demonstrations(demos, model, model.observation_space, model.action_space)
        return model


class PERILA(ZooPERIL):
    """PERIL-A (PERIL with the auxiliary belief loss) as a zoo algorithm (``--algo peril_a``); see :class:`ZooPERIL`."""

    zoo_variant: ClassVar[str] = "peril_a"


class MetaIL(ZooPERIL):
    """MetaIL, as its tuning chose it, as a zoo algorithm (``--algo metail``); see :class:`ZooPERIL`."""

    zoo_variant: ClassVar[str] = "metail"


class MetaILPaper(ZooPERIL):
    """MetaIL, the paper's recipe as written, as a zoo algorithm (``--algo metail_paper``); see :class:`ZooPERIL`."""

    zoo_variant: ClassVar[str] = "metail_paper"


class PEARL(ZooPERIL):
    """PEARL (no demonstrations), as its tuning chose it, as a zoo algorithm (``--algo pearl``); see :class:`ZooPERIL`."""

    zoo_variant: ClassVar[str] = "pearl"


class PEARLPaper(ZooPERIL):
    """PEARL, the paper's recipe as written, as a zoo algorithm (``--algo pearl_paper``); see :class:`ZooPERIL`."""

    zoo_variant: ClassVar[str] = "pearl_paper"


#: the zoo algorithms of the project, by ``--algo`` name
ZOO_ALGOS: dict[str, type[ZooPERIL]] = {
    "peril": ZooPERIL,
    "peril_a": PERILA,
    "metail": MetaIL,
    "metail_paper": MetaILPaper,
    "pearl": PEARL,
    "pearl_paper": PEARLPaper,
}
