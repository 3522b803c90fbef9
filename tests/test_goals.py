"""Tests of sra.goals: a plain-Python reference of the spec fed the same draws, tree invariants, focus on a
learnable region, vmapping over learners, R-IAC's multi-resolution storage, the maturational clock, validation."""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sra import goals as G

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

LOWER, UPPER = np.zeros(2), np.ones(2)  # dyadic box and 7 candidates (j/8): split values are exact in float32
BATCH = 16
ROUNDS = 30
PARAMS = G.SaggParams()


# ------------------------------------------------------------------------------------------------ reference


class RefNode:
    def __init__(self, lo, hi, parent, depth):
        self.lo, self.hi, self.parent, self.depth = lo, hi, parent, depth
        self.children = None  # (left, right) ids
        self.split = None  # (dim, value)
        self.entries = []  # [(goal, competence, time)], oldest first


def ref_interest(comps, zeta):
    w = 2 * (min(len(comps), zeta) // 2)
    if w == 0:
        return 0.0
    recent = comps[len(comps) - w :]
    return abs(sum(recent[: w // 2]) - sum(recent[w // 2 :])) / w


def ref_candidates(cfg, node, lower, upper):
    """[(dim, value, score, ok)] for every candidate split of `node`, in the documented order."""
    k, out = cfg.n_candidates, []
    for d in range(cfg.dim):
        for j in range(1, k + 1):
            v = node.lo[d] + (node.hi[d] - node.lo[d]) * j / (k + 1)
            left = [c for g, c, _ in node.entries if g[d] < v]
            right = [c for g, c, _ in node.entries if g[d] >= v]
            score = len(left) * len(right) * abs(ref_interest(left, cfg.zeta) - ref_interest(right, cfg.zeta))
            side = cfg.min_side_frac * (upper[d] - lower[d])
            ok = min(len(left), len(right)) >= cfg.min_points and v - node.lo[d] >= side and node.hi[d] - v >= side
            out.append((d, v, score, ok))
    return out


class RefTree:
    """SAGG-RIAC / R-IAC as the spec words it: a list of nodes, each with a Python list of entries."""

    def __init__(self, cfg, lower, upper):
        self.cfg, self.lower, self.upper = cfg, np.asarray(lower, float), np.asarray(upper, float)
        self.nodes = [RefNode(self.lower.copy(), self.upper.copy(), -1, 0)]
        self.clock = self.n_splits = self.failed_splits = self.capacity_hits = self.points_dropped = 0

    def leaves(self):
        return [i for i, n in enumerate(self.nodes) if n.children is None]

    def contains(self, node, x):
        return bool(np.all((x >= node.lo) & ((x < node.hi) | (node.hi >= self.upper))))

    def insert(self, goal, comp):
        cfg = self.cfg
        x = np.clip(goal, self.lower, self.upper)
        path = [i for i, n in enumerate(self.nodes) if self.contains(n, x)]
        (leaf,) = [i for i in path if self.nodes[i].children is None]
        for i in path if cfg.mode == "riac" else [leaf]:
            node = self.nodes[i]
            node.entries.append((x, comp, self.clock))
            if len(node.entries) > cfg.capacity:
                node.entries.pop(0)
                self.points_dropped += node.children is None
        self.clock += 1
        node = self.nodes[leaf]
        if len(node.entries) > cfg.g_max:
            if len(self.leaves()) >= cfg.max_leaves:
                self.capacity_hits += 1
            else:
                self.split_or_drop(leaf)

    def split_or_drop(self, i):
        node = self.nodes[i]
        best = None
        for d, v, score, ok in ref_candidates(self.cfg, node, self.lower, self.upper):
            if ok and score > 0 and (best is None or score > best[2]):
                best = (d, v, score)
        if best is None:
            q = len(node.entries) // 4
            node.entries = node.entries[q:]
            self.failed_splits += 1
            self.points_dropped += q
            return
        d, v, _ = best
        left_hi, right_lo = node.hi.copy(), node.lo.copy()
        left_hi[d] = right_lo[d] = v
        left = RefNode(node.lo.copy(), left_hi, i, node.depth + 1)
        right = RefNode(right_lo, node.hi.copy(), i, node.depth + 1)
        left.entries = [e for e in node.entries if e[0][d] < v]
        right.entries = [e for e in node.entries if e[0][d] >= v]
        node.children, node.split = (len(self.nodes), len(self.nodes) + 1), (d, v)
        self.nodes += [left, right]
        if self.cfg.mode == "sagg":
            node.entries = []
        self.n_splits += 1

    def selectable(self):
        return list(range(len(self.nodes))) if self.cfg.mode == "riac" else self.leaves()

    def interests(self):
        return [ref_interest([c for _, c, _ in n.entries], self.cfg.zeta) for n in self.nodes]

    def probabilities(self):
        p = np.zeros(self.cfg.n_nodes)
        sel, interest = self.selectable(), self.interests()
        lowest = min(interest[i] for i in sel)
        for i in sel:
            p[i] = interest[i] - lowest
        if p.sum() == 0:
            p[sel] = 1.0
        return p / p.sum()

    def sample_from(self, draws, params):
        p = self.probabilities()
        cdf, last = np.cumsum(p), max(np.nonzero(p)[0])
        total = params.p_mode1 + params.p_mode2 + params.p_mode3
        first, second = params.p_mode1 / total, (params.p_mode1 + params.p_mode2) / total
        goals, modes, nodes = [], [], []
        for u_mode, u_node, u_box, normal in zip(draws.mode, draws.node, draws.box, draws.normal):
            mode = 1 if u_mode < first else 2 if u_mode < second else 3
            i = 0 if mode == 2 else min(int(np.searchsorted(cdf, u_node, side="right")), last)
            node = self.nodes[i]
            goal = node.lo + u_box * (node.hi - node.lo)
            if mode == 3 and node.entries:
                centre = min(node.entries, key=lambda e: e[1])[0]  # min keeps the oldest among ties
                goal = np.clip(centre + params.sigma_frac * (self.upper - self.lower) * normal, node.lo, node.hi)
            goals.append(goal), modes.append(mode), nodes.append(i)
        return np.array(goals), np.array(modes), np.array(nodes)


# ------------------------------------------------------------------------------------------------ fixtures


def toy_competence(goals, round_, rng):
    """Competence that improves with time near (0.25, 0.25), clipped to −1 (ties) far from it, and exactly −1 in
    the unreachable half x ≥ 0.5 (whose leaves have nothing to split on)."""
    reach = -2.0 * np.linalg.norm(goals - 0.25, axis=1) + 0.03 * round_ + 0.05 * rng.normal(size=len(goals))
    return np.where(goals[:, 0] < 0.5, np.clip(reach, -1, 0), -1.0).astype(np.float32)


@jax.jit
def inspect(state):
    return G.interest(state), G.selection_probabilities(state), G.chronological(state), G.stats(state)


UPDATE, SAMPLE_FROM, DRAW = jax.jit(G.update), jax.jit(G.sample_from), jax.jit(G.draw, static_argnums=(1, 2))


def run_closed_loop(cfg):
    """Sample, score, update for ROUNDS rounds; record every input and state on the host."""
    rng = np.random.default_rng(0)
    state = G.init(cfg, LOWER, UPPER)
    log = {"states": [jax.device_get(state)], "draws": [], "choices": [], "comps": []}
    for r, key in enumerate(jax.random.split(jax.random.PRNGKey(1), ROUNDS)):
        draws = DRAW(key, BATCH, cfg.dim)
        choice = SAMPLE_FROM(draws, state, PARAMS)
        comps = toy_competence(np.asarray(choice.goals), r, rng)
        state = UPDATE(state, choice.goals, comps)
        for name, x in (("draws", draws), ("choices", choice), ("comps", comps), ("states", state)):
            log[name].append(jax.device_get(x))
    return log


REF_CFG = dict(dim=2, max_leaves=16, g_max=20, zeta=10, n_candidates=7)


@pytest.fixture(scope="module")
def sagg_log():
    return run_closed_loop(G.SaggConfig(**REF_CFG, mode="sagg"))


@pytest.fixture(scope="module")
def riac_log():
    return run_closed_loop(G.SaggConfig(**REF_CFG, mode="riac"))


def final(log):
    return log["states"][-1]


def leaf_boxes(state):
    n = int(state.n_nodes)
    return np.asarray(state.bounds[:n])[np.asarray(state.is_leaf[:n])]


def inside(boxes, x, upper):
    """[B, P] box b holds point p, half-open except on Y's upper faces."""
    lo, hi = boxes[:, None, 0], boxes[:, None, 1]
    return np.all((x[None] >= lo) & ((x[None] < hi) | (hi >= upper)), axis=-1)


# ------------------------------------------------------------------------------------------------ reference tests


def assert_same_tree(state, ref):
    n = int(state.n_nodes)
    assert n == len(ref.nodes)
    interest, probs, buf, stats = jax.device_get(inspect(state))
    for i, node in enumerate(ref.nodes):
        np.testing.assert_array_equal(state.bounds[i], np.stack([node.lo, node.hi]))
        assert int(state.parent[i]) == node.parent and int(state.depth[i]) == node.depth
        assert bool(state.is_leaf[i]) == (node.children is None)
        if node.children is not None:
            assert tuple(state.children[i]) == node.children
            assert (int(state.split_dim[i]), float(state.split_value[i])) == node.split
        k = len(node.entries)
        assert buf.valid[i].sum() == k
        np.testing.assert_array_equal(buf.goals[i, :k], np.array([e[0] for e in node.entries]).reshape(k, len(node.lo)))
        np.testing.assert_array_equal(buf.comp[i, :k], [e[1] for e in node.entries])
        np.testing.assert_array_equal(buf.time[i, :k], [e[2] for e in node.entries])
    np.testing.assert_allclose(interest[:n], ref.interests(), atol=1e-6)
    np.testing.assert_allclose(probs, ref.probabilities(), atol=1e-5)
    for name in ("n_splits", "failed_splits", "capacity_hits", "points_dropped"):
        assert int(stats[name]) == getattr(ref, name), name
    assert int(stats["points_inserted"]) == ref.clock


@pytest.mark.parametrize("mode", ["sagg", "riac"])
def test_matches_reference_step_by_step(mode, request):
    log = request.getfixturevalue(f"{mode}_log")
    cfg = log["states"][0].config
    ref = RefTree(cfg, LOWER, UPPER)
    for r in range(ROUNDS):
        goals, modes, nodes = ref.sample_from(log["draws"][r], PARAMS)
        choice = log["choices"][r]
        np.testing.assert_array_equal(choice.mode, modes)
        np.testing.assert_array_equal(choice.node, nodes)
        np.testing.assert_allclose(choice.goals, goals, atol=1e-6)
        for g, c in zip(np.asarray(choice.goals, float), log["comps"][r]):
            ref.insert(g, float(c))
        assert_same_tree(log["states"][r + 1], ref)
    # The run must have exercised every branch: splits, failed splits, a full tree, and all three modes.
    assert ref.n_splits == cfg.max_leaves - 1 and ref.failed_splits > 0 and ref.capacity_hits > 0
    assert set(np.concatenate([c.mode for c in log["choices"]])) == {1, 2, 3}


def test_softmax_selection_is_explautos_rule(sagg_log):
    """explauto's `tree` interest model: P ∝ exp(w / (T · max w)), w = interest × volume, over leaves."""
    state = final(sagg_log)
    soft = state.replace(config=dataclasses.replace(state.config, selection="softmax", temperature=0.2))
    p = np.asarray(G.selection_probabilities(soft))
    n = int(state.n_nodes)
    leaf = np.asarray(state.is_leaf[:n])
    vol = np.prod(np.asarray(state.bounds[:n, 1] - state.bounds[:n, 0]), axis=-1) / np.prod(UPPER - LOWER)
    w = np.asarray(G.interest(state))[:n] * vol
    ref = np.where(leaf, np.exp(w / (0.2 * w[leaf].max())), 0.0)
    np.testing.assert_allclose(p[:n], ref / ref.sum(), rtol=1e-4, atol=1e-7)
    assert np.all(p[n:] == 0) and w[leaf].max() > 0
    flat = soft.replace(comp=jnp.zeros_like(soft.comp))  # no progress anywhere: uniform over the leaves
    np.testing.assert_allclose(np.asarray(G.selection_probabilities(flat))[:n], leaf / leaf.sum(), atol=1e-7)


def test_chosen_split_maximises_criterion(sagg_log):
    """The root's split is the best valid candidate over the g_max + 1 entries it held."""
    cfg, state = final(sagg_log).config, final(sagg_log)
    goals = np.concatenate([c.goals for c in sagg_log["choices"]])[: cfg.capacity]
    comps = np.concatenate(sagg_log["comps"])[: cfg.capacity]
    root = RefNode(LOWER, UPPER, -1, 0)
    root.entries = [(g, float(c), t) for t, (g, c) in enumerate(zip(goals, comps))]
    candidates = ref_candidates(cfg, root, LOWER, UPPER)
    best = max(score for _, _, score, ok in candidates if ok)
    chosen = [(d, v) for d, v, score, ok in candidates if ok and score == best]
    assert (int(state.split_dim[0]), float(state.split_value[0])) == chosen[0]
    assert best > 0 and sum(ok for *_, ok in candidates) > 1


# ------------------------------------------------------------------------------------------------ tree invariants


def test_leaves_partition_the_box(sagg_log, riac_log):
    rng = np.random.default_rng(2)
    for state in (final(sagg_log), final(riac_log)):
        boxes = leaf_boxes(state)
        assert len(boxes) == state.config.max_leaves
        np.testing.assert_allclose(np.prod(boxes[:, 1] - boxes[:, 0], axis=1).sum(), np.prod(UPPER - LOWER))
        # Random points, and points on every face of every leaf (corners of Y included).
        faces = np.array([[x, y] for x in np.unique(boxes[:, :, 0]) for y in np.unique(boxes[:, :, 1])])
        points = np.concatenate([rng.uniform(LOWER, UPPER, (2000, 2)), faces])
        np.testing.assert_array_equal(inside(boxes, points, UPPER).sum(axis=0), 1)


def test_each_entry_in_exactly_one_leaf_in_time_order(sagg_log):
    state = final(sagg_log)
    _, _, buf, stats = jax.device_get(inspect(state))
    n = int(state.n_nodes)
    assert not buf.valid[:n][~np.asarray(state.is_leaf[:n])].any()  # SAGG: interior nodes hand their entries down
    times = []
    for i in np.nonzero(state.is_leaf)[0]:
        k = int(state.count[i])
        assert inside(state.bounds[i : i + 1], buf.goals[i, :k], UPPER).all()
        assert np.all(np.diff(buf.time[i, :k]) > 0)
        times += list(buf.time[i, :k])
    assert len(set(times)) == len(times)
    assert len(times) + int(stats["points_dropped"]) == int(stats["points_inserted"]) == ROUNDS * BATCH


def test_no_valid_split_drops_the_oldest_quarter(sagg_log):
    """Constant competence: no candidate scores > 0, so each time the root exceeds g_max = 20 entries (after
    entries 21, 26 and 31) it drops its oldest 21 // 4 = 5."""
    state = G.init(final(sagg_log).config, LOWER, UPPER)
    goals = np.random.default_rng(4).uniform(LOWER, UPPER, (2, BATCH, 2))
    for batch in goals:
        state = UPDATE(state, batch, -np.ones(BATCH))
    stats = G.stats(state)
    assert (int(stats["n_leaves"]), int(stats["failed_splits"]), int(stats["points_dropped"])) == (1, 3, 15)
    buf = jax.device_get(G.chronological(state))
    np.testing.assert_array_equal(buf.time[0][buf.valid[0]], np.arange(15, 32))
    np.testing.assert_array_equal(buf.goals[0][buf.valid[0]], goals.reshape(-1, 2)[15:].astype(np.float32))


def test_capacity_stops_splitting_and_is_counted(sagg_log):
    full_from = next(r for r, s in enumerate(sagg_log["states"]) if s.is_leaf.sum() == s.config.max_leaves)
    assert full_from < ROUNDS - 5  # several rounds ran with a full tree
    later = sagg_log["states"][full_from:]
    assert all(int(s.n_splits) == s.config.max_leaves - 1 for s in later)
    assert all(np.array_equal(s.bounds, later[0].bounds) for s in later)
    assert int(later[-1].capacity_hits) > int(later[0].capacity_hits)
    assert bool(G.stats(later[-1])["capacity_reached"])


def test_goals_inside_box_and_regions(sagg_log):
    for state, choice in zip(sagg_log["states"], sagg_log["choices"]):
        g = np.asarray(choice.goals)
        assert np.all((g >= LOWER) & (g <= UPPER))
        box = np.asarray(state.bounds)[choice.node]
        assert np.all((g >= box[:, 0]) & (g <= box[:, 1]))  # inside the region it was drawn in (closed)


def test_riac_sample_goes_to_every_node_on_its_path(sagg_log, riac_log):
    """The last batch's entries: R-IAC stores each in every node whose box holds it (unless since evicted as
    that node's oldest), SAGG only in its leaf."""
    for log in (riac_log, sagg_log):
        state = final(log)
        _, _, buf, _ = jax.device_get(inspect(state))
        n = int(state.n_nodes)
        goals, t0 = np.asarray(log["choices"][-1].goals), int(log["states"][-2].clock)
        on_path = inside(np.asarray(state.bounds[:n]), goals, UPPER)  # [nodes, batch]
        if state.config.mode == "sagg":
            on_path &= np.asarray(state.is_leaf[:n])[:, None]
        for i in range(n):
            held = set(buf.time[i][buf.valid[i]])
            oldest = min(held, default=np.inf)
            for j in range(BATCH):
                assert (t0 + j in held) == (on_path[i, j] and t0 + j >= oldest), (i, j)
        assert on_path.sum() > BATCH if state.config.mode == "riac" else on_path.sum() == BATCH


def test_riac_parents_stay_selectable(sagg_log, riac_log):
    def interior_mass(log):
        return [jax.device_get(inspect(s))[1][~np.asarray(s.is_leaf)].sum() for s in log["states"]]

    assert max(interior_mass(riac_log)) > 0.05
    assert max(interior_mass(sagg_log)) == 0.0


def test_mode_probabilities_are_traced(sagg_log):
    """One compiled sample serves a sweep over mode probabilities (the in_axes spec is a SaggParams of ints)."""
    state, draws = final(sagg_log), sagg_log["draws"][0]
    eye = jnp.eye(3)
    params = G.SaggParams(p_mode1=eye[0], p_mode2=eye[1], p_mode3=eye[2], sigma_frac=0.1)
    sweep = jax.jit(jax.vmap(G.sample_from, (None, None, G.SaggParams(0, 0, 0, None))))
    np.testing.assert_array_equal(sweep(draws, state, params).mode, np.array([[1], [2], [3]]) * np.ones((1, BATCH)))


# ------------------------------------------------------------------------------------------------ learners


TOY_CFG = G.SaggConfig(dim=2, max_leaves=16, g_max=30, zeta=20, n_candidates=7)
TOY_ROUNDS, TOY_BATCH, TOY_TAU = 60, 32, 1000.0
TOY_NOISE = jnp.array([0.0, 0.1])  # competence outside the learnable quadrant: −1 (unreachable) or −1 + U(0, 0.1)


def toy_run(key, noise):
    """A learner whose skill grows only in the quadrant [0, 0.5)²; elsewhere competence is −1 + noise·U(0, 1),
    constant (noise = 0) or unlearnable noise. Returns the final tree and, per round, the fraction of goals in
    the learnable quadrant."""
    state = G.init(TOY_CFG, LOWER, UPPER)

    def round_(carry, k):
        state, attempts = carry
        k_goal, k_skill, k_other = jax.random.split(k, 3)
        goals = G.sample(k_goal, state, TOY_BATCH, PARAMS)
        learnable = jnp.all(goals < 0.5, axis=1)
        skill = -jnp.exp(-attempts / TOY_TAU) + 0.05 * jax.random.normal(k_skill, (TOY_BATCH,))
        other = -1.0 + noise * jax.random.uniform(k_other, (TOY_BATCH,))
        state = G.update(state, goals, jnp.where(learnable, jnp.clip(skill, -1, 0), other))
        return (state, attempts + learnable.sum()), learnable.mean()

    (state, _), frac = jax.lax.scan(round_, (state, 0.0), jax.random.split(key, TOY_ROUNDS))
    return state, frac


@pytest.fixture(scope="module")
def learners():
    """8 learners × both toys in one program: states and fractions with leading axes [2, 8]."""
    keys = jax.random.split(jax.random.PRNGKey(3), 8)
    return keys, jax.device_get(jax.jit(jax.vmap(jax.vmap(toy_run, (0, None)), (None, 0)))(keys, TOY_NOISE))


def test_focus_on_learnable_quadrant(learners):
    """Uniform goals would put 0.25 of them in the learnable quadrant. Measured over rounds 30-59, mean of the 8
    learners: 0.71 with an unreachable (constant) rest, 0.42 with an unlearnable noisy rest (0.41-0.47 over six
    sets of 8 seeds), whose noise raises the interest of the regions it fills."""
    _, (_, frac) = learners
    late = frac[:, :, TOY_ROUNDS // 2 :].mean(axis=(1, 2))
    assert late[0] > 0.55 and late[1] > 0.35, late


def test_vmap_gives_each_learner_its_own_tree(learners):
    keys, (states, frac) = learners
    assert states.bounds.shape == (2, 8, TOY_CFG.n_nodes, 2, 2)
    assert len({np.asarray(states.bounds[1, i]).tobytes() for i in range(8)}) == 8
    alone, alone_frac = jax.device_get(jax.jit(toy_run)(keys[0], TOY_NOISE[1]))
    np.testing.assert_array_equal(alone_frac, frac[1, 0])
    for a, b in zip(jax.tree.leaves(alone), jax.tree.leaves(jax.tree.map(lambda x: x[1, 0], states))):
        np.testing.assert_allclose(a, b, atol=1e-6)


# ------------------------------------------------------------------------------------------------ helpers, baselines


def test_competence():
    goal, start = np.array([1.0, 0.0]), np.zeros(2)
    outcomes = np.array([[1.0, 0.0], [0.5, 0.0], [0.0, 0.0], [3.0, 0.0]])
    np.testing.assert_allclose(G.competence(goal, outcomes, start), [0.0, -0.5, -1.0, -1.0])
    np.testing.assert_allclose(G.competence(goal, outcomes, start, "squared"), [0.0, -0.25, -1.0, -4.0])


def test_uniform_baseline():
    state = G.uniform_init([-1.0, 0.0, 2.0], [1.0, 1.0, 4.0])
    goals = np.asarray(G.uniform_sample(jax.random.PRNGKey(0), state, 4000))
    assert np.all((goals >= state.lower) & (goals <= state.upper))
    np.testing.assert_allclose(goals.mean(0), [0.0, 0.5, 3.0], atol=0.05)
    assert G.uniform_update(state, goals, np.zeros(4000)) is state


def test_fixed_targets_baseline():
    theta = np.deg2rad([0, 90, 180, 270])
    targets = np.stack([8 * np.sin(theta), 8 * np.cos(theta), -8 * np.ones(4)], axis=1)  # the paper's four
    state = G.targets_init(targets, [0.7, 0.1, 0.1, 0.1])
    goals = np.asarray(G.targets_sample(jax.random.PRNGKey(0), state, 4000))
    which = np.argmin(np.linalg.norm(goals[:, None] - targets, axis=-1), axis=1)
    np.testing.assert_allclose(goals, targets[which], atol=1e-5)
    np.testing.assert_allclose(np.bincount(which, minlength=4) / 4000, [0.7, 0.1, 0.1, 0.1], atol=0.03)
    np.testing.assert_allclose(G.targets_init(targets).probs, 0.25)


# ------------------------------------------------------------------------------------------------ maturation


MAT = G.MaturationParams(rates=jnp.array([3.0, 2.0, 1.0]), r_min=0.05, psi0=0.1, lam=1.5, maxinc=0.05)


def test_maturation_grows_only_with_progress_and_caps_at_one():
    update = jax.jit(G.maturation_update)
    state = G.maturation_init(MAT, window=10)
    assert float(state.psi) == pytest.approx(0.1)
    rising = np.linspace(-1.0, -0.9, 10)
    cp = (rising[5:].sum() - rising[:5].sum()) / 10  # 0.0278: λ·CP = 0.0417 stays under maxinc
    state = update(state, rising, MAT)
    assert float(state.progress) == pytest.approx(cp, abs=1e-6)
    assert float(state.psi) == pytest.approx(0.1 + 1.5 * cp, abs=1e-6)
    psi = float(state.psi)
    for flat_or_falling in (np.full(10, -0.5), rising[::-1], np.full(10, -0.9)):
        state = update(state, flat_or_falling, MAT)
        assert float(state.psi) == pytest.approx(psi, abs=1e-7), float(state.progress)
    for _ in range(40):  # steep progress: each step limited by maxinc, then capped at 1
        before = float(state.psi)
        state = update(state, np.linspace(-1.0, 0.0, 10), MAT)
        assert float(state.psi) - before <= 0.05 + 1e-6
    assert float(state.psi) == 1.0


def test_joint_ranges_open_proximal_first():
    psi = np.linspace(0, 1, 101)
    r = np.asarray(G.joint_ranges(psi, MAT.rates, MAT.r_min))  # [101, 3]
    assert r.shape == (101, 3)
    assert np.all(np.diff(r, axis=0) >= 0)  # monotone in ψ
    assert np.all(r[:, :-1] >= r[:, 1:])  # the proximal joint is never behind
    full_at = [psi[np.argmax(r[:, j] >= 1.0)] for j in range(3)]
    assert full_at[0] < full_at[1] < full_at[2] == 1.0
    assert r.min() == pytest.approx(0.05) and r[-1].tolist() == [1.0, 1.0, 1.0]
    np.testing.assert_allclose(G.sensor_noise(np.array([0.0, 0.5, 1.0]), 0.01, 0.11), [0.11, 0.06, 0.01])


# ------------------------------------------------------------------------------------------------ validation


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: G.SaggConfig(dim=2, g_max=1, zeta=2), "g_max=1"),
        (lambda: G.SaggConfig(dim=2, zeta=21), "zeta=21"),
        (lambda: G.SaggConfig(dim=2, g_max=20, zeta=30), "zeta=30"),
        (lambda: G.SaggConfig(dim=2, mode="iac"), "mode='iac'"),
        (lambda: G.SaggConfig(dim=2, competence="l1"), "competence='l1'"),
        (lambda: G.SaggConfig(dim=2, selection="greedy"), "selection='greedy'"),
        (lambda: G.SaggConfig(dim=2, temperature=0.0), "temperature=0.0"),
        (lambda: G.SaggConfig(dim=0), "dim=0"),
        (lambda: G.SaggParams(p_mode1=0.5), "sum to 1"),
        (lambda: G.SaggParams(p_mode1=np.array([0.7, 0.6])), "sum to 1"),
        (lambda: G.SaggParams(sigma_frac=0.0), "sigma_frac"),
        (lambda: G.init(G.SaggConfig(dim=2), [0.0, 1.0], [1.0, 1.0]), "lower < upper"),
        (lambda: G.init(G.SaggConfig(dim=3), [0.0, 0.0], [1.0, 1.0]), "shape (3,)"),
        (lambda: G.targets_init(np.zeros((4, 3)), [0.5, 0.5, 0.5, 0.5]), "sum to 1"),
        (lambda: G.competence(np.zeros(2), np.zeros(2), np.ones(2), "l1"), "kind='l1'"),
        (lambda: G.MaturationParams(rates=np.array([1.0, 2.0])), "strictly decreasing"),
        (lambda: G.MaturationParams(rates=np.array([2.0, 1.0]), psi0=1.5), "psi0"),
        (lambda: G.maturation_init(MAT, window=5), "window=5"),
    ],
)
def test_bad_parameters_raise(make, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        make()


def test_traced_parameters_are_not_checked():
    assert float(jax.jit(lambda p: p.p_mode1 + p.p_mode2)(G.SaggParams())) == pytest.approx(0.9)


def test_reachable_sampler_draws_only_reachable_goals_uniformly():
    """The oracle: every draw reachable, and uniform over the reachable part (the ball's share of the box's
    reachable draws in each octant-like half matches its volume share)."""
    lo, hi = np.array([-2.0, -2.0, -2.0]), np.array([2.0, 2.0, 1.0])
    reach = lambda g: jnp.linalg.norm(g, axis=-1) <= 1.5  # noqa: E731
    s = G.make_sampler("reachable", lo, hi, reachable=reach)
    goals = np.asarray(jax.jit(lambda k: s.sample(k, s.init(), 20000))(jax.random.PRNGKey(1)))
    assert goals.shape == (20000, 3)
    assert np.all(np.linalg.norm(goals, axis=1) <= 1.5 + 1e-6)
    assert np.all((goals >= lo) & (goals <= hi))
    # Uniform in the ball: the radius's CDF is (r / R)^3 (the box cuts only z > 1, a small cap).
    inner = np.linalg.norm(goals, axis=1) <= 0.75
    ball, cap = 4 / 3 * np.pi * 1.5 ** 3, np.pi * 0.5 ** 2 * (3 * 1.5 - 0.5) / 3  # the cap above z = 1 is cut off
    assert abs(inner.mean() - 0.125 * ball / (ball - cap)) < 0.01
    # x is symmetric, z is not (the cap above z = 1 is cut off).
    assert abs(goals[:, 0].mean()) < 0.02 and goals[:, 2].mean() < -0.02
    with pytest.raises(ValueError, match="reachable set"):
        G.make_sampler("reachable", lo, hi)
