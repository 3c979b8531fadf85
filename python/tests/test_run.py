"""design and run from Python against the CLI: the same gains, the same run table and the same
recorded bytes (read back with the mcap library, an independent reader)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader

import pac_cosim as pc
from conftest import BIN_DIR, PAPER, REPO, cli, cli_error


def messages(path):
    """Every message of a recording: (topic, log time, publish time, bytes), in file order."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        return [
            (channel.topic, m.log_time, m.publish_time, bytes(m.data))
            for _, channel, m in reader.iter_messages(log_time_order=False)
        ]


def metadata(path):
    """The recording's metadata records by name, without the run's wall-clock start."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        records = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    records.pop("run")
    records["design"] = untimed(json.loads(records["design"]["json"]))
    return records


def attachments(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        return [(a.name, a.media_type, bytes(a.data)) for a in reader.iter_attachments()]


def untimed(value):
    """A report without its wall times (keys ending in `_ms`)."""
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if not k.endswith("_ms")}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


def read_csv(path):
    return pd.read_csv(path)


def test_design_gives_the_cli_gains_report_and_certificate(tmp_path):
    d = pc.design(pc.Scenario.load(PAPER))
    out = cli("design", PAPER, "--json", tmp_path / "d.json")
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "d.json").read_text())
    assert untimed(d.report) == untimed(report)
    assert isinstance(d.K, np.ndarray) and d.K.shape == (5,)
    assert d.K.tolist() == report["controller"]["K"]
    assert d.L.shape == (2, 4) and d.observer_form == "paper"
    assert d.k_min < d.k_max
    assert d.certificate["certified"] is True and d.certificate["contraction"] < 1.0
    assert d.certificate["text"] in out.stdout
    assert d.at_rest is None


def test_run_in_process_agrees_bit_for_bit_with_the_cli(tmp_path):
    scenario = pc.Scenario.load(PAPER)
    r = pc.run(scenario, record=tmp_path / "py.mcap", csv=tmp_path / "py.csv", progress=False)
    out = cli(
        "run", PAPER, "--in-process", "--quiet",
        "--record", tmp_path / "cli.mcap", "--csv", tmp_path / "cli.csv",
        "--summary-json", tmp_path / "cli.json",
    )
    assert out.returncode == 0, out.stderr
    # The run table: the CLI's CSV, byte for byte, and the DataFrame its exact numbers.
    assert (tmp_path / "py.csv").read_bytes() == (tmp_path / "cli.csv").read_bytes()
    table = read_csv(tmp_path / "cli.csv")
    assert list(r.table.columns) == list(table.columns) == pc._native.CSV_HEADER.split(",")
    assert len(r.table) == scenario.steps + 1
    assert np.array_equal(r.table.to_numpy(), table.to_numpy())
    assert r.table.index.name == "step" and r.table.index[-1] == scenario.steps
    assert r.table.attrs["units"]["k"] == "N/m" and r.table.attrs["units"]["y"] == "N"
    # The summary: the CLI's.
    assert r.summary == json.loads((tmp_path / "cli.json").read_text())
    table_, summary_ = r
    assert table_ is r.table and summary_ is r.summary
    # The recording: every message, metadata record and attachment identical but the start
    # time the CLI and this run each stamp.
    assert r.recording == str(tmp_path / "py.mcap")
    py, cl = messages(tmp_path / "py.mcap"), messages(tmp_path / "cli.mcap")
    assert len(py) > 15000 and py == cl
    assert metadata(tmp_path / "py.mcap") == metadata(tmp_path / "cli.mcap")
    assert attachments(tmp_path / "py.mcap") == attachments(tmp_path / "cli.mcap")


def test_a_distributed_run_from_python_gives_the_in_process_numbers(tmp_path):
    scenario = pc.Scenario.load(PAPER).with_({"simulation.duration": 3.0})
    inproc = pc.run(scenario, record=tmp_path / "in.mcap", progress=False)
    dist = pc.run(scenario, mode="distributed", record=tmp_path / "d.mcap", progress=False)
    assert dist.mode.startswith("distributed (plant on ")
    assert np.array_equal(dist.table.to_numpy(), inproc.table.to_numpy())
    steps = lambda path: [m for m in messages(path) if m[0] in ("/plant/out", "/observer/out", "/controller/out")]
    assert steps(tmp_path / "d.mcap") == steps(tmp_path / "in.mcap")
    assert len(steps(tmp_path / "in.mcap")) == 3 * (scenario.steps + 1)


def test_read_recording_gives_the_cli_export_and_the_run(tmp_path):
    r = pc.run(pc.Scenario.load(PAPER), record=tmp_path / "r.mcap", progress=False)
    out = cli("export", tmp_path / "r.mcap", "--csv", tmp_path / "e.csv")
    assert out.returncode == 0, out.stderr
    table, meta = pc.read_recording(tmp_path / "r.mcap")
    assert np.array_equal(table.to_numpy(), read_csv(tmp_path / "e.csv").to_numpy())
    assert np.array_equal(table.to_numpy(), r.table.to_numpy())
    assert meta["mode"] == "in-process" and meta["complete"] is True and meta["first_step"] == 0
    assert meta["summary"]["std"] == r.summary["std"]
    assert meta["design"]["controller"]["K"] == pc.design(pc.Scenario.load(PAPER)).K.tolist()
    assert "gamma = 20" in meta["scenario_toml"]


def test_progress_reports_steps_until_the_last():
    seen = []
    scenario = pc.Scenario.load(PAPER).with_({"simulation.duration": 200.0})
    pc.run(scenario, progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1] == (scenario.steps, scenario.steps)
    assert all(total == scenario.steps for _, total in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_the_interpreter_is_released_while_a_run_steps():
    # A million steps: a second or more, so that a held interpreter shows as a long gap.
    scenario = pc.Scenario.load(PAPER).with_({"simulation.duration": 1000.0})
    done = threading.Event()
    ticks = []

    def work():
        pc.run(scenario, progress=False)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        ticks.append(time.monotonic())
        time.sleep(0.001)
    t.join()
    # Held, this thread would not run between the run's start and end: its ticks would stop.
    gaps = np.diff(ticks)
    assert len(ticks) > 100 and gaps.max() < 0.5, (len(ticks), gaps.max())


@pytest.mark.parametrize("mode", ["in-process", "distributed"])
def test_a_failing_progress_callback_stops_the_run_and_closes_its_recording(tmp_path, mode):
    scenario = pc.Scenario.load(PAPER).with_({"simulation.duration": 2000.0})

    def fail(done, total):
        if done > 0:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        pc.run(scenario, mode, record=tmp_path / "cut.mcap", csv=tmp_path / "cut.csv", progress=fail)
    table, meta = pc.read_recording(tmp_path / "cut.mcap")
    assert meta["complete"] is True and meta["mode"] == mode
    assert 0 < len(table) < scenario.steps
    assert not (tmp_path / "cut.csv").exists()  # the CSV is written whole or not at all


CTRL_C = textwrap.dedent(
    """
    import sys, pac_cosim as pc
    s = pc.Scenario.load(sys.argv[1]).with_({"simulation.duration": 20000.0})
    def started(done, total):
        if done > 0 and not getattr(started, "said", False):
            started.said = True
            print("stepping", flush=True)
    try:
        pc.run(s, record=sys.argv[2], progress=started)
    except KeyboardInterrupt as e:
        table, meta = pc.read_recording(sys.argv[2])
        print("interrupted", len(table), s.steps, meta["complete"], flush=True)
    """
)


def test_ctrl_c_stops_a_run_cleanly(tmp_path):
    child = subprocess.Popen(
        [sys.executable, "-c", CTRL_C, str(PAPER), str(tmp_path / "c.mcap")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == "stepping"
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=60)
    finally:
        child.kill()
    assert child.returncode == 0, err
    word, rows, steps, complete = out.split()
    assert word == "interrupted" and complete == "True", out
    assert 0 < int(rows) < int(steps), out
    assert "panicked" not in err


def test_errors_are_exceptions_of_their_kind_with_the_cli_message(tmp_path):
    paper = PAPER.read_text()
    # design: infeasible LMIs.
    fast = tmp_path / "fast.toml"
    fast.write_text(paper.replace("beta = 50.0", "beta = 10.5", 1))
    with pytest.raises(pc.DesignError) as e:
        pc.run(pc.Scenario.load(fast), record=tmp_path / "never.mcap")
    message, code = cli_error("run", fast, "--in-process", "--no-record")
    assert str(e.value) == message and e.value.exit_code == code == 2
    assert not (tmp_path / "never.mcap").exists()
    with pytest.raises(pc.DesignError):
        pc.design(pc.Scenario.load(fast))
    # design: the sampled loop not certified at its step.
    coarse = pc.Scenario.load(PAPER).with_({"simulation.step": 0.028, "simulation.duration": 5.6})
    with pytest.raises(pc.DesignError) as e:
        pc.run(coarse)
    assert "simulation.step" in str(e.value) and "not certified" in str(e.value)
    # run: the participants cannot be started.
    env = dict(os.environ, PAC_BIN_DIR=str(tmp_path / "empty"))
    probe = (
        "import pac_cosim as pc, sys\n"
        "try:\n"
        f"    pc.run(pc.Scenario.load({str(PAPER)!r}), mode='distributed', progress=False)\n"
        "except pc.RunError as e:\n"
        "    print(e.exit_code, e.kind, e)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.startswith("2 run cannot start "), out.stdout + out.stderr
    assert "PAC_BIN_DIR" in out.stdout
    # recording: not a recording, or a path that cannot be written.
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    with pytest.raises(pc.RecordingError) as e:
        pc.read_recording(junk)
    message, code = cli_error("export", junk, "--csv", tmp_path / "x.csv")
    assert str(e.value) == message and e.value.exit_code == code
    with pytest.raises(pc.RecordingError):
        pc.run(pc.Scenario.load(PAPER), record=tmp_path / "junk.mcap" / "r.mcap")
    with pytest.raises(ValueError):
        pc.run(pc.Scenario.load(PAPER), mode="remote")


def test_progress_true_draws_a_tqdm_bar_to_its_end():
    code = (
        "import sys, pac_cosim as pc\n"
        "s = pc.Scenario.load(sys.argv[1]).with_({'simulation.duration': 200.0})\n"
        "pc.run(s, progress=True)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(PAPER)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "100%" in out.stderr and "200000/200000" in out.stderr and "steps" in out.stderr, out.stderr
