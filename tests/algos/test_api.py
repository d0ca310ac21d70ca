"""The shared agent API: construction, acting, smoke runs, checkpoints and policy export."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from lab.algos import ALGORITHMS, LoopStep, Policy, load_policy_state, make_agent
from lab.algos.optim import FusedAdam
from lab.algos.precision import Bf16Layer
from tests.algos.conftest import ALGOS, FAST, IdentityEnv


def build(name, envs, seed=0, **extra):
    hp = {**FAST[name], **extra}
    return make_agent(
        name, envs.single_observation_space, envs.single_action_space,
        num_envs=envs.num_envs, seed=seed, **hp,
    )  # fmt: skip


def roundtrip(obj):
    buf = io.BytesIO()
    torch.save(obj, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)


def test_registry_defaults_are_the_papers():
    assert set(ALGORITHMS) == {"ddpg", "td3", "sac", "ppo"}
    td3 = ALGORITHMS["td3"].defaults
    assert (td3["policy_noise"], td3["noise_clip"], td3["policy_delay"]) == (0.2, 0.5, 2)
    assert ALGORITHMS["sac"].defaults["hidden"] == (256, 256)
    assert ALGORITHMS["sac"].defaults["init_alpha"] == 1.0
    ppo = ALGORITHMS["ppo"].defaults
    assert (ppo["n_steps"], ppo["clip_range"], ppo["gae_lambda"]) == (2048, 0.2, 0.95)


def test_bad_arguments_raise_value_errors(pendulum):
    envs = pendulum(1)
    obs, act = envs.single_observation_space, envs.single_action_space
    with pytest.raises(ValueError, match="unknown 'a2c'"):
        make_agent("a2c", obs, act)
    with pytest.raises(ValueError, match="bad hyper-parameters"):
        make_agent("sac", obs, act, learning_rat=1e-3)
    with pytest.raises(ValueError, match="bounds must be finite"):
        make_agent("td3", obs, spaces.Box(-np.inf, np.inf, (1,)))
    with pytest.raises(ValueError, match="Box"):
        make_agent("ppo", obs, spaces.Discrete(3))
    with pytest.raises(ValueError, match="built for 2 envs"):
        make_agent("sac", obs, act, num_envs=2).learn(envs, 10)


@pytest.mark.parametrize("name", ALGOS)
@pytest.mark.parametrize("num_envs", [1, 3])
def test_smoke_learn_on_pendulum(name, num_envs, pendulum):
    envs = pendulum(num_envs)
    agent = build(name, envs)
    steps: list[LoopStep] = []
    agent.learn(envs, 200, steps.append)
    assert agent.num_steps >= 200
    assert [s.step for s in steps] == list(range(num_envs, agent.num_steps + 1, num_envs))
    assert any(s.metrics for s in steps), "no update happened"
    assert all(s.checkpointable for s in steps)
    assert np.isfinite([v for s in steps for v in s.metrics.values()]).all()
    assert steps[-1].actions.shape == (num_envs, 1)
    assert (np.abs(np.concatenate([s.actions for s in steps])) <= 2.0).all()


@pytest.mark.parametrize("name", ALGOS)
def test_actions_cover_the_env_bounds(name, make_vec):
    """Actions are scaled to [low, high] = [-2, 2], not clipped to [-1, 1]."""
    envs = make_vec(lambda: IdentityEnv(dim=2))
    agent = build(name, envs)
    obs = np.random.default_rng(0).uniform(-1, 1, (2000, 2)).astype(np.float32)
    actions = agent.act(obs)
    assert actions.shape == (2000, 2) and actions.dtype == np.float32
    assert (np.abs(actions) <= 2.0).all()
    assert np.abs(actions).max() > 1.0
    assert agent.act(obs[0]).shape == (1, 2)


def test_callback_returning_false_stops(pendulum):
    envs = pendulum(2)
    agent = build("td3", envs)
    agent.learn(envs, 1000, lambda s: s.step < 10)
    assert agent.num_steps == 10


@pytest.mark.parametrize("name", ALGOS)
def test_state_dict_is_weights_only_safe(name, pendulum):
    envs = pendulum(2)
    agent = build(name, envs)
    agent.learn(envs, 100)
    state = roundtrip(agent.state_dict(include_buffer=True))
    other = build(name, envs, seed=5)
    other.load_state_dict(state)
    obs = np.random.default_rng(1).normal(size=(8, 3)).astype(np.float32)
    np.testing.assert_array_equal(
        other.act(obs, deterministic=True), agent.act(obs, deterministic=True)
    )
    assert other.num_steps == agent.num_steps


def test_loading_the_wrong_algorithm_raises(pendulum):
    envs = pendulum(1)
    state = build("sac", envs).state_dict()
    with pytest.raises(ValueError, match="checkpoint is for 'sac'"):
        build("td3", envs).load_state_dict(state)


@pytest.mark.parametrize("name", ALGOS)
def test_policy_export_matches_agent_and_round_trips(name, pendulum):
    envs = pendulum(1)
    agent = build(name, envs)
    agent.learn(envs, 200)
    policy = agent.policy()
    assert isinstance(policy, Policy)
    obs = np.random.default_rng(2).normal(size=(16, 3)).astype(np.float32) * 3
    expected = agent.act(obs, deterministic=True)
    np.testing.assert_allclose(policy.act(obs), expected, rtol=1e-5, atol=1e-6)
    loaded = load_policy_state(roundtrip(policy.export_state()))
    np.testing.assert_allclose(loaded.act(obs), expected, rtol=1e-5, atol=1e-6)
    assert loaded.act(obs[0]).shape == (1,)
    meta = loaded.metadata
    assert meta["algo"] == name and meta["action_low"] == [-2.0] and meta["obs_shape"] == [3]
    assert (meta["obs_norm"] is not None) == (name == "ppo")
    # The export is a copy: training on does not change it.
    agent.learn(envs, 400)
    np.testing.assert_allclose(policy.act(obs), expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_same_step_autoreset_is_supported(mode, make_vec):
    envs = make_vec(lambda: IdentityEnv(length=4), n=2, mode=mode)
    agent = build("sac", envs)
    agent.learn(envs, 40)
    # NEXT_STEP spends one vector step per episode on resets, which are not stored.
    assert len(agent.buffer) == (40 if mode is AutoresetMode.SAME_STEP else 32)


@pytest.mark.parametrize("name", ALGOS)
def test_stochastic_policy_samples_around_the_deterministic_one(name, pendulum):
    envs = pendulum(1)
    agent = build(name, envs)
    agent.learn(envs, 200)
    obs = np.tile(np.array([[0.5, -0.5, 1.0]], np.float32), (4000, 1))
    det = agent.policy().act(obs[:1])
    stochastic = load_policy_state(roundtrip(agent.policy().export_state()), deterministic=False)
    stochastic.seed(3)
    a = stochastic.act(obs)
    stochastic.seed(3)
    np.testing.assert_array_equal(stochastic.act(obs), a)
    assert a.std() > 0.05 and (np.abs(a) <= 2.0).all()
    if name in ("ddpg", "td3"):  # small additive noise: centred on the deterministic action
        assert abs(np.median(a) - det[0, 0]) < 0.05


def float_tensors(tree, path="state"):
    """(path, tensor) for every floating-point tensor in a state tree."""
    if isinstance(tree, torch.Tensor):
        return [(path, tree)] if tree.is_floating_point() else []
    if isinstance(tree, dict):
        return [x for k, v in tree.items() for x in float_tensors(v, f"{path}.{k}")]
    if isinstance(tree, list | tuple):
        return [x for i, v in enumerate(tree) for x in float_tensors(v, f"{path}[{i}]")]
    return []


@pytest.mark.parametrize("name", ["ddpg", "td3", "sac"])
def test_bf16_updates_keep_float32_heads_weights_and_checkpoints(name, pendulum):
    envs = pendulum(1)
    agent = build(name, envs, bf16=True)
    steps: list[LoopStep] = []
    agent.learn(envs, 150, steps.append)
    assert np.isfinite([v for s in steps for v in s.metrics.values()]).all()
    assert all(p.dtype == torch.float32 for p in agent.critic.parameters())
    state = agent.state_dict()
    assert all(t.dtype == torch.float32 for _, t in float_tensors(state["components"]))
    obs, act = torch.zeros(4, 3), torch.zeros(4, 1)
    with agent.precision.compute():
        q = agent.critic(obs, act)
        hidden = agent.critic.layers[0](torch.cat([obs, act], -1))
    assert q.dtype == torch.float32 and hidden.dtype == torch.bfloat16
    assert agent.critic.layers[0](torch.cat([obs, act], -1)).dtype == torch.float32
    # bf16 layers compute with their float32 weights rounded, also the target's after soft updates.
    for net in (agent.actor, agent.critic, agent.critic_target):
        layers = [m for m in net.modules() if isinstance(m, Bf16Layer) and m.working is not None]
        assert len(layers) == 2
        with agent.precision.compute():
            for layer in layers:
                _, weight, bias = layer.operands(torch.zeros(1))
                assert torch.equal(weight, layer.weight.detach().to(torch.bfloat16))
                assert torch.equal(bias, layer.bias.detach().to(torch.bfloat16))
    # A bf16-trained checkpoint loads into a float32 agent and exports a float32 policy.
    plain = build(name, envs, seed=5)
    plain.load_state_dict(roundtrip(state))
    obs = np.random.default_rng(1).normal(size=(8, 3)).astype(np.float32)
    np.testing.assert_array_equal(
        plain.act(obs, deterministic=True), agent.act(obs, deterministic=True)
    )
    assert not [m for m in agent.policy().modules() if getattr(m, "working", None) is not None]
    exported = plain.policy().export_state()
    assert all(t.dtype == torch.float32 for _, t in float_tensors(exported["layers"]))
    np.testing.assert_array_equal(agent.policy().act(obs), plain.policy().act(obs))


def test_fused_adam_is_torch_adam_bit_for_bit():
    """Same parameters, state_dict and continuation after load as Adam(fused=True)."""
    gen = torch.Generator().manual_seed(0)
    init = [torch.randn(5, 3, generator=gen), torch.randn(3, generator=gen)]
    ours = [torch.nn.Parameter(t.clone()) for t in init]
    ref = [torch.nn.Parameter(t.clone()) for t in init]
    opt, ref_opt = (
        FusedAdam(ours, lr=1e-2, eps=1e-6),
        torch.optim.Adam(ref, 1e-2, eps=1e-6, fused=True),
    )
    for step in range(6):
        grads = [torch.randn(t.shape, generator=gen) for t in init]
        for params, o in ((ours, opt), (ref, ref_opt)):
            o.zero_grad()
            for p, g in zip(params, grads, strict=True):
                p.grad = g.clone()
            o.step()
        for a, b in zip(ours, ref, strict=True):
            assert torch.equal(a, b), step
        if step == 2:
            saved = roundtrip(opt.state_dict())
            for key, a in ref_opt.state_dict()["state"].items():
                for k in a:
                    assert torch.equal(saved["state"][key][k], a[k])
            opt = FusedAdam(ours, lr=1.0)
            opt.load_state_dict(saved)


def test_ou_noise_is_correlated_resets_and_checkpoints(pendulum):
    from lab.algos import OrnsteinUhlenbeckNoise

    gen = torch.Generator().manual_seed(0)
    noise = OrnsteinUhlenbeckNoise(sigma=0.2, theta=0.15)
    xs = torch.stack([noise(torch.Size([2, 1]), gen) for _ in range(4000)])[:, :, 0]
    lag1 = np.corrcoef(xs[:-1, 0].numpy(), xs[1:, 0].numpy())[0, 1]
    assert lag1 > 0.8  # AR(1) with coefficient 1 − θ = 0.85
    assert abs(float(xs[500:].std()) - noise.std) < 0.1 * noise.std
    noise.reset(torch.tensor([True, False]))
    assert noise.x[0, 0] == 0.0 and noise.x[1, 0] != 0.0
    envs = pendulum(1)
    agent = build("ddpg", envs, noise=OrnsteinUhlenbeckNoise())
    agent.learn(envs, 100)
    state = roundtrip(agent.state_dict())
    torch.testing.assert_close(state["components"]["noise"]["x"], agent.noise.x)


@pytest.mark.parametrize("name", ["ddpg", "td3"])
def test_no_warm_up_and_no_noise_train(name, pendulum):
    """learning_starts = 0 and exploration_noise = 0 are legitimate settings (their declared
    ranges, lab.algos.hparams, start at 0): updates begin once a batch is stored."""
    envs = pendulum(1)
    obs, act = envs.single_observation_space, envs.single_action_space
    agent = make_agent(
        name, obs, act, hidden=(16,), batch_size=8, learning_starts=0, exploration_noise=0.0
    )
    steps: list[LoopStep] = []
    agent.learn(envs, 24, steps.append)
    assert [bool(s.metrics) for s in steps].index(True) == 7  # the 8th step fills a batch
    assert np.isfinite([v for s in steps for v in s.metrics.values()]).all()
