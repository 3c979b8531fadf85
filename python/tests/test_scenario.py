"""Scenario loading and dotted overrides, through the CLI's own validator."""

import re

import pytest

import pac_cosim as pc
from conftest import PAPER, REPO, cli_error


def test_load_from_toml_and_overrides_give_the_scenario_the_file_would():
    s = pc.Scenario.load(PAPER)
    assert s.path == str(PAPER) or str(s.path) == str(PAPER)
    assert s.steps == 5000 and s.step == pytest.approx(0.001)
    text = PAPER.read_text()
    same = pc.Scenario.from_toml(text, path=PAPER)
    assert same.to_toml() == s.to_toml()
    g = s.with_({"observer.gamma": 10, "train.speed_kmh": 250.5})
    assert "gamma = 10" in g.to_toml() and "speed_kmh = 250.5" in g.to_toml()
    assert [k for k, _ in g.overrides] == ["observer.gamma", "train.speed_kmh"]
    # Overrides accumulate on the original text; the original is unchanged.
    g2 = g.with_({"observer.gamma": 30.0})
    assert "gamma = 30" in g2.to_toml() and "speed_kmh = 250.5" in g2.to_toml()
    assert "gamma = 20" in s.to_toml()
    edited = pc.Scenario.from_toml(text.replace("gamma = 20.0", "gamma = 10.0"), path=PAPER)
    assert s.with_({"observer.gamma": 10.0}).to_toml() == edited.to_toml()


def test_files_a_scenario_names_resolve_from_its_own_directory(tmp_path):
    fe = REPO / "scenarios" / "fe-active-300kmh.toml"
    s = pc.Scenario.load(fe)
    again = pc.Scenario.from_toml(fe.read_text(), path=fe)
    assert again.to_toml() == s.to_toml()
    # From text with no path, the FE line is looked for from the working directory.
    with pytest.raises(pc.ScenarioError) as e:
        pc.Scenario.from_toml(fe.read_text())
    assert "catenary.fe" in str(e.value) and e.value.exit_code == 2


@pytest.mark.parametrize(
    "key, value, named",
    [
        ("observer.gamma", -2.0, "observer.gamma"),
        ("controller.alpha", 60.0, "controller.alpha"),
        ("pantograph.m1", 0.0, "pantograph.m1"),
        ("catenary.v", 1.2, "catenary.v"),
    ],
)
def test_an_override_out_of_range_is_refused_with_the_cli_message(tmp_path, key, value, named):
    section, field = key.split(".")
    text = PAPER.read_text()
    with pytest.raises(pc.ScenarioError) as e:
        pc.Scenario.load(PAPER).with_({key: value})
    assert named in str(e.value)
    assert e.value.exit_code == 2 and e.value.kind == "scenario"
    assert isinstance(e.value, pc.PacError)
    # The CLI on a file with the same value says the same (the file named is the scenario's).
    bad = tmp_path / "paper.toml"
    original = pc.Scenario.load(PAPER).to_toml()
    edited = re.sub(
        rf"(\[{section}\][^\[]*?\n{field} = )[^\n]+", lambda m: m.group(1) + repr(value), text, count=1
    )
    assert edited != text, key
    bad.write_text(edited)
    message, code = cli_error("design", bad)
    assert code == e.value.exit_code
    assert message == str(e.value).replace(str(PAPER), str(bad)), (message, str(e.value))
    assert original == pc.Scenario.load(PAPER).to_toml()


def test_unknown_keys_and_bad_values_are_refused_by_name():
    s = pc.Scenario.load(PAPER)
    with pytest.raises(pc.ScenarioError) as e:
        s.with_({"observer.gama": 10})
    assert "gama" in str(e.value)
    with pytest.raises(pc.ScenarioError) as e:
        s.with_({"observer.gamma.x": 10})
    assert "observer.gamma" in str(e.value) and "not a section" in str(e.value)
    with pytest.raises(pc.ScenarioError) as e:
        s.with_({"observer.gamma": "ten"})
    assert "observer" in str(e.value)
    with pytest.raises(TypeError):
        s.with_({"observer.gamma": object()})
    with pytest.raises(pc.ScenarioError) as e:
        pc.Scenario.load(REPO / "no-such.toml")
    assert "no-such.toml" in str(e.value) and e.value.exit_code == 2
    with pytest.raises(pc.ScenarioError) as e:
        pc.Scenario.from_toml("[simulation\nstep = 1")
    assert "<toml>" in str(e.value)
