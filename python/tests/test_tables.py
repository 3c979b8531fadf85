"""compare and sweep from Python: the rows of the CLI's tables."""

import json

import pytest

import pac_cosim as pc
from conftest import PAPER, REPO, cli


def test_compare_gives_the_rows_of_the_cli_table(tmp_path):
    spatial = REPO / "scenarios" / "spatial-300kmh-unilateral.toml"
    scenarios = [pc.Scenario.load(PAPER), pc.Scenario.load(spatial)]
    df = pc.compare(scenarios)
    out = cli("compare", PAPER, spatial, "--json", tmp_path / "rows.json")
    assert out.returncode == 0, out.stderr
    rows = json.loads((tmp_path / "rows.json").read_text())
    assert df.attrs["rows"] == rows
    assert list(df["pantograph"]) == ["controlled", "passive"] * 2
    assert list(df.columns[:4]) == ["scenario", "fidelity", "speed", "pantograph"]
    # Each line of the Markdown table, cell for cell, from the DataFrame's numbers.
    lines = [l for l in out.stdout.splitlines() if l.startswith("| ") and ("controlled" in l or "passive" in l)]
    assert len(lines) == len(df)
    for line, (_, r) in zip(lines, df.iterrows()):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] == r["scenario"] and cells[3] == r["pantograph"]
        assert cells[4] == f"{r['mean']:.2f}" and cells[5] == f"{r['std']:.2f}"
        assert cells[6] == f"{r['std_20hz']:.2f}" and cells[11] == f"{r['contact_loss_percent']:.2f}"


def test_compare_at_speeds_runs_each_speed_and_reports_its_progress():
    seen = []
    df = pc.compare(pc.Scenario.load(PAPER), speeds=[150, 300], progress=lambda d, t: seen.append((d, t)))
    assert list(df["speed"]) == ["150 km/h"] * 2 + ["300 km/h"] * 2
    assert seen[-1] == (2, 2) and all(t == 2 for _, t in seen)


def test_a_compare_stopped_by_its_progress_callback_stops_before_its_next_row():
    import time

    # Rows of about equal cost: compare keeps the stretch of line, so a slower speed runs longer.
    speeds = [250, 260, 270, 280, 290, 300]
    scenario = pc.Scenario.load(PAPER)
    start = time.monotonic()
    pc.compare(scenario, speeds=speeds, progress=False)
    whole = time.monotonic() - start

    def stop(done, total):
        raise RuntimeError("enough")

    start = time.monotonic()
    with pytest.raises(RuntimeError, match="enough"):
        pc.compare(scenario, speeds=speeds, progress=stop)
    cut = time.monotonic() - start
    # Stopped after its first row or two of six, not after all of them (both measured here).
    assert cut < 0.5 * whole, (cut, whole)


def test_sweep_on_services_it_starts_gives_the_rows_of_single_runs():
    base = pc.Scenario.load(PAPER).with_({"simulation.duration": 3.0})
    seen = []
    df = pc.sweep(base, speeds=[150, 300], gammas=[20, 30], jobs=2, progress=lambda d, t: seen.append((d, t)))
    assert list(df.columns[:8]) == [
        "speed_kmh", "gamma", "mean", "std", "max", "min", "contact_loss_percent", "steps_per_s",
    ]
    assert list(zip(df["speed_kmh"], df["gamma"])) == [(150, 20), (150, 30), (300, 20), (300, 30)]
    assert seen[-1] == (4, 4)
    for _, row in df.iterrows():
        single = pc.run(
            base.with_({"train.speed_kmh": row["speed_kmh"], "observer.gamma": row["gamma"]}),
            progress=False,
        )
        assert row["mean"] == single.summary["mean"] and row["std"] == single.summary["std"]
        assert row["min"] == single.summary["min"]


def test_a_sweep_against_services_that_are_not_there_fails_as_a_run_error():
    base = pc.Scenario.load(PAPER).with_({"simulation.duration": 3.0})
    with pytest.raises(pc.RunError) as e:
        pc.sweep(base, speeds=[150], connect=["tcp/127.0.0.1:9"], timeout=2.0, progress=False)
    assert e.value.exit_code == 1 and "150 km/h" in str(e.value)
