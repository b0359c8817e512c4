"""Tiny real stable-baselines3 models (a few hundred steps each) laid out the way SB3's docs,
the RL Zoo and users save them, plus unusable files: the inputs of the model-loading tests.

:func:`build` trains them into a directory and returns their paths by name; the tests share one
set per session (``tests/agents/conftest.py``).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import gymnasium as gym

import trailer_env

#: the id every tiny model is trained on (v1 linear: 4 action channels)
ENV_ID = trailer_env.ids(1, "linear")[0]
#: a v0 id: a model of ENV_ID does not fit its spaces
OTHER_ID = trailer_env.ids(0, "linear")[0]
ZOO_NAME = ENV_ID.replace("/", "-")  #: the RL Zoo's name of ENV_ID's runs and files


def _off_policy(cls, env, **kw):
    return cls(
        "MlpPolicy",
        env,
        learning_starts=100,
        batch_size=32,
        buffer_size=500,
        train_freq=50,
        gradient_steps=1,
        policy_kwargs={"net_arch": [16, 16]},
        seed=0,
        device="cpu",
        **kw,
    )


def build(root: Path) -> dict[str, Path]:
    """Train the models into ``root``; ``{name: path}`` (see the body for the layouts)."""
    import torch
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)  # tiny networks: threads cost more than they give

    root.mkdir(parents=True, exist_ok=True)
    p: dict[str, Path] = {}
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV_ID)]))
    ppo = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu",
              policy_kwargs={"net_arch": [16, 16]})  # fmt: skip
    ppo.learn(128)
    # SB3's docs: the model and env.save("vec_normalize.pkl") in one folder
    (root / "sb3docs").mkdir()
    ppo.save(root / "sb3docs" / "ppo_trailer.zip")
    venv.save(str(root / "sb3docs" / "vec_normalize.pkl"))
    p["sb3docs"] = root / "sb3docs" / "ppo_trailer.zip"
    # the RL Zoo: logs/ppo/<env>_1/<env>.zip, its statistics in logs/ppo/<env>_1/<env>/vecnormalize.pkl
    run = root / "zoo" / "ppo" / f"{ZOO_NAME}_1"
    (run / ZOO_NAME).mkdir(parents=True)
    ppo.save(run / f"{ZOO_NAME}.zip")
    ppo.save(run / "best_model.zip")
    venv.save(str(run / ZOO_NAME / "vecnormalize.pkl"))
    (run / ZOO_NAME / "config.yml").write_text(
        "!!python/object/apply:collections.OrderedDict\n- - - normalize\n    - true\n"
    )
    p["zoo"] = run / f"{ZOO_NAME}.zip"
    p["zoo_best"] = run / "best_model.zip"
    # trained under VecNormalize, the statistics not saved
    (root / "nostats").mkdir()
    ppo.save(root / "nostats" / "ppo.zip")
    p["nostats"] = root / "nostats" / "ppo.zip"
    p["vecnorm"] = root / "sb3docs" / "vec_normalize.pkl"
    # off-policy algorithms on raw observations
    env = gym.make(ENV_ID)
    for name, cls in (("sac", SAC), ("td3", TD3)):
        model = _off_policy(cls, env)
        model.learn(200)
        model.save(root / f"{name}.zip")
        p[name] = root / f"{name}.zip"
    # unusable files
    p["empty"] = root / "empty.zip"
    p["empty"].write_bytes(b"")
    p["corrupt"] = root / "corrupt.zip"
    p["corrupt"].write_bytes(b"this is not a zip file at all")
    data = p["sac"].read_bytes()
    p["truncated"] = root / "truncated.zip"
    p["truncated"].write_bytes(data[: len(data) // 2])
    p["notsb3"] = root / "notsb3.zip"
    with zipfile.ZipFile(p["notsb3"], "w") as z:
        z.writestr("readme.txt", "a zip, but no stable-baselines3 model in it")
    p["unknown_algo"] = root / "unknown_algo.zip"
    with zipfile.ZipFile(p["sac"]) as src, zipfile.ZipFile(p["unknown_algo"], "w") as dst:
        for item in src.namelist():
            text = src.read(item)
            if item == "data":
                d = json.loads(text)
                d["policy_class"]["__module__"] = "my_lab.algorithms.policies"
                text = json.dumps(d).encode()
            dst.writestr(item, text)
    p["bad_pkl"] = root / "bad_vecnormalize.pkl"
    p["bad_pkl"].write_bytes(b"not a pickle")
    return p
