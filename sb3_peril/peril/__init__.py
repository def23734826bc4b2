"""PERIL as an SB3 SAC subclass."""

from sb3_peril.peril.peril import PERIL
from sb3_peril.peril.policies import MlpPolicy, PERILPolicy

__all__ = ["PERIL", "MlpPolicy", "PERILPolicy"]
