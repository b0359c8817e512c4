"""Mirror averaging: a learned policy made exactly symmetric about the lane's centre line.

The v2 and v3 tasks are symmetric: the reflection of a trajectory is a trajectory of the
reflected episode (:func:`trailer_env.envs.v2.layout.mirror_maps`, checked on the plant in
``tests/envs/test_mirror.py``), so a good policy answers a reflected observation with the
reflected action.  A trained network need not: a policy that steers a few centimetres to one
side where nothing happens has learned a bias that the reflection shows.  :class:`MirrorAveraged`
averages the policy with its reflection,

    a(o) = (pi(o) + S pi(M o)) / 2,

with ``M`` the observation's reflection and ``S`` the actions' signs.  The average is
equivariant, ``a(M o) = S a(o)``, whatever ``pi`` is: a constant bias cancels, and where ``pi``
is already symmetric it changes nothing.  It is the test-time form of the symmetry that Yu,
Turk and Liu (2018) and Abdolhosseini et al. (2019) impose on locomotion policies
(``docs/sources.md``).  For a batch of observations both halves are one call of the wrapped
policy; for one observation, two.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["MirrorAveraged", "mirror_averaged"]


class MirrorAveraged:
    """``predict`` of ``(learned(o) + action_sign * learned(o[perm] * sign)) / 2``.

    ``learned``: a stateless ``predict`` object on raw observations (e.g.
    :class:`agents.controllers.ppo.NormalizedPolicy`); ``perm``, ``sign``, ``action_sign``: the
    reflection of :func:`trailer_env.envs.v2.layout.mirror_maps`.  With ``deterministic=False``
    each half is a sample of the learned policy, so the result is the mean of two samples.
    """

    def __init__(self, learned: Any, perm: np.ndarray, sign: np.ndarray, action_sign: np.ndarray):
        self.learned = learned
        self.perm = np.asarray(perm, dtype=np.int64)
        self.sign = np.asarray(sign, dtype=np.float32)
        self.action_sign = np.asarray(action_sign, dtype=np.float32)
        n = self.perm.size
        if self.sign.shape != (n,) or sorted(self.perm.tolist()) != list(range(n)):
            raise ValueError(f"mirror maps: perm must permute {n} entries and sign have {n}")
        if not (np.all(np.abs(self.sign) == 1) and np.all(np.abs(self.action_sign) == 1)):
            raise ValueError("mirror maps: every sign must be +1 or -1")

    def reflect(self, observation: Any) -> np.ndarray:
        """The reflected observation(s) (float32, same shape)."""
        obs = np.asarray(observation, dtype=np.float32)
        if obs.shape[-1:] != self.perm.shape:
            raise ValueError(
                f"observation of shape {obs.shape}: the mirror maps have {self.perm.size} entries"
            )
        return (obs[..., self.perm] * self.sign).astype(np.float32)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """SB3 protocol on one observation ``(n,)`` or a batch ``(b, n)``."""
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        rows = obs.reshape(1, -1) if single else obs
        reflected = self.reflect(rows)  # checks the shape before the network sees it
        if single:  # two one-row calls: a two-row product may enter torch's thread pool, which
            # hangs in a process forked after the parent used it (the benchmark's workers)
            kw = {"state": state, "episode_start": episode_start, "deterministic": deterministic}
            a, _ = self.learned.predict(rows, **kw)
            b, state = self.learned.predict(reflected, **kw)
            act = np.stack([np.asarray(x, np.float32).reshape(1, -1) for x in (a, b)])
        else:
            both = np.concatenate([rows, reflected])
            act, state = self.learned.predict(
                both, state=state, episode_start=episode_start, deterministic=deterministic
            )
        act = np.asarray(act, dtype=np.float32).reshape(2, rows.shape[0], -1)
        if act.shape[-1] != self.action_sign.size:
            raise ValueError(
                f"learned action of {act.shape[-1]} channels: the mirror maps have {self.action_sign.size}"
            )
        out = (0.5 * (act[0] + self.action_sign * act[1])).astype(np.float32)
        return (out[0] if single else out), state


def mirror_averaged(learned: Any, env_id: str, obs_index: Mapping[str, int]) -> MirrorAveraged:
    """:class:`MirrorAveraged` of ``learned`` with the maps of an observation of ``env_id`` whose
    entries sit at ``obs_index`` (``env.unwrapped.obs_index``): a v2 or later id (``ValueError``
    naming the id on another, whose observation has no mirror maps)."""
    from trailer_env.envs.v2.layout import mirror_maps
    from trailer_env.tasks import drives_yawroll

    if not drives_yawroll(env_id):
        raise ValueError(
            f"mirror averaging needs a v2 or later id (their observation's mirror maps); got {env_id}"
        )
    names = [n for n, _ in sorted(obs_index.items(), key=lambda kv: kv[1])]
    return MirrorAveraged(learned, *mirror_maps(names))
