"""sb3-peril: PERIL (probabilistic embeddings for hybrid meta-RL and imitation learning) for Stable-Baselines3."""

from __future__ import annotations

from typing import TYPE_CHECKING

from sb3_peril.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from sb3_peril.demonstrations import Demonstrations, generate_demonstrations
    from sb3_peril.noisy_bc import NoisyBC
    from sb3_peril.peril import PERIL, MlpPolicy, PERILPolicy
    from sb3_peril.peril.adaptation import AdaptationResult, adapt
    from sb3_peril.peril.context_encoder import ContextEncoder
    from sb3_peril.peril.evaluation import evaluate_tasks
    from sb3_peril.peril.presets import PRESETS, VARIANTS, get_preset
    from sb3_peril.peril.task_buffers import TaskBuffers

__version__ = "0.1.0"

#: the public names and the modules that define them, imported on first use: ``import sb3_peril`` (and with it the
#: ``sb3-peril`` command line, whose help needs none of them) does not import torch until a name is asked for
_LAZY = {
    "Demonstrations": "sb3_peril.demonstrations",
    "generate_demonstrations": "sb3_peril.demonstrations",
    "NoisyBC": "sb3_peril.noisy_bc",
    "PERIL": "sb3_peril.peril",
    "MlpPolicy": "sb3_peril.peril",
    "PERILPolicy": "sb3_peril.peril",
    "AdaptationResult": "sb3_peril.peril.adaptation",
    "adapt": "sb3_peril.peril.adaptation",
    "evaluate_tasks": "sb3_peril.peril.evaluation",
    "ContextEncoder": "sb3_peril.peril.context_encoder",
    "PRESETS": "sb3_peril.peril.presets",
    "VARIANTS": "sb3_peril.peril.presets",
    "get_preset": "sb3_peril.peril.presets",
    "TaskBuffers": "sb3_peril.peril.task_buffers",
}

__getattr__, __dir__ = lazy_exports(__name__, globals(), _LAZY)


__all__ = [
    "PERIL",
    "PRESETS",
    "VARIANTS",
    "AdaptationResult",
    "ContextEncoder",
    "Demonstrations",
    "MlpPolicy",
    "NoisyBC",
    "PERILPolicy",
    "TaskBuffers",
    "__version__",
    "adapt",
    "evaluate_tasks",
    "generate_demonstrations",
    "get_preset",
]
