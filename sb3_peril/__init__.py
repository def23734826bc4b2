"""sb3-peril: PERIL (probabilistic embeddings for hybrid meta-RL and imitation learning) for Stable-Baselines3."""

from sb3_peril.demonstrations import Demonstrations, generate_demonstrations
from sb3_peril.noisy_bc import NoisyBC
from sb3_peril.peril import PERIL, MlpPolicy, PERILPolicy
from sb3_peril.peril.adaptation import AdaptationResult, adapt, evaluate_tasks
from sb3_peril.peril.context_encoder import ContextEncoder
from sb3_peril.peril.presets import PRESETS, VARIANTS, get_preset
from sb3_peril.peril.task_buffers import TaskBuffers

__version__ = "0.1.0"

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
