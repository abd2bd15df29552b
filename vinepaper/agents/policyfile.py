"""Policy files (``policy.safetensors``): the weights acting needs and the settings that rebuild the network,
as data only (:mod:`vinepaper.agents.savefile`: safetensors plus a JSON header, every tensor's sha256 checked).

Meta of a policy file::

    {"kind": "policy", "algo": "ppo", "vinepaper_version": "...",
     "observation_space": {"shape": [407], "dtype": "float32"}, "action_space": {"shape": [4], "dtype": "float32"},
     "seed": 0, "num_timesteps": 3000000,
     "config": {...}          # recurrent SAC/TD3: their OffPolicyConfig
     "policy_kwargs": {...}}  # SB3 agents: net_arch, activation, LSTM sizes

:func:`read_policy` rebuilds the agent's policy from the registry's classes and the meta (never from the file's
code: there is none) and loads the weights strictly. SB3's zip format is only reached through the two explicit,
trusted-files-only doors: :func:`import_sb3_zip` (convert a zip written by an older vinepaper or by SB3) and
:func:`export_sb3_zip` (hand a policy to SB3 tools).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vinepaper.agents import savefile
from vinepaper.agents.registry import agent_spec

POLICY_FILE = "policy.safetensors"
_ACTIVATIONS = ("relu", "tanh")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("vinepaper")
    except PackageNotFoundError:
        return "unknown"


def _spaces(spec):
    """The observation and action spaces of ``spec``'s policy: the MDP's, or a path-conditioned agent's."""
    if spec.path is not None:
        from vinepaper.agents import pathfollow

        return pathfollow.observation_space(), pathfollow.action_space()
    from vinepaper.sim.env import action_space, observation_space
    from vinepaper.sim.mdp import MDPParams

    return observation_space(), action_space(MDPParams())


def _spaces_meta(spec) -> dict[str, Any]:
    o, a = _spaces(spec)
    return {"observation_space": {"shape": list(o.shape), "dtype": str(o.dtype)},
            "action_space": {"shape": list(a.shape), "dtype": str(a.dtype)}}


def _sb3_policy_kwargs(policy) -> dict[str, Any]:
    import torch

    data = policy._get_constructor_parameters()
    names = {torch.nn.ReLU: "relu", torch.nn.Tanh: "tanh"}
    act = data.get("activation_fn", torch.nn.ReLU)
    if act not in names:
        raise ValueError(f"activation {act!r} has no name in a policy file: use ReLU or Tanh")
    kw = {"net_arch": data.get("net_arch"), "activation": names[act]}
    if hasattr(policy, "lstm_actor"):
        kw["lstm_hidden_size"] = policy.lstm_actor.hidden_size
        kw["n_lstm_layers"] = policy.lstm_actor.num_layers
    return kw


def _write(path, algo: str, tree: dict, settings: dict, seed, num_timesteps) -> Path:
    meta = {"kind": "policy", "algo": algo, "vinepaper_version": _version(), **_spaces_meta(agent_spec(algo)),
            "seed": seed, "num_timesteps": int(num_timesteps), **settings}
    return savefile.save(path, tree, meta)


def write_policy(model, path) -> Path:
    """Write ``model``'s policy (recurrent SAC/TD3: the actor; SB3 agents: ``model.policy``) to ``path``."""
    algo = getattr(model, "algo", None) or _sb3_algo(model)
    seed, steps = getattr(model, "seed", None), model.num_timesteps
    if agent_spec(algo).networks is not None:
        return _write(path, algo, {"actor": model.actor.state_dict()}, {"config": dict(model.config.__dict__)},
                      seed, steps)
    settings = {"policy_kwargs": _sb3_policy_kwargs(model.policy)}
    if agent_spec(algo).path is not None:  # how its actions become torques
        mode, bound = model.path_settings
        settings["path"] = {"mode": mode, "bound": float(bound)}
    return _write(path, algo, {"policy": model.policy.state_dict()}, settings, seed, steps)


def _sb3_algo(model) -> str:
    from vinepaper.agents.registry import AGENTS

    name = f"{type(model).__module__.split('.')[0]}:{type(model).__name__}"
    hits = [a for a, s in AGENTS.items() if s.cls == name]
    if not hits:
        raise ValueError(f"{type(model).__name__} is not one of vinepaper's agents")
    return hits[0]


def _check_spaces(spec, meta: dict, path) -> None:
    want = _spaces_meta(spec)
    for key in ("observation_space", "action_space"):
        if meta.get(key) != want[key]:
            raise savefile.SaveFileError(f"{path}: its {key} {meta.get(key)!r} is not this vinepaper's {want[key]!r}"
                                         " (a policy for another environment)")


DTYPES = ("float64", "float32")
#: A policy's widest layer and most parameters: far above every agent's (PPO 0.34 M, SAC 0.96 M, TD3 1.11 M with their
#: critics), checked on the header before a network is built.
MAX_WIDTH = 4096
MAX_LAYERS = 16
MAX_PARAMETERS = 20_000_000


def _leaves(tree, prefix=""):
    """``(name, tensor)`` of every tensor in a loaded tree."""
    import torch

    if isinstance(tree, torch.Tensor):
        yield prefix, tree
    elif isinstance(tree, dict):
        for k, v in tree.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(tree, list | tuple):
        for i, v in enumerate(tree):
            yield from _leaves(v, f"{prefix}.{i}")


def _check_sizes(spec, meta: dict, path) -> None:
    """Refuse, before anything is built or read, a header whose network would be larger than any agent's: widths,
    depth, LSTM layers (SB3 agents' settings) and the tensors' total size (:data:`MAX_PARAMETERS`)."""
    def bad(why):
        return savefile.SaveFileError(f"{path}: {why}: not a policy of vinepaper's shape")

    kw = meta.get("policy_kwargs") or {}
    if not isinstance(kw, dict):
        raise bad("malformed policy_kwargs")
    arch = kw.get("net_arch")
    parts = arch.values() if isinstance(arch, dict) else [arch] if arch is not None else []
    for part in parts:
        if not isinstance(part, list) or len(part) > MAX_LAYERS:
            raise bad(f"net_arch {arch!r} is not a list of at most {MAX_LAYERS} widths")
        for w in part:
            if isinstance(w, bool) or not isinstance(w, int) or not 1 <= w <= MAX_WIDTH:
                raise bad(f"a layer width {w!r} outside 1..{MAX_WIDTH}")
    for key, top in (("lstm_hidden_size", MAX_WIDTH), ("n_lstm_layers", 8)):
        v = kw.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= top):
            raise bad(f"{key} {v!r} outside 1..{top}")
    total = 0
    for _name, (_dtype, shape) in savefile.tensor_shapes(path).items():
        n = 1
        for d in shape:
            n *= d if isinstance(d, int) and d >= 0 else 0
        total += n
    if total > MAX_PARAMETERS:
        raise bad(f"{total:,} parameters, more than {MAX_PARAMETERS:,}")


def read_policy(algo: str, path, device: str = "auto", dtype: str = "float64"):
    """The policy in ``path`` as an object with ``predict(obs, state, episode_start, deterministic)``.

    Refuses, before reading any tensor, a file that is not a vinepaper policy file (an SB3 zip among them) or one
    written for another algorithm.

    :param dtype: ``"float64"`` (the default; what every evaluation uses: the same actions on every CPU, see
        :mod:`vinepaper.agents.exact`) or ``"float32"`` (the weights' own precision, as trained; faster, but its
        closed-loop rollouts depend on the CPU's instruction set, the thread count and the batch).
    """
    import torch

    if dtype not in DTYPES:
        raise ValueError(f"unknown dtype {dtype!r}: use one of {', '.join(DTYPES)}")
    tdtype = getattr(torch, dtype)

    spec = agent_spec(algo)
    header = savefile.read_meta(path)  # names a path that is not one
    path = Path(path)
    meta = header["meta"]
    if meta.get("kind") != "policy":
        raise savefile.SaveFileError(f"{path} holds a {meta.get('kind')!r}, not a policy")
    if meta.get("algo") != spec.name:
        raise savefile.SaveFileError(f"{path} holds a {meta.get('algo')!r} policy, not {spec.name!r}: "
                                     f"load it with algo={meta.get('algo')!r}")
    _check_spaces(spec, meta, path)
    for key in ("seed", "num_timesteps"):
        v = meta.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int)):
            raise savefile.SaveFileError(f"{path}: malformed header ({key} {v!r} is not a whole number)")
    _check_sizes(spec, meta, path)
    from stable_baselines3.common.utils import get_device

    dev = get_device(device)
    tree, meta = savefile.load(path)
    for name, t in _leaves(tree):
        if t.dtype != torch.float32:
            raise savefile.SaveFileError(f"{path}: weight {name!r} is {t.dtype}, not float32: not a policy vinepaper "
                                         "wrote (it would be cast silently)")
        if not torch.isfinite(t).all():
            raise savefile.SaveFileError(f"{path}: weight {name!r} holds NaN or infinite values: the policy diverged "
                                         "or the file was edited; retrain or restore it")
    cls = spec.load_class()
    try:
        if spec.networks is not None:
            from vinepaper.agents.registry import OffPolicyConfig
            from vinepaper.config import from_dict

            model = cls(None, from_dict(OffPolicyConfig, meta.get("config") or {}), seed=meta.get("seed") or 0,
                        device=str(dev))
            model.actor.load_state_dict(tree["actor"])
            model.actor.to(tdtype)  # predict() follows the actor's dtype
            model.num_timesteps = int(meta.get("num_timesteps") or 0)
            return model
        kw = dict(meta.get("policy_kwargs") or {})
        act = kw.pop("activation", "relu")
        if act not in _ACTIVATIONS:
            raise savefile.SaveFileError(f"{path}: unknown activation {act!r} (one of {_ACTIVATIONS})")
        act_fn = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[act]
        policy = cls.policy_aliases[spec.policy](*_spaces(spec), lambda _: 0.0, activation_fn=act_fn, **kw)
        policy.load_state_dict(tree["policy"])
    except (RuntimeError, KeyError, TypeError) as exc:
        raise savefile.SaveFileError(f"{path} does not hold a {algo} policy of vinepaper's shape: "
                                     f"{str(exc).splitlines()[0]}") from None
    policy.to(dev)
    policy.set_training_mode(False)
    if dtype == "float64":
        from vinepaper.agents.exact import Float64Policy

        policy = Float64Policy(policy)
    if spec.path is not None:  # it acts on weighted A*'s path: the episode loop drives it through PathPolicy
        from vinepaper.agents.pathfollow import PathPolicy

        how = meta.get("path")
        if not isinstance(how, dict) or how.get("mode") != spec.path:
            raise savefile.SaveFileError(f"{path}: a {algo} policy file must say how its actions become torques "
                                         f"(a 'path' entry with mode {spec.path!r}); rewrite it with save_policy")
        try:
            return PathPolicy(policy, how["mode"], how.get("bound", 3.0))
        except ValueError as exc:
            raise savefile.SaveFileError(f"{path}: {exc}") from None
    return policy


def import_sb3_zip(algo: str, src, dst=None, *, trusted: bool = False) -> Path:
    """Convert a policy zip (an older vinepaper's ``policy.zip`` or SB3's) into a policy file.

    **Trusted files only**: reading a zip unpickles what it holds, which can run code. Pass ``trusted=True`` to
    say you trust ``src``. The converted policy is checked to act exactly as the zip's on a batch of observations.
    """
    if not trusted:
        raise ValueError(f"converting {src} unpickles it, which runs any code it holds: pass trusted=True only "
                         "for a file you or vinepaper wrote")
    import numpy as np
    import torch

    if agent_spec(algo).path is not None:
        raise ValueError(f"{algo} is path-conditioned: its policy file also says how its actions become torques, which "
                         "an SB3 zip does not; export it from its run (vinepaper.experiments.rundir.export_policy)")
    src = Path(src)
    dst = Path(dst) if dst is not None else src.with_name(POLICY_FILE)
    old = _load_zip(algo, src)
    if agent_spec(algo).networks is not None:
        write_policy(old, dst)
    else:
        _write(dst, agent_spec(algo).name, {"policy": old.state_dict()}, {"policy_kwargs": _sb3_policy_kwargs(old)},
               None, 0)
    new = read_policy(algo, dst, device="cpu", dtype="float32")
    rng = np.random.default_rng(0)
    obs = rng.uniform(0, 1, (8, *_spaces_meta(agent_spec(algo))["observation_space"]["shape"])).astype(np.float32)
    starts = np.ones(8, bool)
    with torch.no_grad():
        a_old, _ = old.predict(obs, None, starts, deterministic=True)
        a_new, _ = new.predict(obs, None, starts, deterministic=True)
    if not np.array_equal(a_old, a_new):
        dst.unlink(missing_ok=True)
        raise ValueError(f"{src}: the converted policy acts differently from the zip's; nothing written")
    return dst


def _load_zip(algo: str, path: Path):
    """A policy zip as the old loader read it (unpickles: trusted files only; see import_sb3_zip)."""
    from stable_baselines3.common.save_util import load_from_zip_file

    spec = agent_spec(algo)
    cls = spec.load_class()
    data, params, _ = load_from_zip_file(path, device="cpu")
    if spec.networks is not None:
        from vinepaper.agents.registry import OffPolicyConfig
        from vinepaper.config import from_dict

        model = cls(None, from_dict(OffPolicyConfig, data["config"]), seed=data["seed"], device="cpu")
        model.actor.load_state_dict(params["actor"])
        model.num_timesteps = data["num_timesteps"]
        return model
    if not data or "policy_data" not in data:
        raise ValueError(f"{path} is not a policy zip written by vinepaper (algo {algo!r})")
    policy = cls.policy_aliases[spec.policy](**data["policy_data"])
    policy.load_state_dict(params["policy"])
    policy.set_training_mode(False)
    return policy


def export_sb3_zip(algo: str, src, dst) -> Path:
    """Write the policy file ``src`` as a zip for SB3 tools: for the SB3 agents the algorithm's own zip
    (``PPO.load(dst)`` reads it; optimiser state fresh), for recurrent SAC/TD3 what their ``save_policy`` writes.

    The zip is pickle-based, like every SB3 zip: hand it only to people who trust you, and load only zips you trust.
    """
    from stable_baselines3.common.save_util import save_to_zip_file

    spec = agent_spec(algo)
    policy = read_policy(algo, src, device="cpu", dtype="float32")
    dst = Path(dst)
    if spec.networks is not None:
        data = {"algo": policy.algo, "config": policy.config.__dict__, "seed": policy.seed, "weights_only": True,
                "num_timesteps": policy.num_timesteps, "n_updates": 0}
        save_to_zip_file(dst, data=data, params={"actor": policy.actor.state_dict()})
        return dst
    from vinepaper.agents.factory import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    meta = savefile.read_meta(src)["meta"]
    kw = dict(meta.get("policy_kwargs") or {})
    hyper = {"activation": kw.get("activation", "relu")}
    if spec.name in ("sac_ff", "td3_ff"):
        hyper["buffer_size"] = 1
    model = make_agent(spec.name, VineyardVecEnv(1, "synthetic", seed=0), hyper, seed=0, device="cpu")
    model.policy.load_state_dict(policy.state_dict())
    model.num_timesteps = int(meta.get("num_timesteps") or 0)
    model.save(dst)
    return dst
