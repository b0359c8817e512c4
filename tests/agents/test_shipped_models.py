"""The shipped PPO baselines load and act: the v0 ones on the v0 ids, the v1 ones on the v1 ids."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import trailer_env
from agents.controllers.mirror import MirrorAveraged
from agents.controllers.ppo import SHIPPED_MODEL_DIR, SHIPPED_MODELS
from agents.controllers.residual import ResidualPolicy
from agents.loading import load_controller


@pytest.mark.parametrize("name", ["ppo", "ppo_linear"])
def test_shipped_files_complete(name):
    stem = {"ppo": "ppo_nonlinear", "ppo_linear": "ppo_linear"}[name]
    for suffix in (".zip", ".vecnormalize.pkl", ".json"):
        assert (SHIPPED_MODEL_DIR / f"{stem}{suffix}").is_file()
    meta = json.loads((SHIPPED_MODEL_DIR / f"{stem}.json").read_text())
    want = (
        "trailer_env/TractorTrailer-v0" if name == "ppo_linear" else "trailer_env/TractorTrailerNonlinear-v0"
    )
    assert meta["args"]["env_id"] == want


@pytest.mark.parametrize("name", ["ppo", "ppo_linear"])
@pytest.mark.parametrize("env_id", trailer_env.V0_IDS)
def test_shipped_model_acts(name, env_id):
    pol = load_controller(name, env_id)
    assert isinstance(pol, ResidualPolicy)
    env = gym.make(env_id)
    obs, _ = env.reset(seed=20_000_001, options={"gust": None, "speed": 12.0, "curvature": 0.0})
    total = 0.0
    for _ in range(100):
        a, _ = pol.predict(obs, deterministic=True)
        assert a.shape == (1,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
        obs, r, te, tr, info = env.step(a)
        total += r
        assert not te, info["termination"]
    batch, _ = pol.predict(np.stack([obs, obs]))
    assert batch.shape == (2, 1)
    assert total > 50.0


def test_corrupt_shipped_style_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "ppo_nonlinear.zip"
    bad.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ValueError, match="ppo_nonlinear.zip"):
        load_controller(str(bad), trailer_env.ENV_IDS[1])


V1_STEMS = {
    "ppo_v1_nonlinear": trailer_env.V1_IDS[1],
    "ppo_v1_nonlinear_seed2": trailer_env.V1_IDS[1],
    "ppo_v1_nonlinear_seed3": trailer_env.V1_IDS[1],
    "ppo_v1_linear": trailer_env.V1_IDS[0],
}


def check_shipped_files(stem: str, env_id: str, allowed: set[str]) -> None:
    """The stem's four files exist, it was trained on ``env_id`` with the seed its name says,
    with ``python train.py``'s defaults for that id but for the fields in ``allowed``, and its
    recorded command names no path of the machine it was trained on."""
    for suffix in (".zip", ".vecnormalize.pkl", ".json", ".eval.json"):
        assert (SHIPPED_MODEL_DIR / f"{stem}{suffix}").is_file()
    meta = json.loads((SHIPPED_MODEL_DIR / f"{stem}.json").read_text())
    assert meta["args"]["env_id"] == env_id
    from agents.training.args import defaults_for

    defaults = defaults_for(env_id)
    differ = {k for k, v in meta["args"].items() if k in defaults and defaults[k] != v}
    assert differ <= {"seed", "env_id", "out_dir", "exp_name"} | allowed, differ
    want_seed = 2 if stem.endswith("_seed2") else 3 if stem.endswith("_seed3") else 1
    assert meta["args"]["seed"] == want_seed
    assert not any("/" in str(t) and not str(t).startswith("trailer_env/") for t in meta["command"])


@pytest.mark.parametrize("stem", sorted(V1_STEMS))
def test_shipped_v1_files_complete(stem):
    check_shipped_files(stem, V1_STEMS[stem], set())


@pytest.mark.parametrize("name", ["ppo", "ppo_linear"])
@pytest.mark.parametrize("env_id", trailer_env.V1_IDS)
def test_shipped_v1_model_acts_on_every_channel(name, env_id):
    """``ppo`` on a v1 id is the v1 baseline (every action channel), not the v0 steer policy."""
    pol = load_controller(name, env_id)
    env = gym.make(env_id)
    obs, _ = env.reset(seed=20_000_001, options={"gust": None, "speed": 20.0, "curvature": 0.0})
    total = 0.0
    for _ in range(100):
        a, _ = pol.predict(obs, deterministic=True)
        assert a.shape == env.action_space.shape and a.dtype == np.float32
        assert env.action_space.contains(a)
        obs, r, te, tr, info = env.step(a)
        total += r
        assert not te, info["termination"]
    assert total > 50.0


def test_shipped_v1_model_reproduces_its_eval_json():
    """The main v1 baseline's deterministic returns on three of its validation seeds are the
    ones stored with it: same seeds, same model, same env code.  Bit for bit only on the
    platform it was trained on (an AVX-512 machine: the reset's OpenBLAS solves round
    differently on AVX2), so within 1e-6 relative (measured on AVX2: 2e-9)."""
    from agents.benchmark.evaluation import evaluate

    stored = json.loads((SHIPPED_MODEL_DIR / "ppo_v1_nonlinear.eval.json").read_text())
    ppo = stored["controllers"]["ppo"]
    seeds = ppo["seeds"][:3]
    again = evaluate(load_controller("ppo", trailer_env.V1_IDS[1]), trailer_env.V1_IDS[1], seeds)
    assert again["returns"] == pytest.approx(ppo["returns"][:3], rel=1e-6, abs=0.0)
    assert again["returns"] != pytest.approx([r + 1e-3 for r in ppo["returns"][:3]], rel=1e-6, abs=0.0)


V2 = trailer_env.ids(2)
#: the shipped v2 models and the id each was trained on
V2_STEMS = {
    "ppo_v2_nonlinear": V2[1],
    "ppo_v2_nonlinear_seed2": V2[1],
    "ppo_v2_nonlinear_seed3": V2[1],
    "ppo_v2_linear": V2[0],
    "ppo_v2_lagrangian": V2[1],
}


#: the shipped v3 models and the id each was trained on
V3 = trailer_env.ids(3)
V3_STEMS = {stem.replace("_v2_", "_v3_"): V3[V2.index(eid)] for stem, eid in V2_STEMS.items()}


@pytest.mark.parametrize("stem", sorted(V2_STEMS) + sorted(V3_STEMS))
def test_shipped_v2_and_v3_files_complete(stem):
    # the thread count of the updates and the checkpoint interval are the run's own, recorded
    # in its .json (a thread count can change the weights: docs/training.md, "Shipped v2 models")
    allowed = {"update_threads", "checkpoint_freq"}
    allowed |= {"cost_limit"} if stem.endswith("_lagrangian") else set()
    check_shipped_files(stem, {**V2_STEMS, **V3_STEMS}[stem], allowed)


@pytest.mark.parametrize("version", [2, 3])
def test_shipped_v2_and_v3_model_is_a_residual_on_esc_and_reproduces_its_eval_json(version):
    """``ppo`` on a v2 (v3) id is PPO's correction to esc on every channel, and its deterministic
    returns on three validation seeds are the stored ones (within 1e-6 relative: the platform
    of training rounds the reset's solves as this one does, or nearly)."""
    from agents.benchmark.evaluation import evaluate

    env_id = trailer_env.ids(version, "nonlinear")[0]
    pol = load_controller("ppo", env_id)
    assert isinstance(pol, ResidualPolicy) and type(pol.base).__name__ == "StabilityV2"
    stored = json.loads((SHIPPED_MODEL_DIR / f"ppo_v{version}_nonlinear.eval.json").read_text())
    ppo = stored["controllers"]["ppo"]
    seeds = ppo["seeds"][:3]
    again = evaluate(pol, env_id, seeds)
    assert again["returns"] == pytest.approx(ppo["returns"][:3], rel=1e-6, abs=0.0)


def _pickled_modules(raw: bytes) -> set[str]:
    """The modules a pickle's globals name (``GLOBAL`` and the strings before ``STACK_GLOBAL``)."""
    import pickletools

    names, strings = set(), []
    for op, arg, _ in pickletools.genops(raw):
        if op.name == "GLOBAL":
            names.add(str(arg).split(" ")[0])
        elif op.name in ("SHORT_BINUNICODE", "BINUNICODE", "UNICODE"):
            strings.append(str(arg))
        elif op.name == "STACK_GLOBAL" and len(strings) >= 2:
            names.add(strings[-2])
    return names


def test_shipped_models_pickle_no_module_of_this_package():
    """The zips' pickled objects (spaces, schedules, the policy class) and the VecNormalize
    statistics name only SB3's, gymnasium's, numpy's, torch's and the standard library's
    modules: moving a module of ``agents`` or ``trailer_env`` cannot break loading them."""
    import base64
    import zipfile

    zips = sorted(SHIPPED_MODEL_DIR.glob("*.zip"))
    stems = {stem for version in SHIPPED_MODELS.values() for stem in version.values()}
    assert {z.stem for z in zips} >= stems and len(zips) >= 9
    seen: set[str] = set()
    for zp in zips:
        data = json.loads(zipfile.ZipFile(zp).read("data"))
        for value in data.values():
            if isinstance(value, dict) and ":serialized:" in value:
                seen |= _pickled_modules(base64.b64decode(value[":serialized:"]))
        seen |= _pickled_modules(zp.with_name(zp.stem + ".vecnormalize.pkl").read_bytes())
    assert "stable_baselines3.common.vec_env.vec_normalize" in seen  # the scan reads the pickles
    assert not [m for m in seen if m.split(".")[0] in ("agents", "trailer_env")]


@pytest.mark.parametrize("version", sorted(SHIPPED_MODELS))
def test_predict_without_sb3s_per_call_mode_switch_is_sb3s_predict(version):
    """NormalizedPolicy runs the body of SB3's BasePolicy.predict itself (no per-call
    set_training_mode): the actions equal model.predict's bit for bit, one observation or a
    batch, deterministic, for every shipped model; in training mode it defers to SB3."""
    from agents.controllers.ppo import NormalizedPolicy, load_shipped

    env_id = {0: trailer_env.V0_IDS[1], 1: trailer_env.V1_IDS[1]}.get(version) or trailer_env.ids(
        version, "nonlinear"
    )[0]
    env = gym.make(env_id)
    obs = [env.reset(seed=5)[0]]
    for _ in range(30):
        o, _, term, trunc, _ = env.step(env.action_space.sample())
        obs.append(env.reset()[0] if term or trunc else o)
    rng = np.random.default_rng(0)
    batch = np.stack(obs) + rng.normal(0, 0.5, (len(obs), obs[0].size)).astype(np.float32)
    for name in sorted(set(SHIPPED_MODELS[version])):
        pol = load_shipped(name, env_id)
        learned = pol.learned if isinstance(pol, ResidualPolicy) else pol
        learned = learned.learned if isinstance(learned, MirrorAveraged) else learned  # v3's
        assert isinstance(learned, NormalizedPolicy)
        assert learned._mean is learned.model.policy, name  # the actor's-mean path is the one compared
        for x in [*batch[:8], batch]:
            fast, _ = learned.predict(x)
            norm = learned.vecnormalize.normalize_obs(x).astype(np.float32)
            ref, _ = learned.model.predict(norm, deterministic=True)
            assert fast.dtype == ref.dtype and fast.shape == ref.shape and np.array_equal(fast, ref), name
        learned.model.policy.set_training_mode(True)
        try:
            again, _ = learned.predict(batch)
            assert not learned.model.policy.training  # SB3's own predict ran (it switches modes)
        finally:
            learned.model.policy.set_training_mode(False)
        assert np.array_equal(again, learned.predict(batch)[0])


def test_the_actors_mean_path_only_where_sb3_would_take_the_mean():
    """NormalizedPolicy takes the actor's mean for a deterministic action only for SB3's own
    Gaussian ActorCriticPolicy: not for a subclass that overrides a method of that path, not for
    a squashed distribution; a stochastic action goes through SB3."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    from agents.controllers.ppo import NormalizedPolicy, _mean_actor, load_shipped

    env_id = trailer_env.ids(2, "nonlinear")[0]
    learned = load_shipped("ppo", env_id).learned
    policy = learned.model.policy
    assert _mean_actor(policy) and not _mean_actor(None)

    class Tilted(ActorCriticPolicy):
        def _get_action_dist_from_latent(self, latent_pi):
            return super()._get_action_dist_from_latent(latent_pi + 1.0)

    cls = type(policy)
    try:
        policy.__class__ = Tilted
        assert not _mean_actor(policy) and NormalizedPolicy(learned.model, learned.vecnormalize)._mean is None
    finally:
        policy.__class__ = cls
    policy._squash_output = True  # SB3's property reads it
    try:
        assert policy.squash_output and not _mean_actor(policy)
    finally:
        policy._squash_output = False
    obs = gym.make(env_id).reset(seed=3)[0]
    import torch

    torch.manual_seed(0)
    a, _ = learned.predict(obs, deterministic=False)
    torch.manual_seed(0)
    norm = learned.vecnormalize.normalize_obs(obs).astype(np.float32)
    b, _ = learned.model.predict(norm, deterministic=False)
    assert np.array_equal(a, b) and not np.array_equal(a, learned.predict(obs)[0])
