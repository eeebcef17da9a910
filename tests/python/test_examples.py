# The scripts of examples/python/ run as a scientist would run them, on small data.
import subprocess

import pytest

import gonio
from conftest import DATA, PYTHON, SOURCE_DIR, run_cli

EXAMPLES = SOURCE_DIR / "examples" / "python"


def run_example(name, *args, cwd):
    result = subprocess.run([PYTHON, str(EXAMPLES / name), *map(str, args)], capture_output=True,
                            text=True, cwd=cwd, timeout=300)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_every_example_is_run_here():
    tested = {"fit_a_file.py", "compare_losses.py", "simulated_acquisition.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


@pytest.fixture(scope="module")
def small_merl(tmp_path_factory):
    # A MERL table binned from scattered samples: a small file of the real format.
    path = tmp_path_factory.mktemp("ex") / "plastic.binary"
    run_cli("synth", "--material", DATA / "plastic.json", "--plan", "isogrid:6", "-o", path)
    return path


def test_fit_a_merl_file(tmp_path, small_merl):
    out = run_example("fit_a_file.py", small_merl, tmp_path / "out", cwd=tmp_path)
    assert "kd" in out and "cost" in out
    fit = gonio.Material.load(tmp_path / "out" / "fit.json")
    assert fit.model == "phong" and (tmp_path / "out" / "material.xml").exists()


def test_fit_an_alta_file(tmp_path):
    s = gonio.read(DATA / "glossy-metal.csv")
    alta = tmp_path / "metal.alta"
    with open(alta, "w") as f:
        f.write("#DIM 4 3\n#PARAM_IN SPHERICAL_TL_PL_TV_PV\n#PARAM_OUT RGB_COLOR\n")
        for i in range(len(s)):
            row = (s.theta_i_rad[i], s.phi_i_rad[i], s.theta_o_rad[i], s.phi_o_rad[i], *s.values[i])
            f.write(" ".join(repr(float(v)) for v in row) + "\n")
    out = run_example("fit_a_file.py", alta, tmp_path, cwd=tmp_path)
    assert f"{len(s)} samples" in out


def test_compare_losses_and_plot(tmp_path):
    out = run_example("compare_losses.py", DATA / "plastic.csv", tmp_path / "losses.png", cwd=tmp_path)
    for loss in ("linear", "log", "cbrt"):
        assert loss in out
    png = (tmp_path / "losses.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 5000


def test_simulated_acquisition_with_a_progress_bar(tmp_path):
    out = run_example("simulated_acquisition.py", tmp_path / "session", "random:300", cwd=tmp_path)
    assert "[########################################] " in out and "fit:" in out
    assert (tmp_path / "session" / "samples.csv").exists()
