import numpy as np
import pytest

from modelac_cli.core import critic
from modelac_cli.core.factory import learner_from_state_dict, make_learner
from modelac_cli.core.learners import ActorCritic, ModelAC, RandomDP
from modelac_cli.core.toyworlds import ChainWorld, random_sparse_model

CHAIN = ChainWorld(5, slip=0.1, trap_reward=0.2)


class SparseWorld:
    """Random world from `random_sparse_model`: next state drawn by counts, fixed reward per edge."""

    def __init__(self, S, A, seed):
        s, a, s2, n, rsum, _ = random_sparse_model(S, A, np.random.default_rng(seed), max_next=3)
        self.n_states, self.n_actions = S, A
        rows = s * A + a
        self.next = [s2[rows == r] for r in range(S * A)]
        self.p = [n[rows == r] / n[rows == r].sum() for r in range(S * A)]
        self.r = [rsum[rows == r] / n[rows == r] for r in range(S * A)]

    def step(self, s, a, rng):
        row = s * self.n_actions + a
        k = rng.choice(len(self.next[row]), p=self.p[row])
        return int(self.next[row][k]), float(self.r[row][k]), 0.1


def run(learner, world, steps, rng, s=0, episode_len=20):
    """Episodes of episode_len steps from uniformly random starts; returns the last state."""
    for t in range(steps):
        if episode_len and t % episode_len == 0:
            learner.end_episode()
            s = int(rng.integers(world.n_states))
        a = learner.act(s, rng)
        s2, r, d = world.step(s, a, rng)
        learner.update(s, a, r, s2, d)
        s = s2
    return s


def assert_same_state(d1, d2):
    assert d1.keys() == d2.keys()
    for k in d1:
        if isinstance(d1[k], np.ndarray):
            np.testing.assert_array_equal(d1[k], d2[k], err_msg=k)
        elif isinstance(d1[k], float) and np.isnan(d1[k]):
            assert np.isnan(d2[k])
        else:
            assert d1[k] == d2[k], k


@pytest.mark.parametrize("method", ["modelac", "ac"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_policy_gradient_learners_find_the_best_chain_policy(method, seed):
    rng = np.random.default_rng(seed)
    learner = make_learner(method, CHAIN.n_states, 2, alpha=0.1)
    run(learner, CHAIN, 5000, rng)
    assert [learner.greedy_action(s) for s in range(5)] == CHAIN.best_actions().tolist()
    assert (learner.policy()[:, 1] > 0.5).all()


def test_rnd_dp_plans_the_best_chain_policy_from_random_data():
    rng = np.random.default_rng(0)
    learner = RandomDP(CHAIN.n_states, 2)
    run(learner, CHAIN, 1000, rng)
    assert abs(learner.model.visits()[:, 1].sum() - 500) < 60  # uniform behaviour
    assert [learner.greedy_action(s) for s in range(5)] == CHAIN.best_actions().tolist()
    np.testing.assert_array_equal(learner.policy()[:, 1], 1.0)


def test_modelac_step_order():
    learner = ModelAC(3, 2, alpha=0.5)
    learner.V[:] = [1.0, 2.0, 4.0]  # as if from a previous DP
    info = learner.update(0, 1, 3.0, 2, 0.1)
    # TD error uses V before this step's DP
    assert info["td_error"] == pytest.approx(3.0 + 0.9 * 4.0 - 1.0)
    # DP ran in the updated model under the policy before the actor update (uniform)
    np.testing.assert_allclose(learner.V, critic.solve_policy(learner.model, np.full((3, 2), 0.5), 0.9))
    # actor: e = grad log pi(1|0) at uniform = [-0.5, 0.5]; theta += alpha delta e; e *= gamma lambda
    np.testing.assert_allclose(learner.actor.theta[0], 0.5 * info["td_error"] * np.array([-0.5, 0.5]))
    np.testing.assert_allclose(learner.actor.trace[0], 0.9 * np.array([-0.5, 0.5]))


def test_ac_critic_is_td0():
    learner = ActorCritic(3, 2, beta=0.4)
    info = learner.update(0, 1, 3.0, 2, 0.1)
    assert info["td_error"] == 3.0
    np.testing.assert_allclose(learner.V, [0.4 * 3.0, 0.0, 0.0])


def _chain_run(method, seed, steps):
    rng = np.random.default_rng(seed)
    learner = make_learner(method, CHAIN.n_states, 2)
    run(learner, CHAIN, steps, rng)
    return learner


@pytest.mark.parametrize("method", ["modelac", "ac", "rnd-dp"])
def test_same_seed_gives_identical_state(method):
    assert_same_state(_chain_run(method, 5, 400).state_dict(), _chain_run(method, 5, 400).state_dict())
    assert not np.array_equal(_chain_run(method, 5, 400).state_dict()["model_n"],
                              _chain_run(method, 6, 400).state_dict()["model_n"])


def _split_run(make, world, steps, split, seed):
    """(uninterrupted state dict, state dict after a save/restore at `split`)."""
    whole = make()
    rng = np.random.default_rng(seed)
    s = run(whole, world, steps, rng, episode_len=0)
    first = make()
    rng = np.random.default_rng(seed)
    s = run(first, world, split, rng, episode_len=0)
    saved = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in first.state_dict().items()}
    resumed = learner_from_state_dict(saved)
    run(resumed, world, steps - split, rng, s=s, episode_len=0)
    return whole.state_dict(), resumed.state_dict()


@pytest.mark.parametrize("method", ["modelac", "ac", "rnd-dp"])
def test_save_restore_continues_identically_on_the_chain(method):
    a, b = _split_run(lambda: make_learner(method, 5, 2), CHAIN, 600, 250, seed=3)
    assert_same_state(a, b)


def test_save_restore_continues_identically_on_the_sparse_path():
    world = SparseWorld(150, 4, seed=0)  # > DENSE_MAX_STATES: warm-started sweeps
    assert world.n_states > critic.DENSE_MAX_STATES
    a, b = _split_run(lambda: ModelAC(150, 4, dp_tol=1e-6), world, 300, 140, seed=1)
    assert_same_state(a, b)


def test_modelac_sparse_path_tracks_the_exact_values():
    world = SparseWorld(150, 4, seed=2)
    learner = ModelAC(150, 4, dp_tol=1e-9, alpha=0.05)
    run(learner, world, 300, np.random.default_rng(0), episode_len=0)
    exact = critic.solve_policy(learner.model, learner.actor.pi, 0.9)
    # V is the value of the policy *before* the last actor update; one more DP call gives the current one
    V, _ = learner.evaluate()
    assert np.abs(V - exact).max() <= 1e-9


@pytest.mark.parametrize("method", ["modelac", "ac", "rnd-dp"])
def test_grow_keeps_indices_and_values(method):
    rng = np.random.default_rng(0)
    learner = make_learner(method, 5, 2)
    run(learner, CHAIN, 200, rng)
    before = learner.state_dict()
    learner.grow(7)
    after = learner.state_dict()
    assert after["n_states"] == 7
    for k in ("model_s", "model_a", "model_s2", "model_n", "model_rsum"):
        np.testing.assert_array_equal(before[k], after[k])
    if method != "rnd-dp":
        np.testing.assert_array_equal(after["theta"][:5], before["theta"])
        np.testing.assert_array_equal(after["V"][:5], before["V"])
        np.testing.assert_array_equal(after["trace"][:5], before["trace"])
        assert not after["theta"][5:].any() and not after["trace_active"][5:].any()
    learner.update(6, 1, 1.0, 5, 0.1)  # new states are usable at once
    assert learner.model.visits()[6, 1] == 1
    with pytest.raises(IndexError):
        learner.update(7, 0, 0.0, 0, 0.1)


@pytest.mark.parametrize("method", ["modelac", "ac", "rnd-dp"])
def test_state_dict_holds_plain_values(method):
    d = _chain_run(method, 0, 50).state_dict()
    for k, v in d.items():
        assert isinstance(v, (np.ndarray, int, float, str)), (k, type(v))
    assert d["method"] == method


def test_unknown_method():
    with pytest.raises(ValueError):
        make_learner("sarsa", 3, 2)
    with pytest.raises(ValueError):
        ModelAC.from_state_dict(_chain_run("ac", 0, 10).state_dict())


def test_training_can_start_from_a_fitted_model_and_a_plan():
    from modelac_cli.core.actor import theta_from_q

    rng = np.random.default_rng(4)
    planner = RandomDP(CHAIN.n_states, 2)
    run(planner, CHAIN, 800, rng)
    V, Q = planner.finalize()
    theta = theta_from_q(Q, tau=1.0, greedy_prob=0.8)
    learner = ModelAC(CHAIN.n_states, 2, model=planner.model, theta=theta)
    np.testing.assert_allclose(learner.policy()[:, 1], 0.8)
    np.testing.assert_allclose(learner.V, critic.solve_policy(planner.model, learner.policy(), 0.9))
    with pytest.raises(ValueError):
        ModelAC(3, 2, model=planner.model)


def test_state_dict_survives_a_file_like_round_trip():
    """Values as a file gives them back: 0-d arrays for scalars, bytes for strings."""
    learner = _chain_run("modelac", 1, 100)
    stored = {k: (v.encode() if isinstance(v, str) else np.asarray(v)) for k, v in learner.state_dict().items()}
    assert_same_state(learner_from_state_dict(stored).state_dict(), learner.state_dict())


def test_online_growth_on_the_sparse_path_keeps_the_critic_exact():
    world = SparseWorld(150, 4, seed=3)
    learner = ModelAC(140, 4, dp_tol=1e-9)
    rng = np.random.default_rng(0)
    s = 0
    for t in range(400):
        a = learner.act(s, rng)
        s2, r, d = world.step(s, a, rng)
        if s2 >= learner.n_states:  # the quantiser created states mid-run
            learner.grow(s2 + 1)
        learner.update(s, a, r, s2, d)
        s = s2
    assert learner.n_states > 140
    V, _ = learner.evaluate()
    assert np.abs(V - critic.solve_policy(learner.model, learner.actor.pi, 0.9)).max() <= 1e-9
