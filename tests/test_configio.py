"""Tests for the generic TOML/override dataclass loader."""

from __future__ import annotations  # schema modules may use it; get_type_hints must cope

import dataclasses
import pickle
from dataclasses import dataclass, field
from typing import Literal

import pytest

from mjx_walk.configio import (
    ConfigError,
    apply_overrides,
    field_names,
    from_dict,
    get_path,
    load_config,
    parse_value,
    replace_path,
    to_dict,
)


@dataclass(frozen=True)
class Controller:
    k1: float = 1.0
    steps: int = 10
    enabled: bool = True
    mode: Literal["pd", "lqr"] = "pd"
    weights: tuple[float, ...] = (1.0, 2.0)
    schedule: tuple[tuple[float, ...], ...] = ((0.0, 1.0), (1.0, 0.5))
    limit: float | None = None

    def validate(self):
        if self.k1 < 0:
            raise ValueError("k1 must be >= 0")


@dataclass(frozen=True)
class Config:
    name: str = "walk"
    duration: float = 5.0
    seeds: tuple[int, ...] = (0,)
    controller: Controller = field(default_factory=Controller)

    def validate(self):
        if self.duration <= 0:
            raise ValueError("duration must be positive")


def write(path, text):
    path.write_text(text)
    return path


def test_defaults():
    assert load_config(Config) == Config()
    assert from_dict(Config, {}) == Config()


def test_toml_load(tmp_path):
    p = write(
        tmp_path / "a.toml",
        """
name = "run1"
duration = 3          # int accepted for float
seeds = [1, 2, 3]
[controller]
k1 = 2.5
mode = "lqr"
schedule = [[0, 1.0], [2.0, 0.25]]
limit = 4.0
""",
    )
    cfg = load_config(Config, p)
    assert cfg.name == "run1"
    assert cfg.duration == 3.0 and isinstance(cfg.duration, float)
    assert cfg.seeds == (1, 2, 3)
    assert cfg.controller.k1 == 2.5 and cfg.controller.mode == "lqr"
    assert cfg.controller.schedule == ((0.0, 1.0), (2.0, 0.25))
    assert isinstance(cfg.controller.schedule[0][0], float)
    assert cfg.controller.limit == 4.0
    assert cfg.controller.steps == 10  # untouched default


def test_base_dir_resolves_relative_path(tmp_path):
    write(tmp_path / "a.toml", "name = 'x'\n")
    assert load_config(Config, "a.toml", base_dir=tmp_path).name == "x"


def test_extends_chain_precedence(tmp_path):
    write(tmp_path / "base.toml", "name = 'base'\nduration = 1.0\n[controller]\nk1 = 1.5\nsteps = 3\n")
    (tmp_path / "sub").mkdir()
    write(tmp_path / "sub" / "mid.toml", "extends = '../base.toml'\nduration = 2.0\n[controller]\nsteps = 4\n")
    top = write(tmp_path / "sub" / "top.toml", "extends = 'mid.toml'\n[controller]\nmode = 'lqr'\n")
    cfg = load_config(Config, top, overrides=["controller.steps=9"])
    assert cfg.name == "base"  # only in the root of the chain
    assert cfg.duration == 2.0  # mid overrides base
    assert cfg.controller.k1 == 1.5  # nested table deep-merged, not replaced
    assert cfg.controller.mode == "lqr"  # from top
    assert cfg.controller.steps == 9  # --set beats every file


def test_extends_cycle(tmp_path):
    write(tmp_path / "a.toml", "extends = 'b.toml'\n")
    write(tmp_path / "b.toml", "extends = 'a.toml'\n")
    with pytest.raises(ConfigError, match="cycle") as e:
        load_config(Config, tmp_path / "a.toml")
    assert "a.toml" in str(e.value) and "b.toml" in str(e.value)


def test_self_extends_is_cycle(tmp_path):
    write(tmp_path / "a.toml", "extends = 'a.toml'\n")
    with pytest.raises(ConfigError, match="cycle"):
        load_config(Config, tmp_path / "a.toml")


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(Config, tmp_path / "nope.toml")


def test_overrides_each_type():
    cfg = load_config(
        Config,
        overrides=[
            "duration=7",
            "name=fast run",
            "seeds=[4, 5]",
            "controller.k1=0.25",
            "controller.steps=42",
            "controller.enabled=false",
            "controller.mode=lqr",
            "controller.weights=[0.5, 1]",
            "controller.schedule=[[0, 1], [0.5, 2.5]]",
            "controller.limit=3",
        ],
    )
    assert cfg.duration == 7.0
    assert cfg.name == "fast run"
    assert cfg.seeds == (4, 5)
    c = cfg.controller
    assert (c.k1, c.steps, c.enabled, c.mode) == (0.25, 42, False, "lqr")
    assert c.weights == (0.5, 1.0)
    assert c.schedule == ((0.0, 1.0), (0.5, 2.5))
    assert c.limit == 3.0


def test_override_quoted_string_and_none():
    cfg = load_config(Config, overrides=['name="a=b"', "controller.limit=2"])
    assert cfg.name == "a=b"  # only the first '=' splits
    cfg = load_config(Config, overrides=["controller.limit=2", "controller.limit=none"])
    assert cfg.controller.limit is None  # later overrides win


def test_parse_value_strict():
    assert parse_value("1e-3", float, "x") == 0.001
    assert parse_value("true", bool, "x") is True
    with pytest.raises(ConfigError, match="expected int, got float 3.0"):
        parse_value("3.0", int, "x")
    with pytest.raises(ConfigError, match="expected float, got bool True"):
        parse_value("true", float, "x")
    with pytest.raises(ConfigError, match="expected bool"):
        parse_value("1", bool, "x")


def test_apply_overrides_does_not_mutate():
    data = {"controller": {"k1": 2.0}}
    out = apply_overrides(data, ["controller.steps=3"], Config)
    assert data == {"controller": {"k1": 2.0}}
    assert out == {"controller": {"k1": 2.0, "steps": 3}}


def test_override_whole_table_refused():
    with pytest.raises(ConfigError, match="table") as e:
        load_config(Config, overrides=["controller={k1 = 2.0}"])
    assert e.value.key == "controller"


def test_unknown_key_suggestion(tmp_path):
    p = write(tmp_path / "a.toml", "[controller]\nk11 = 1.0\n")
    with pytest.raises(ConfigError) as e:
        load_config(Config, p)
    assert str(e.value) == "unknown key 'controller.k11' (did you mean 'controller.k1'?)"
    assert e.value.key == "controller.k11"


def test_retired_key_names_its_replacement(tmp_path):
    """A key replaced by a setting of another meaning says so (not the nearest spelling)."""
    from mjx_walk import config

    p = write(tmp_path / "old.toml", "[controller]\npush_end_frac = 0.3\n")
    with pytest.raises(ConfigError, match=r"'controller.push_end_frac' was retired; use controller.push_sweep") as e:
        config.load(p)
    assert e.value.key == "controller.push_end_frac"
    with pytest.raises(ConfigError, match="start_push_tar"):
        config.load(None, ["controller.start_push_end_frac=1.0"])


def test_unknown_key_suggests_other_table():
    # Right leaf, wrong table: matched against all dotted names.
    with pytest.raises(ConfigError, match=r"did you mean 'controller.steps'\?"):
        from_dict(Config, {"steps": 3})
    with pytest.raises(ConfigError, match=r"unknown key 'controler.k1' \(did you mean 'controller"):
        load_config(Config, overrides=["controler.k1=2"])


def test_wrong_type_names_key(tmp_path):
    p = write(tmp_path / "a.toml", "[controller]\nk1 = 'abc'\n")
    with pytest.raises(ConfigError) as e:
        load_config(Config, p)
    assert str(e.value) == "controller.k1: expected float, got str 'abc'"
    assert e.value.key == "controller.k1"
    # Same message from the command line.
    with pytest.raises(ConfigError, match="controller.k1: expected float, got str 'abc'"):
        load_config(Config, overrides=["controller.k1=abc"])
    # Bad element inside a nested array names its position.
    with pytest.raises(ConfigError, match=r"controller.schedule\[1\]\[0\]: expected float"):
        from_dict(Config, {"controller": {"schedule": [[0.0, 1.0], ["x", 2.0]]}})
    with pytest.raises(ConfigError, match="steps: expected int, got bool"):
        from_dict(Config, {"controller": {"steps": True}})


def test_literal_lists_allowed():
    with pytest.raises(ConfigError) as e:
        load_config(Config, overrides=["controller.mode=mpc"])
    assert e.value.key == "controller.mode"
    assert "'mpc'" in str(e.value) and "'pd'" in str(e.value) and "'lqr'" in str(e.value)


def test_validate_errors_carry_dotted_key():
    with pytest.raises(ConfigError) as e:
        load_config(Config, overrides=["controller.k1=-1"])
    assert e.value.key == "controller"
    assert str(e.value) == "controller: k1 must be >= 0"
    with pytest.raises(ConfigError, match="duration must be positive") as e:
        from_dict(Config, {"duration": -2.0})
    assert e.value.key is None
    # Innermost first: the nested error wins when both are wrong.
    with pytest.raises(ConfigError) as e:
        from_dict(Config, {"duration": -2.0, "controller": {"k1": -1.0}})
    assert e.value.key == "controller"


def test_round_trip():
    cfg = load_config(Config, overrides=["controller.limit=1.5", "seeds=[3, 4]"])
    d = to_dict(cfg)
    assert d["seeds"] == [3, 4]
    assert d["controller"]["schedule"] == [[0.0, 1.0], [1.0, 0.5]]
    assert all(not isinstance(v, tuple) for v in d["controller"].values())
    assert from_dict(Config, d) == cfg


def test_replace_and_get_path():
    cfg = Config()
    new = replace_path(cfg, "controller.k1", 3)
    assert get_path(new, "controller.k1") == 3.0 and isinstance(new.controller.k1, float)
    assert cfg.controller.k1 == 1.0  # original untouched
    assert new.controller.steps == cfg.controller.steps
    assert replace_path(cfg, "seeds", [7, 8]).seeds == (7, 8)
    assert get_path(cfg, "controller") == Controller()
    with pytest.raises(ConfigError, match="expected int"):
        replace_path(cfg, "controller.steps", 1.5)
    with pytest.raises(ConfigError) as e:
        replace_path(cfg, "controller.k1", -1.0)  # validate() still applies
    assert e.value.key == "controller"
    with pytest.raises(ConfigError, match="did you mean 'controller.k1'"):
        get_path(cfg, "controller.k")
    with pytest.raises(dataclasses.FrozenInstanceError):
        new.controller.k1 = 0.0  # type: ignore[misc]


def test_field_names():
    names = field_names(Config)
    assert names == [
        "name",
        "duration",
        "seeds",
        "controller.k1",
        "controller.steps",
        "controller.enabled",
        "controller.mode",
        "controller.weights",
        "controller.schedule",
        "controller.limit",
    ]
    assert field_names(Controller, "c")[0] == "c.k1"


def test_override_without_equals():
    with pytest.raises(ConfigError, match="controller.k1") as e:
        load_config(Config, overrides=["controller.k1"])
    assert "key=value" in str(e.value)
    assert e.value.key == "controller.k1"


def test_error_pickles_with_key():
    err = pickle.loads(pickle.dumps(ConfigError("boom", "a.b")))
    assert (str(err), err.key) == ("boom", "a.b")
    assert isinstance(err, ValueError)
