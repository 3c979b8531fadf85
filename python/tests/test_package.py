"""The package as a user meets it: its help, its stubs, its example."""

import inspect
import subprocess
import sys
from pathlib import Path

import pac_cosim as pc
from conftest import REPO

PNG = b"\x89PNG\r\n\x1a\n"


def test_help_documents_every_public_function_and_the_stubs_cover_the_native_module():
    for name in ["design", "run", "compare", "sweep", "read_recording"]:
        f = getattr(pc, name)
        assert f.__doc__ and len(f.__doc__) > 100, name
        assert "orchestrator" in f.__doc__ or name == "read_recording", name
    assert "mode" in inspect.signature(pc.run).parameters
    assert pc.Scenario.with_.__doc__ and "dotted" in pc.Scenario.with_.__doc__
    stubs = (Path(pc.__file__).parent / "_native.pyi").read_text()
    public = [n for n in dir(pc._native) if not n.startswith("_")]
    missing = [n for n in public if n not in stubs]
    assert not missing, missing
    assert (Path(pc.__file__).parent / "py.typed").exists()
    assert pc.PROTOCOL_VERSION >= 5 and pc.UNITS["t"] == "s"


def test_the_example_draws_fig4_and_the_gamma_study(tmp_path):
    out = subprocess.run(
        [sys.executable, str(REPO / "examples" / "paper_figures.py"), "--out", str(tmp_path), "--gammas", "10", "20"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    for name in ["fig4-contact-force.png", "gamma-study.png"]:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 20_000, name
    rows = [l.split() for l in out.stdout.splitlines() if l.split() and l.split()[0] in ("10.0", "20.0")]
    assert [r[0] for r in rows] == ["10.0", "20.0"] and all(r[1] == "True" for r in rows), out.stdout


def test_the_fe_study_builds_its_lines_from_the_shipped_one_and_changes_only_what_it_names():
    sys.path.insert(0, str(REPO / "examples"))
    try:
        import fe_study
    finally:
        sys.path.pop(0)
    shipped = fe_study.LINE.read_text()
    assert fe_study.line_text(shipped, 20000.0, 16000.0, 60.0) == shipped
    changed = fe_study.line_text(shipped, 20000.0, 18000.0, 65.0)
    diff = [l.split("=")[0].strip() for l in changed.splitlines() if l not in shipped.splitlines()]
    assert diff == ["span_length", "dropper_positions", "tension"], diff
    names = [f"{s}.{k}" if s else k for s, k, _ in fe_study.unsourced(shipped)]
    assert names and all(n in shipped for n in names)
    base = pc.Scenario.load(fe_study.SCENARIO)
    at = fe_study.on_line(base, changed, 65.0, 300.0)
    assert "span_length = 65.0" in at.to_toml() and at.steps == 3900
    assert fe_study.on_line(base, shipped, 60.0).to_toml() == base.with_({"catenary.fe_data": shipped}).to_toml()
