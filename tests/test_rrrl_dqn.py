"""Double DQN agent and config, and what it learns over: action sets, α guard, reward, state."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tendtree.skills.config_io import from_dict
from tendtree.skills.errors import ConfigError
from tendtree.skills.rrrl.actions import (
    ACTION_SETS,
    FZ_PLUS_ONE_AXIS,
    OPERATIONAL_SPACE_6D,
    PAPER_4,
    ActionSet,
    WrenchNormaliser,
    alpha,
    get_action_set,
    register_action_set,
    reward,
)
from tendtree.skills.rrrl.dqn import DoubleDQN, DQNConfig, QNetwork, clip_grad_norm
from tendtree.skills.rrrl.replay import Batch

# ----------------------------------------------------------------------------------- config


def test_config_defaults_follow_the_paper() -> None:
    c = DQNConfig()
    assert (c.gamma, c.batch_size, c.buffer_size) == (0.5, 64, 20_000)
    assert 64 <= c.learning_starts <= 200
    assert (c.per_alpha, c.per_beta_start, c.per_beta_end, c.per_eps) == (0.6, 0.4, 1.0, 1e-6)
    assert c.updates_per_step == 1 and c.hidden_sizes == (64, 64)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("gamma", 1.5),
        ("lr", 0.0),
        ("batch_size", 0),
        ("learning_starts", 2.5),
        ("target_sync_steps", 0),
        ("epsilon_end", -0.1),
        ("max_grad_norm", float("nan")),
        ("hidden_sizes", (64,)),
        ("per_alpha", 2.0),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        DQNConfig(**{field: value})


def test_config_cross_checks_and_toml_style_input() -> None:
    with pytest.raises(ConfigError, match="learning_starts"):
        DQNConfig(learning_starts=500, buffer_size=100)
    c = from_dict(DQNConfig, {"gamma": 0.9, "hidden_sizes": [32, 16]})
    assert c.gamma == 0.9 and c.hidden_sizes == (32, 16)


def test_epsilon_schedule() -> None:
    c = DQNConfig(epsilon_start=1.0, epsilon_end=0.1, epsilon_decay_steps=100)
    assert [c.epsilon_at(s) for s in (0, 50, 100, 1000)] == pytest.approx([1.0, 0.55, 0.1, 0.1])


# ------------------------------------------------------------------------------------ agent


def test_q_network_shape() -> None:
    net = QNetwork(6, 4, (64, 64))
    shapes = [tuple(p.shape) for p in net.parameters()]
    assert shapes == [(64, 6), (64,), (64, 64), (64,), (4, 64), (4,)]
    assert net(torch.zeros(3, 6)).shape == (3, 4)


def _tiny_agent(**config: object) -> DoubleDQN:
    """2 states → 2 actions, identity hidden layers: for s >= 0, Q(s) = M s + c."""
    cfg = DQNConfig(hidden_sizes=(2, 2), lr=1e-2, learning_starts=1, **config)  # type: ignore[arg-type]
    agent = DoubleDQN(2, 2, cfg, seed=0)

    def set_net(net: QNetwork, m: list[list[float]], c: list[float]) -> None:
        with torch.no_grad():
            for layer in (net.net[0], net.net[2]):
                layer.weight.copy_(torch.eye(2))
                layer.bias.zero_()
            net.net[4].weight.copy_(torch.tensor(m))
            net.net[4].bias.copy_(torch.tensor(c))

    set_net(agent.q_network, [[1.0, 0.0], [0.0, 1.0]], [0.0, 0.0])  # Q(s) = s
    set_net(agent.target_network, [[0.0, 2.0], [3.0, 0.0]], [0.5, -0.5])
    return agent


def _batch(weights: list[float]) -> Batch:
    return Batch(
        obs=np.array([[1.0, 2.0], [3.0, 0.5], [0.2, 0.1]], dtype=np.float32),
        actions=np.array([1, 0, 1]),
        rewards=np.array([1.0, -2.0, 0.3], dtype=np.float32),
        next_obs=np.array([[2.0, 1.0], [1.0, 3.0], [4.0, 1.0]], dtype=np.float32),
        dones=np.array([0.0, 0.0, 1.0], dtype=np.float32),
        weights=np.array(weights, dtype=np.float32),
        indices=np.arange(3),
    )


def test_double_dqn_target_by_hand() -> None:
    agent = _tiny_agent()
    b = _batch([1.0, 1.0, 1.0])
    y = agent.td_target(
        torch.as_tensor(b.rewards), torch.as_tensor(b.next_obs), torch.as_tensor(b.dones)
    ).numpy()
    # 1: a* = argmax Q(2, 1) = 0; Q_target(s', 0) = 2*1 + 0.5 = 2.5; y = 1 + 0.5 * 2.5 = 2.25.
    #    (Vanilla DQN would use max Q_target(s') = 3*2 - 0.5 = 5.5 and get 3.75.)
    # 2: a* = argmax Q(1, 3) = 1; Q_target(s', 1) = 3*1 - 0.5 = 2.5; y = -2 + 1.25 = -0.75.
    # 3: terminal: y = r = 0.3.
    np.testing.assert_allclose(y, [2.25, -0.75, 0.3], rtol=1e-6)


def test_n_step_target_discounts_the_bootstrap_by_gamma_to_the_k() -> None:
    agent = _tiny_agent()
    b = _batch([1.0, 1.0, 1.0])
    y = agent.td_target(
        torch.as_tensor(b.rewards),
        torch.as_tensor(b.next_obs),
        torch.as_tensor(b.dones),
        torch.tensor([3.0, 2.0, 3.0]),
    ).numpy()
    # The same bootstraps as above (2.5, 2.5, none), discounted by 0.5^3 and 0.5^2:
    # 1 + 0.125 * 2.5 = 1.3125; -2 + 0.25 * 2.5 = -1.375; terminal: 0.3.
    np.testing.assert_allclose(y, [1.3125, -1.375, 0.3], rtol=1e-6)
    # An update on a batch with steps uses them: TD error = y - Q(s, a).
    td = agent.update(b._replace(steps=np.array([3.0, 2.0, 3.0], np.float32)))
    np.testing.assert_allclose(td, [1.3125 - 2.0, -1.375 - 3.0, 0.3 - 0.1], rtol=1e-6)


def test_plain_dqn_target_when_double_q_is_off() -> None:
    agent = _tiny_agent(double_q=False)
    b = _batch([1.0, 1.0, 1.0])
    y = agent.td_target(
        torch.as_tensor(b.rewards), torch.as_tensor(b.next_obs), torch.as_tensor(b.dones)
    ).numpy()
    # max_a Q_target(s'): s' = (2, 1): max(2 + 0.5, 6 - 0.5) = 5.5 -> 1 + 2.75 = 3.75;
    # s' = (1, 3): max(6.5, 2.5) = 6.5 -> -2 + 3.25 = 1.25; terminal 0.3.
    np.testing.assert_allclose(y, [3.75, 1.25, 0.3], rtol=1e-6)


def test_update_returns_td_errors_and_weighted_huber_loss() -> None:
    agent = _tiny_agent()
    weights = [1.0, 0.5, 0.25]
    td = agent.update(_batch(weights))
    # Q(s, a) before the step: s1[1] = 2, s2[0] = 3, s3[1] = 0.1.
    np.testing.assert_allclose(td, [2.25 - 2.0, -0.75 - 3.0, 0.3 - 0.1], rtol=1e-6)

    def huber(d: float) -> float:
        return 0.5 * d * d if abs(d) <= 1.0 else abs(d) - 0.5

    expected_loss = np.mean([w * huber(d) for w, d in zip(weights, td, strict=True)])
    assert agent.last_loss == pytest.approx(expected_loss, rel=1e-6)
    assert agent.n_updates == 1
    # The step moved Q(s1, a=1) towards its target 2.25 (it was 2.0).
    assert agent.q_values(np.array([1.0, 2.0]))[1] > 2.0


def test_importance_weights_scale_each_sample() -> None:
    zero = _tiny_agent()
    before = [p.clone() for p in zero.q_network.parameters()]
    zero.update(_batch([0.0, 0.0, 0.0]))
    assert all(torch.equal(p, q) for p, q in zip(before, zero.q_network.parameters(), strict=True))

    only_first, all_three = _tiny_agent(), _tiny_agent()
    only_first.update(_batch([1.0, 0.0, 0.0]))
    all_three.update(_batch([1.0, 1.0, 1.0]))
    # Only sample 2 takes action 0, so with weights [1, 0, 0] the bias of output 0 gets no
    # gradient at all and stays 0; with all weights 1 it moves.
    assert torch.equal(only_first.q_network.net[4].bias[0], torch.tensor(0.0))
    assert not torch.equal(all_three.q_network.net[4].bias[0], torch.tensor(0.0))


def test_forward_is_the_sequentials_bit_for_bit_with_the_same_gradients() -> None:
    torch.manual_seed(0)
    for hidden in ((64, 64), (5, 17)):
        net = QNetwork(6, 8, hidden)
        x = torch.randn(64, 6)
        y, y_seq = net(x), net.net(x)
        assert torch.equal(y, y_seq)
        grads = torch.autograd.grad(y.square().sum(), tuple(net.parameters()))
        grads_seq = torch.autograd.grad(y_seq.square().sum(), tuple(net.parameters()))
        assert all(torch.equal(g, h) for g, h in zip(grads, grads_seq, strict=True))


def test_clip_grad_norm_gives_torchs_clipped_gradients_bit_for_bit() -> None:
    rng = np.random.default_rng(4)
    for scale in (1e-3, 1.0, 30.0):  # below and above the limit
        net, ref = QNetwork(6, 8), QNetwork(6, 8)
        ref.load_state_dict(net.state_dict())
        for p, q in zip(net.parameters(), ref.parameters(), strict=True):
            g = torch.as_tensor(scale * rng.standard_normal(tuple(p.shape)), dtype=torch.float32)
            p.grad, q.grad = g.clone(), g.clone()
        net.net[4].bias.grad = ref.net[4].bias.grad = None  # a parameter without a gradient
        clip_grad_norm(tuple(net.parameters()), 10.0)
        torch.nn.utils.clip_grad_norm_(ref.parameters(), 10.0)
        for p, q in zip(net.parameters(), ref.parameters(), strict=True):
            assert (p.grad is None and q.grad is None) or torch.equal(p.grad, q.grad)


def test_updates_give_the_stock_torch_steps_weights_bit_for_bit() -> None:
    """The agent's update (foreach Adam, its own zero_grad and clipping) against the same loss
    stepped by torch's per-tensor Adam, zero_grad() and clip_grad_norm_()."""
    rng = np.random.default_rng(5)
    agent = DoubleDQN(6, 8, DQNConfig(), seed=2)
    ref = DoubleDQN(6, 8, DQNConfig(), seed=2)
    ref.optimizer = torch.optim.Adam(ref.q_network.parameters(), lr=ref.config.lr)

    def stock_step(loss: torch.Tensor) -> None:
        ref.optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(ref.q_network.parameters(), ref.config.max_grad_norm)
        ref.optimizer.step()

    for i in range(30):
        batch = Batch(
            obs=rng.standard_normal((16, 6)).astype(np.float32),
            actions=rng.integers(0, 8, 16),
            rewards=(20.0 * rng.standard_normal(16)).astype(np.float32),  # clipped at times
            next_obs=rng.standard_normal((16, 6)).astype(np.float32),
            dones=(rng.random(16) < 0.2).astype(np.float32),
            weights=rng.random(16).astype(np.float32),
            indices=np.arange(16),
        )
        td = agent.update(batch)
        target = ref.td_target(
            torch.as_tensor(batch.rewards),
            torch.as_tensor(batch.next_obs),
            torch.as_tensor(batch.dones),
        )
        q = ref.q_network(torch.as_tensor(batch.obs)).gather(
            1, torch.as_tensor(batch.actions).unsqueeze(1)
        )
        per_sample = torch.nn.functional.huber_loss(q.squeeze(1), target, reduction="none")
        stock_step((torch.as_tensor(batch.weights) * per_sample).mean())
        np.testing.assert_array_equal(td, (target - q.squeeze(1)).detach().numpy())
        if i % 10 == 9:
            agent.sync_target()
            ref.sync_target()
    for p, q in zip(agent.q_network.parameters(), ref.q_network.parameters(), strict=True):
        assert torch.equal(p, q)


def test_a_loaded_training_state_keeps_the_configs_learning_rate() -> None:
    """torch's optimiser state carries its lr: a run resumed with another --lr must use it."""
    saved = DoubleDQN(6, 4, DQNConfig(lr=1e-3), seed=0)
    resumed = DoubleDQN(6, 4, DQNConfig(lr=3e-4), seed=0)
    resumed.load_training_state(saved.training_state())
    assert [g["lr"] for g in resumed.optimizer.param_groups] == [3e-4]
    same = DoubleDQN(6, 4, DQNConfig(lr=1e-3), seed=0)
    same.load_training_state(saved.training_state())  # the same config: the same optimiser
    assert same.optimizer.state_dict() == saved.optimizer.state_dict()


def test_sync_target_copies_the_online_network() -> None:
    agent = _tiny_agent()
    x = torch.tensor([[1.0, 2.0]])
    assert not torch.equal(agent.q_network(x), agent.target_network(x))
    agent.sync_target()
    for p, q in zip(agent.q_network.parameters(), agent.target_network.parameters(), strict=True):
        assert torch.equal(p, q)
    agent.update(_batch([1.0, 1.0, 1.0]))
    assert not torch.equal(agent.q_network(x), agent.target_network(x))  # a copy, not an alias


def test_act_is_epsilon_greedy_and_seeded() -> None:
    agent = _tiny_agent()
    obs = np.array([1.0, 3.0])  # Q = (1, 3): greedy action 1
    assert agent.greedy(obs) == 1
    rng = np.random.default_rng(0)
    assert all(agent.act(obs, 0.0, rng) == 1 for _ in range(100))
    counts = np.bincount([agent.act(obs, 1.0, rng) for _ in range(4000)], minlength=2)
    assert abs(counts[0] / 4000 - 0.5) < 0.03
    r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
    first = [agent.act(obs, 0.5, r1) for _ in range(50)]
    assert first == [agent.act(obs, 0.5, r2) for _ in range(50)] and len(set(first)) == 2
    share = np.mean([agent.act(obs, 0.3, rng) == 0 for _ in range(4000)])
    assert share == pytest.approx(0.15, abs=0.025)  # ε/2: half the random draws pick action 0


def test_seeded_initialisation_leaves_torch_global_rng_alone() -> None:
    state = torch.random.get_rng_state()
    a, b, c = DoubleDQN(6, 4, seed=1), DoubleDQN(6, 4, seed=1), DoubleDQN(6, 4, seed=2)
    assert torch.equal(state, torch.random.get_rng_state())
    pa, pb, pc = (torch.cat([p.ravel() for p in x.q_network.parameters()]) for x in (a, b, c))
    assert torch.equal(pa, pb) and not torch.equal(pa, pc)
    assert torch.equal(pa, torch.cat([p.ravel() for p in a.target_network.parameters()]))


# ------------------------------------------------------------------ actions, guard, reward


def test_paper_action_set_eq_10() -> None:
    assert get_action_set("paper_4") is PAPER_4 and PAPER_4.n_actions == 4
    expected = [
        [10, 10, 10, 0, 0, 0],
        [10, -10, 10, 0, 0, 0],
        [-10, 10, 10, 0, 0, 0],
        [-10, -10, 10, 0, 0, 0],
    ]
    np.testing.assert_array_equal([PAPER_4.wrench(i) for i in range(4)], expected)
    np.testing.assert_array_equal(PAPER_4.wrench(1, amplitude=5.0), [5, -5, 5, 0, 0, 0])


def test_other_action_sets() -> None:
    w = FZ_PLUS_ONE_AXIS.wrenches
    assert w.shape == (4, 6)
    assert np.all(w[:, 2] == 1) and np.all(w[:, 3:] == 0)
    assert np.all(np.count_nonzero(w[:, :2], axis=1) == 1)  # exactly one lateral force
    o = OPERATIONAL_SPACE_6D.wrenches
    assert o.shape == (6, 6) and np.all(np.count_nonzero(o, axis=1) == 1)
    np.testing.assert_array_equal(o[:, :3].sum(axis=0), [0, 0, 0])  # ± of each axis
    np.testing.assert_array_equal(np.abs(o[:, :3]).sum(axis=0), [2, 2, 2])
    assert {"paper_4", "fz_plus_one_axis", "operational_space_6d"} <= set(ACTION_SETS)


def test_action_set_errors_and_immutability() -> None:
    with pytest.raises(ConfigError, match="paper_4"):
        get_action_set("paper_5")
    with pytest.raises(IndexError):
        PAPER_4.wrench(4)
    with pytest.raises(ConfigError, match="amplitude"):
        PAPER_4.wrench(0, amplitude=0.0)
    with pytest.raises(ValueError):
        PAPER_4.wrenches[0, 0] = 5.0
    assert PAPER_4.wrench(0)[0] == 10.0


def test_alpha_guard_eq_8() -> None:
    dfp = np.array([0.4, -0.1, 0.2])
    assert alpha(dfp + [0.0029, 0.0, 0.0], dfp, radius_D=0.003) == 1
    assert alpha(dfp + [0.0, 0.003, 0.0], dfp, radius_D=0.003) == 0  # strict: on the border π_H
    assert alpha(dfp + [0.002, 0.002, 0.002], dfp, radius_D=0.003) == 0  # 3.46 mm away
    assert alpha(dfp, dfp, 0.003) == 1
    with pytest.raises(ConfigError, match="radius_D"):
        alpha(dfp, dfp, radius_D=0.0)


def test_reward_eq_9() -> None:
    hole = np.array([0.4, -0.1, 0.2])
    assert reward(True, 10, 50, hole, hole) == pytest.approx(0.8)
    assert reward(True, 0, 50, hole + 0.01, hole) == pytest.approx(1.0)  # distance ignored
    assert reward(True, 50, 50, hole, hole) == pytest.approx(0.0)
    # Failure: minus the distance in millimetres (3-4-5 triangle).
    assert reward(False, 7, 50, hole + [0.003, 0.004, 0.0], hole) == pytest.approx(-5.0)
    assert reward(False, 7, 50, hole, hole) == 0.0
    with pytest.raises(ConfigError, match="k must"):
        reward(True, 51, 50, hole, hole)
    with pytest.raises(ConfigError, match="k_max"):
        reward(True, 1, 0, hole, hole)


def test_wrench_normaliser() -> None:
    n = WrenchNormaliser()
    out = n(np.array([20.0, -5.0, 10.0, 0.5, -7.0, 0.0]))
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [2.0, -0.5, 1.0, 0.5, -5.0, 0.0])  # -7 N·m clipped at -5
    assert n(np.full((3, 6), 1000.0)).shape == (3, 6) and n(np.full(6, 1000.0)).max() == 5.0
    custom = WrenchNormaliser.from_scales(force_n=20.0, torque_nm=0.5, clip=3.0)
    assert WrenchNormaliser.from_dict(custom.to_dict()) == custom
    np.testing.assert_allclose(custom(np.array([20.0, 0, 0, 1.0, 0, 0])), [1, 0, 0, 2, 0, 0])
    with pytest.raises(ConfigError, match="scale"):
        WrenchNormaliser(scale=(1.0, 1.0, 1.0, 1.0, 1.0, 0.0))
    with pytest.raises(ConfigError, match="keys"):
        WrenchNormaliser.from_dict({"scale": [1.0] * 6})


def test_register_custom_action_set() -> None:
    from tendtree.skills.rrrl import actions

    custom = ActionSet("test_fz_only", np.array([[0, 0, 1, 0, 0, 0], [0, 0, -1, 0, 0, 0]]))
    try:
        register_action_set(custom)
        assert get_action_set("test_fz_only") is custom and "test_fz_only" in ACTION_SETS
        register_action_set(ActionSet("test_fz_only", custom.wrenches))  # same wrenches: no-op
        with pytest.raises(ConfigError, match="already registered"):
            register_action_set(ActionSet("test_fz_only", -PAPER_4.wrenches))
        with pytest.raises(ConfigError, match="same wrench"):
            ActionSet("dup", np.array([[1, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0]]))
    finally:
        actions._REGISTRY.pop("test_fz_only", None)
