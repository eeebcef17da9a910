# The module gives what the CLI gives on the same input: fit parameters and costs bit for bit,
# exported, synthesised, converted and acquired files byte for byte.
import json
import re

import numpy as np
import pytest

import gonio
from conftest import DATA, run_cli

FIT_OPTIONS = [
    ({}, []),
    ({"variant": "normalized"}, ["--variant", "normalized"]),
    ({"loss": "log", "max_theta": 75.0}, ["--loss", "log", "--max-theta", "75"]),
    ({"ns": "per-channel", "robust": "cauchy:0.05"}, ["--ns", "per-channel", "--robust", "cauchy:0.05"]),
    ({"ns_range": (10.0, 200.0), "threads": 1}, ["--ns-range", "10,200", "--threads", "1"]),
]


def cli_fit(path, flags):
    return json.loads(run_cli("fit", path, *flags).stdout)


def assert_same_fit(result, doc):
    # JSON numbers are printed to round-trip, so equality here is bit for bit.
    assert result.cost == doc["fit"]["cost"]
    assert result.iterations == doc["fit"]["iterations"]
    assert result.converged == doc["fit"]["converged"]
    assert result.parameter_names == doc["fit"]["parameters"]
    for name, value in doc["params"].items():
        assert result.params[name].tolist() == value, name
    for name, value in doc["stddev"].items():
        # JSON has no infinity: FIT.json writes null for a parameter the data does not determine.
        if isinstance(value, list):
            value = [float("inf") if v is None else v for v in value]
        elif value is None:
            value = float("inf")
        assert result.stddev[name].tolist() == value, name
    assert result.goodness == doc["fit"]["goodness"]


@pytest.mark.parametrize("options,flags", FIT_OPTIONS)
def test_fit_is_the_clis_bit_for_bit(options, flags):
    path = DATA / "glossy-metal.csv"
    assert_same_fit(gonio.fit(path, **options), cli_fit(path, flags))


@pytest.mark.parametrize("name", ["plastic", "diffuse", "ambient-heavy"])
def test_fit_of_samples_in_memory_is_the_clis(name):
    path = DATA / f"{name}.csv"
    assert_same_fit(gonio.fit(gonio.read(path)), cli_fit(path, []))


# The model family's fitter (gonio fit --model / --fix), bit for bit as the CLI's.
MODEL_OPTIONS = [
    ({"model": "ggx"}, ["--model", "ggx"]),
    ({"model": "gltf", "loss": "linear"}, ["--model", "gltf", "--loss", "linear"]),
    ({"model": "phong", "fix": {"ka": 0.0}}, ["--fix", "ka=0"]),
    ({"model": "blinn-phong", "max_theta": 70.0, "threads": 1},
     ["--model", "blinn-phong", "--max-theta", "70", "--threads", "1"]),
]


@pytest.mark.parametrize("options,flags", MODEL_OPTIONS)
def test_a_model_fit_is_the_clis_bit_for_bit(options, flags):
    path = DATA / "plastic.csv"
    doc = cli_fit(path, flags)
    result = gonio.fit(path, **options)
    assert doc["model"] == json.loads(result.to_json())["model"]
    assert result.cost == doc["fit"]["cost"]
    assert result.parameter_names == doc["fit"]["parameters"]
    for name, value in doc["params"].items():
        assert result.params[name].tolist() == value, name
    assert json.loads(result.to_json())["params"] == doc["params"]
    k = len(result.parameter_names)
    assert result.covariance.shape == (k, k)
    # The fitted material evaluates the fitted model: at the data's own directions it is close to
    # the data in the fits' cube-root, cosine-weighted measure (unweighted here, so above the
    # recorded E, which weights to uniform solid angle; zeros or another model give E near 1).
    s = gonio.read(path)
    wi = np.stack(spherical(s.theta_i_rad, s.phi_i_rad), axis=1)
    wo = np.stack(spherical(s.theta_o_rad, s.phi_o_rad), axis=1)
    f = result.material.eval(wi, wo)
    assert f.shape == s.values.shape and (f >= 0).all()
    used = (s.theta_i < 70) & (s.theta_o < 70)
    cos_i = np.cos(s.theta_i_rad[used])[:, None]
    model, data = np.cbrt(cos_i * f[used]), np.cbrt(cos_i * s.values[used])
    e = np.sqrt(((model - data) ** 2).sum() / (data ** 2).sum())
    assert e < 0.2, e


def spherical(theta, phi):
    return np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)


def test_fit_of_a_merl_file_is_the_clis(merl_file):
    assert_same_fit(gonio.fit(merl_file), cli_fit(merl_file, []))


def test_fit_json_is_the_clis_but_for_the_time(tmp_path):
    path = DATA / "plastic.csv"
    run_cli("fit", path, "-o", tmp_path / "cli.json")
    gonio.fit(path).save(tmp_path / "py.json")
    cli, py = (json.loads((tmp_path / f).read_text()) for f in ("cli.json", "py.json"))
    cli["fit"].pop("seconds")
    py["fit"].pop("seconds")
    assert cli == py


def without_timing(data):
    # The glTF extras record how long the conversion took: the one part no two runs share.
    return re.sub(rb'"seconds": [0-9.eE+-]+', b'"seconds": T', data)


FORMATS = ["mtl", "mitsuba", "mitsuba3", "pbrt", "gltf", "brdf-explorer", "merl"]


@pytest.mark.parametrize("to", FORMATS)
def test_export_is_the_clis_byte_for_byte(tmp_path, to):
    fit_json = tmp_path / "fit.json"
    run_cli("fit", DATA / "plastic.csv", "-o", fit_json)
    (tmp_path / "cli").mkdir()
    (tmp_path / "py").mkdir()
    cli_report = json.loads(run_cli("export", fit_json, "--to", to, "-o", tmp_path / "cli",
                                    "--name", "red_plastic", "--json").stdout)
    for source in (fit_json, gonio.Material.load(fit_json)):
        py_report = gonio.export(source, to, tmp_path / "py", name="red_plastic")
        assert [p.replace("/py/", "/cli/") for p in py_report["files"]] == cli_report["files"]
        for a, b in zip(cli_report["files"], py_report["files"]):
            assert without_timing(open(a, "rb").read()) == without_timing(open(b, "rb").read()), a
        py_report.pop("files")
        cli_report_rest = {k: v for k, v in cli_report.items() if k != "files"}
        if "conversion" in py_report and py_report["conversion"]:
            py_report["conversion"].pop("seconds", None)
            cli_report_rest["conversion"].pop("seconds", None)
        assert py_report == cli_report_rest


def test_export_of_a_fit_result_is_the_clis_from_its_fit_json(tmp_path):
    r = gonio.fit(DATA / "plastic.csv")
    r.save(tmp_path / "fit.json")
    run_cli("export", tmp_path / "fit.json", "--to", "mitsuba3", "-o", tmp_path / "cli.xml")
    gonio.export(r, "mitsuba3", tmp_path / "py.xml")
    assert (tmp_path / "cli.xml").read_bytes() == (tmp_path / "py.xml").read_bytes()


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_synth_is_the_clis_byte_for_byte(tmp_path, noise):
    run_cli("synth", "--material", DATA / "plastic.json", "--plan", "random:400", "--noise", noise,
            "--seed", 7, "-o", tmp_path / "cli.csv")
    s = gonio.synth(DATA / "plastic.json", "random:400", noise=noise, seed=7)
    s.save(tmp_path / "py.csv")
    assert (tmp_path / "cli.csv").read_bytes() == (tmp_path / "py.csv").read_bytes()


@pytest.mark.parametrize("ext", [".exr", ".csv", ".binary"])
@pytest.mark.parametrize("precision", [None, 1e-3])
def test_save_is_the_clis_convert(tmp_path, ext, precision):
    src = DATA / "glossy-metal.csv"
    flags = [] if precision is None else ["--precision", precision]
    run_cli("convert", src, tmp_path / f"cli{ext}", *flags)
    gonio.read(src).save(tmp_path / f"py{ext}", precision=precision)
    assert (tmp_path / f"cli{ext}").read_bytes() == (tmp_path / f"py{ext}").read_bytes()


def test_acquire_is_the_clis_byte_for_byte(tmp_path):
    device = "sim:material=glossy,seed=3"
    run_cli("acquire", "--device", device, "--plan", "random:150", "--plan-seed", 2, "--session",
            tmp_path / "cli", "-q")
    summary = gonio.acquire(device, "random:150", tmp_path / "py", plan_seed=2)
    assert summary["outcome"] == "complete" and summary["packed"] > 140
    assert (tmp_path / "cli" / "samples.csv").read_bytes() == (tmp_path / "py" / "samples.csv").read_bytes()
