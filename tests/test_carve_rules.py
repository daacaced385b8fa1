"""Carve rules as plug-ins: the table, a rule written here, and ``--carve`` accepting it."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from shrink_sampler import cli
from shrink_sampler.carving.carve_rules import (
    CARVE_RULES,
    BaseRule,
    carve_rule_names,
    register_carve_rule,
)
from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions, load_knowledge
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.planning.runs import (
    LEARNING_SAMPLERS,
    SAMPLER_KINDS,
    SAMPLERS,
    TIME_BUDGET_SAMPLERS,
    TREE_SAMPLERS,
)

NAME = "test-low-elbow"


class LowElbowOnly(BaseRule):
    """The contact rule, and, once an arm link collided, no elbow above 0.5 rad; counts its calls."""

    rejects = True
    reports_seen = 0

    def __init__(self, context) -> None:
        super().__init__(context, "contact")
        self.mutation_count, self.grow_count, self.active = 0, 0, False

    def learn(self, reports) -> bool:
        LowElbowOnly.reports_seen += len(reports)
        changed = super().learn(reports)
        if not self.active and any(not r.is_base_collision and not r.is_self_collision for r in reports):
            self.active, self.mutation_count = True, self.mutation_count + 1
            return True
        return changed

    def is_carved(self, q):
        q = np.asarray(q)
        return q[:, 4] > 0.5 if self.active else np.zeros(q.shape[0], dtype=bool)

    def to_state(self):
        return {"active": self.active}

    def from_state(self, state, where):
        self.active = bool(state["active"])
        self.mutation_count += 1


@pytest.fixture
def registered():
    register_carve_rule(NAME, LowElbowOnly, replace=True)
    yield NAME
    CARVE_RULES.pop(NAME, None)


def test_the_built_in_rules_are_one_table():
    assert carve_rule_names()[:3] == ("contact", "obstacle", "arm")
    assert "arm-cells" not in carve_rule_names()


def test_a_rule_written_here_is_drawn_around_saved_and_loaded(registered, world41, scene41, tmp_path):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(carve=NAME), rng=np.random.default_rng(3))
    rng = np.random.default_rng(4)
    while not knowledge.rule.active:  # learn from real collisions until an arm link hit something
        knowledge.on_collision(scene41.collisions(rng.uniform(knowledge.low, knowledge.high)))
    draws = np.array([knowledge.draw().copy() for _ in range(2000)])
    assert (draws[:, 4] <= 0.5).all() and knowledge.tree.is_free(draws[:, :2]).all()
    assert knowledge.mission_metrics()["carve_mode"] == NAME
    elbow_share = (np.pi / 2 - 0.5) / np.pi  # of the elbow's range [-pi/2, pi/2]
    expected = 1.0 - float(knowledge.tree.free_fraction) * (1.0 - elbow_share)
    assert abs(knowledge.carved_fraction - expected) < 0.035  # estimated from 2048 proposals
    path = tmp_path / "mine.sst"
    knowledge.save_tree(path)
    again = ShrinkingSampling(world41, ShrinkingSamplingOptions(carve=NAME), rng=np.random.default_rng(5))
    again.load_tree(path)
    q = rng.uniform(knowledge.low, knowledge.high, size=(5000, 7))
    np.testing.assert_array_equal(again.is_carved(q), knowledge.is_carved(q))
    with pytest.raises(FileFormatError, match="whose state only that rule reads"):
        load_knowledge(path)
    with pytest.raises(ValueError, match="carve=test-low-elbow, this sampler has carve=arm"):
        ShrinkingSampling(world41, ShrinkingSamplingOptions(carve="arm"), rng=np.random.default_rng(6)).load_tree(path)


def test_the_cli_plans_with_a_rule_registered_from_user_code(registered):
    LowElbowOnly.reports_seen = 0
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["plan", "--seed", "41", "--goals", "1", "--iterations", "60", "--sampler", "shrink",
                         "--carve", NAME, "--json"])
    assert code == 0, err.getvalue()[-2000:]
    mission = json.loads(out.getvalue())["missions"][0]
    assert mission["carve_mode"] == NAME and LowElbowOnly.reports_seen > 0
    CARVE_RULES.pop(NAME)
    with contextlib.redirect_stderr(io.StringIO()) as refused, pytest.raises(SystemExit):
        cli.main(["plan", "--seed", "41", "--sampler", "shrink", "--carve", NAME])
    assert f"invalid choice: '{NAME}'" in refused.getvalue()


def test_registering_checks_the_name_and_the_factory(registered):
    with pytest.raises(ConfigurationError, match="registered already"):
        register_carve_rule(NAME, LowElbowOnly)
    with pytest.raises(ConfigurationError, match="plain word"):
        register_carve_rule("two words", LowElbowOnly)
    with pytest.raises(ConfigurationError, match="callable"):
        register_carve_rule("not-callable", 3)
    with pytest.raises(ConfigurationError, match="carve mode must be one of"):
        ShrinkingSamplingOptions(carve="nothing-registered")
    with pytest.raises(ConfigurationError, match="arm-cells carve rule was retired"):
        ShrinkingSamplingOptions(carve="arm-cells")


def test_the_sampler_kinds_are_one_registry_with_capabilities():
    assert SAMPLERS == tuple(SAMPLER_KINDS) == ("uniform", "shrink", "oracle", "arm-oracle", "valid-oracle")
    assert TREE_SAMPLERS == ("shrink", "oracle")
    assert TIME_BUDGET_SAMPLERS == ("uniform", "shrink")
    assert LEARNING_SAMPLERS == ("shrink",)
    assert all(kind.name == name and kind.summary for name, kind in SAMPLER_KINDS.items())
