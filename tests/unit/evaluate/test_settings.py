"""`EvaluateConfig`, the one config of an evaluation: what `simgrasp evaluate`'s flags parse into (numbers
as numbers, lists as tuples), its config-file round trip, its early checks, and the results document's
config block it records (the nested form every results.json holds)."""

from __future__ import annotations

from pathlib import Path

import pytest

from simgrasp.cli import find_command
from simgrasp.cli.app import UsageError, parse_command
from simgrasp.cli.configfile import dump_config, load_config
from simgrasp.core.errors import ConfigError
from simgrasp.evaluate.config import APConfig, ClutterConfig, PhysicsEvalConfig
from simgrasp.evaluate.settings import EvaluateConfig, PlannerOptions
from simgrasp.io.meta import config_to_dict


def _parse(*argv: str):
    found = find_command(list(argv))
    assert not isinstance(found, str), found
    return parse_command(found[0], found[1], prog=f"simgrasp {found[0].name}")


def test_evaluate_flags_are_typed_and_parse_into_the_one_config():
    c = _parse("evaluate", "d1", "d2", "--planner", "analytic", "--planner", "run", "--label", "a", "--label", "b",
               "--views", "0", "2", "--max-scenes", "3", "--mode", "all", "--clutter-seeds", "4", "5",
               "--no-physics-ap", "--no-collision-filter", "--seed", "7", "--passes", "2", "--out", "e")
    assert isinstance(c.config, EvaluateConfig) and c.out == Path("e")
    assert c.config.views == (0, 2) and c.config.max_scenes == 3 and c.config.clutter_seeds == (4, 5)
    assert not c.config.physics_ap and not c.config.collision_filter and c.config.modes == (
        "analytic", "physics", "clutter")
    assert c.inputs.datasets == (Path("d1"), Path("d2")) and c.inputs.planner == ("analytic", "run")
    assert c.config.planner.seed == 7 and c.config.planner.network_options()["passes"] == 2
    assert _parse("evaluate", "d", "--planner", "oracle", "--views", "all", "--out", "e").config.views == "all"
    with pytest.raises(UsageError, match="--views"):
        _parse("evaluate", "d", "--planner", "oracle", "--views", "0,1", "--out", "e")


@pytest.mark.parametrize("config", [
    EvaluateConfig(),
    EvaluateConfig(split="novel", mode="physics", max_scenes=2, views="all", top_k=3, physics_ap=False,
                   clutter_seeds=(3,), clutter_split="similar", collision_filter=False, contact_rule="graspnetapi",
                   plots=False, planner=PlannerOptions(seed=3, passes=2, no_tolerance=True)),
])
def test_evaluate_config_round_trips_through_toml(config, tmp_path):
    path = tmp_path / "e.toml"
    path.write_text(dump_config(config))
    assert load_config(EvaluateConfig, path) == config


def test_bad_settings_are_named_early():
    for kw, flag in (({"views": ()}, "--views"), ({"views": (-1,)}, "--views"), ({"max_scenes": 0}, "--max-scenes"),
                     ({"clutter_seeds": ()}, "--clutter-seeds"), ({"top_k": 0}, "--top-k"),
                     ({"rounds": 0}, "--rounds")):
        with pytest.raises(ConfigError, match=flag):
            EvaluateConfig(**kw)


def test_the_record_is_the_results_documents_nested_config_block():
    cfg = EvaluateConfig(split="novel", mode="physics", views=(0, 1), max_scenes=4, top_k=5, physics_ap=False,
                         trial="reference", threads=1, rounds=3, clutter_seeds=(2,), collision_filter=False,
                         contact_rule="graspnetapi", plots=False)
    rec = cfg.record("/lib")
    assert list(rec) == ["modes", "split", "max_scenes", "views", "ap", "physics", "clutter", "collision_filter",
                         "plots"]
    assert rec["modes"] == ["analytic", "physics"] and rec["views"] == [0, 1] and rec["max_scenes"] == 4
    assert rec["ap"] == config_to_dict(APConfig(contact_rule="graspnetapi"))
    assert rec["physics"] == config_to_dict(PhysicsEvalConfig(top_k=5, physics_ap=False, trial="reference",
                                                              threads=1))
    # clutter removal samples the evaluated split's objects, and records the library it was given
    assert rec["clutter"] == config_to_dict(ClutterConfig(rounds=3, seeds=(2,), split="novel", library="/lib"))
    assert rec["collision_filter"]["enabled"] is False and rec["plots"] is False
    assert EvaluateConfig(views="all").record()["views"] is None  # every view: null, as always
    assert EvaluateConfig(split="all").record()["clutter"]["split"] == "seen"
    assert EvaluateConfig(split="novel", clutter_split="seen").record()["clutter"]["split"] == "seen"


def test_planner_options_carry_every_network_planner_option_an_experiment_sets():
    from simgrasp.experiment.config import planner_options

    assert PlannerOptions().network_options() == {"use_tolerance": True, "view_weight": True, "cloud_check": True}
    opts = {"topk": 5, "min_grasps": 30, "bn_stats": "running", "use_teacher": True, "passes": 2, "width_scale": 1.0,
            "voxel": 0.005, "approach_back": 0.02, "use_tolerance": False, "view_weight": True, "cloud_check": False,
            "seed": 3, "threads": 1}
    assert PlannerOptions.from_network_options(opts).network_options() == opts
    # every option [evaluate.planner] accepts (the network planner's signature) but the gripper object
    assert set(planner_options()) - {"geometry"} == set(opts) - {"seed", "threads"}
    with pytest.raises(ConfigError, match="geometry: not a network planner option"):
        PlannerOptions.from_network_options({"geometry": {}})
