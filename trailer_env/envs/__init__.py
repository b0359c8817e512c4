"""Gymnasium environments of trailer-env (registered in :mod:`trailer_env`)."""

from trailer_env.envs.config import OPTION_KEYS, TrailerEnvConfig
from trailer_env.envs.env import TractorTrailerEnv, TractorTrailerVectorEnv

__all__ = ["TrailerEnvConfig", "OPTION_KEYS", "TractorTrailerEnv", "TractorTrailerVectorEnv"]
