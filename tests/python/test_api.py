# Every function and class of the gonio Python module on small data: read, Samples, fit,
# FitResult, Material, synth, export, render (acquire has test_acquire.py).
import json
import math
import pathlib

import numpy as np
import pytest

import gonio
from conftest import DATA, run_cli


def test_version_is_the_projects():
    assert run_cli("--version").stdout.strip() == f"gonio {gonio.__version__}"


def test_every_name_of_the_contract_is_there_with_a_docstring():
    for name in ["read", "Samples", "fit", "FitResult", "Material", "synth", "export", "render",
                 "acquire", "FormatError", "DeviceError", "Error"]:
        obj = getattr(gonio, name)
        assert obj.__doc__ and len(obj.__doc__) > 20, name
    for cls in (gonio.Samples, gonio.FitResult, gonio.Material):
        for attr, member in vars(cls).items():
            if not attr.startswith("_"):
                assert member.__doc__, f"{cls.__name__}.{attr} has no docstring"


def test_read_a_csv_file(plastic_csv):
    s = gonio.read(plastic_csv)
    assert len(s) == 1200
    assert s.channels == ["R", "G", "B"]
    assert s.wavelengths_nm == [630.0, 532.0, 465.0]
    for a in (s.theta_i, s.phi_i, s.theta_o, s.phi_o):
        assert a.dtype == np.float64 and a.shape == (1200,)
    assert s.values.shape == (1200, 3) and s.sigma.shape == (1200, 3)
    assert 0 <= s.theta_i.min() and s.theta_i.max() <= 90
    np.testing.assert_allclose(np.radians(s.theta_i), s.theta_i_rad, rtol=0, atol=1e-15)
    for c in range(3):
        np.testing.assert_array_equal(s.values[:, c], s.channel_values(c))
        np.testing.assert_array_equal(s.sigma[:, c], s.channel_sigma(c))
    assert s.notes == []
    assert "1200 samples" in repr(s)


def test_read_a_merl_file_gives_its_valid_cells(merl_file):
    s = gonio.read(merl_file)
    info = run_cli("info", merl_file).stdout
    assert f"samples:   {len(s)} " in info
    assert s.values.shape == (len(s), 3)


def test_read_an_alta_file(tmp_path, plastic_csv):
    # An ALTA text file as ALTA writes it: header lines, then rows of 4 angles and 3 values.
    s = gonio.read(plastic_csv)
    path = tmp_path / "plastic.alta"
    with open(path, "w") as f:
        f.write("#DIM 4 3\n#PARAM_IN SPHERICAL_TL_PL_TV_PV\n#PARAM_OUT RGB_COLOR\n")
        for i in range(len(s)):
            f.write(" ".join(repr(v) for v in (s.theta_i_rad[i], s.phi_i_rad[i], s.theta_o_rad[i],
                                              s.phi_o_rad[i], *s.values[i])) + "\n")
    t = gonio.read(path)
    assert len(t) == len(s) and t.channels == ["R", "G", "B"]
    np.testing.assert_allclose(t.values, s.values, rtol=1e-12)


def test_read_a_session_folder_packs_it(tmp_path):
    gonio.acquire("sim", "random:40", tmp_path / "session", pack=False)
    s = gonio.read(tmp_path / "session")
    assert len(s) > 30 and s.sigma is not None


def test_samples_from_arrays_round_trip_through_every_writable_format(tmp_path):
    rng = np.random.default_rng(3)
    n = 500
    ti, to = rng.uniform(0, 80, n), rng.uniform(0, 80, n)
    pi, po = rng.uniform(0, 360, n), rng.uniform(0, 360, n)
    values = rng.uniform(0.1, 2.0, (n, 3))
    sigma = 0.01 * values
    s = gonio.Samples(ti, pi, to, po, values, sigma=sigma, channels=["R", "G", "B"])
    assert len(s) == n and s.wavelengths_nm == [630.0, 532.0, 465.0]
    np.testing.assert_allclose(s.theta_i, ti, rtol=1e-15, atol=1e-13)
    np.testing.assert_array_equal(s.values, values)
    np.testing.assert_array_equal(s.sigma, sigma)
    s.save(tmp_path / "s.csv")
    back = gonio.read(tmp_path / "s.csv")
    np.testing.assert_allclose(back.values, values, rtol=1e-15)
    s.save(tmp_path / "s.exr")
    back = gonio.read(tmp_path / "s.exr")
    assert len(back) == n
    np.testing.assert_allclose(back.values, values, rtol=0.02)
    notes = s.save(tmp_path / "s.binary")
    assert isinstance(notes, list)
    assert len(gonio.read(tmp_path / "s.binary")) > 0


def test_one_channel_samples_and_default_names():
    n = 10
    z = np.zeros(n)
    s = gonio.Samples(z + 10, z, z + 20, z + 180, np.ones(n))
    assert s.channels == ["Y"] and s.values.shape == (n, 1) and s.sigma is None
    assert s.channel_sigma(0) is None
    two = gonio.Samples(z, z, z, z, np.ones((n, 2)))
    assert two.channels == ["C1", "C2"] and two.wavelengths_nm == [None, None]
    with pytest.raises(IndexError):
        s.channel_values(1)


def test_fit_gives_the_fit_result(plastic_csv):
    r = gonio.fit(plastic_csv)
    assert isinstance(r, gonio.FitResult)
    assert r.converged and r.iterations >= 0 and r.warnings == []
    assert set(r.params) == {"ka", "kd", "ks", "ns"}
    assert r.params["kd"].shape == (3,) and r.params["ns"].shape == ()
    assert abs(float(r.params["ns"]) - 40) < 2
    assert set(r.stddev) == set(r.params)
    k = len(r.parameter_names)
    assert r.parameter_names[-1] == "ns" and k == 10
    cov = r.covariance
    assert cov.shape == (k, k)
    np.testing.assert_allclose(cov, cov.T)
    sd = np.concatenate([r.stddev[n].ravel() for n in ("ka", "kd", "ks", "ns")])
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), sd, rtol=1e-12)
    assert r.goodness["overall"]["samples"] == 1200
    assert set(r.goodness["channels"]) == {"R", "G", "B"}
    doc = json.loads(r.to_json())
    assert doc["fit"]["cost"] == r.cost and doc["model"] == "phong"
    assert isinstance(r.material, gonio.Material)
    assert "cost=" in repr(r)


def test_fit_options(plastic_csv):
    s = gonio.read(plastic_csv)
    per_channel = gonio.fit(s, ns="per-channel", threads=1)
    assert per_channel.params["ns"].shape == (3,)
    assert gonio.fit(s, variant="normalized").converged
    assert gonio.fit(s, loss="log", robust="huber:0.1", max_theta=70).converged
    narrow = gonio.fit(s, ns_range=(50.0, 60.0))
    assert 50 <= float(narrow.params["ns"]) <= 60
    assert gonio.fit(s, fix={}).cost == gonio.fit(s).cost


def test_fit_result_save_and_material_load(tmp_path, plastic_csv):
    r = gonio.fit(plastic_csv)
    r.save(tmp_path / "fit.json")
    m = gonio.Material.load(tmp_path / "fit.json")
    assert m.model == "phong" and m.channels == ["R", "G", "B"]
    for name in r.params:
        np.testing.assert_array_equal(m.params[name], r.params[name])
    again = gonio.Material.from_json(m.to_json())
    m.save(tmp_path / "m.json")
    assert (tmp_path / "m.json").read_text() == m.to_json()
    wi = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])
    wo = np.array([[0.0, 0.0, 1.0], [-0.6, 0.0, 0.8]])
    np.testing.assert_array_equal(m.eval(wi, wo), again.eval(wi, wo))


def test_material_eval_is_the_phong_formula():
    m = gonio.Material.load(DATA / "plastic.json")
    doc = json.loads((DATA / "plastic.json").read_text())
    p = doc["params"]
    wi = np.array([[0.0, 0.0, 1.0]])
    fr = m.eval(wi, wi)
    assert fr.shape == (1, 3) and fr.dtype == np.float64
    # At normal incidence and exit the mirror direction is the viewer: the classic f_r is
    # (ka + kd cos_i + ks cos_r^ns) / (pi cos_i) = (ka + kd + ks) / pi (docs/conventions.md).
    assert doc["variant"] == "classic"
    expected = [(p["ka"][c] + p["kd"][c] + p["ks"][c]) / math.pi for c in range(3)]
    np.testing.assert_allclose(fr[0], expected, rtol=1e-12)
    below = m.eval(np.array([[0.0, 0.6, -0.8]]), wi)
    np.testing.assert_array_equal(below, np.zeros((1, 3)))


def test_a_tabulated_material(merl_file):
    m = gonio.Material.load(merl_file)
    assert m.params is None and m.channels == ["R", "G", "B"]
    wi = np.array([[0.0, 0.0, 1.0]])
    assert (m.eval(wi, wi) > 0).all()


def test_synth_is_deterministic_and_noisy_when_asked():
    m = gonio.Material.load(DATA / "plastic.json")
    a = gonio.synth(m, "random:300", noise=0.02, seed=5)
    b = gonio.synth(DATA / "plastic.json", "random:300", noise=0.02, seed=5)
    assert len(a) == 300 and a.sigma is not None
    np.testing.assert_array_equal(a.values, b.values)
    exact = gonio.synth(m, "random:300", seed=5)
    assert exact.sigma is None
    assert not np.array_equal(exact.values, a.values)
    r = gonio.fit(gonio.synth(m, "random:3000"))
    truth = json.loads((DATA / "plastic.json").read_text())["params"]
    np.testing.assert_allclose(r.params["kd"], truth["kd"], rtol=1e-4)


def test_export_takes_every_kind_of_source(tmp_path, plastic_csv):
    r = gonio.fit(plastic_csv)
    m = r.material
    for i, source in enumerate([r, m, gonio.read(plastic_csv), DATA / "plastic.json"]):
        report = gonio.export(source, "mtl", tmp_path / f"m{i}.mtl", name="plastic")
        assert report["format"] == "mtl" and report["files"] == [str(tmp_path / f"m{i}.mtl")]
        assert "newmtl plastic" in (tmp_path / f"m{i}.mtl").read_text()
    folder = tmp_path / "out"
    folder.mkdir()
    report = gonio.export(m, "gltf", folder)
    assert report["files"][0].startswith(str(folder))
    report = gonio.export(m, "mtl", tmp_path / "s.mtl", obj=tmp_path / "s.obj")
    assert (tmp_path / "s.obj").exists() and len(report["files"]) == 2


def test_render_gives_linear_radiance():
    m = gonio.Material.load(DATA / "plastic.json")
    img = gonio.render(m, width=48, height=32)
    assert img.shape == (32, 48, 3) and img.dtype == np.float32
    assert img.max() > 0.1 and img[0, 0].sum() == 0  # the corner is background
    again = gonio.render(DATA / "plastic.json", width=48, height=32)
    np.testing.assert_array_equal(img, again)
    box = gonio.render(m, mesh="box", shading="flat", width=32, height=32, shadows=False)
    assert box.shape == (32, 32, 3)
    lit = gonio.render(m, width=32, height=32, lights=["dir:0,0,1,2"], ambient=0, yaw=10, pitch=5)
    assert lit.max() > 0


def runs_beside(call):
    """Whether another Python thread runs in the middle of `call` (the GIL is released)."""
    import threading
    import time

    seen, stop = [], threading.Event()

    def tick():
        while not stop.is_set():
            seen.append(time.perf_counter())
            time.sleep(0.0005)

    t = threading.Thread(target=tick)
    t.start()
    time.sleep(0.01)
    start = time.perf_counter()
    call()
    end = time.perf_counter()
    stop.set()
    t.join()
    quarter = (end - start) / 4
    return any(start + quarter < s < end - quarter for s in seen)


def test_the_gil_is_released_in_fits_exports_renders_and_syntheses(tmp_path):
    m = gonio.Material.load(DATA / "plastic.json")
    big = gonio.synth(m, "random:200000", noise=0.01)
    assert runs_beside(lambda: gonio.fit(big, threads=1))
    assert runs_beside(lambda: gonio.render(m, width=256, height=256, threads=1))
    assert runs_beside(lambda: gonio.synth(m, "random:400000"))
    assert runs_beside(lambda: gonio.export(m, "merl", tmp_path / "m.binary"))


def test_the_stubs_name_what_the_module_has():
    import ast

    stubs = ast.parse((pathlib.Path(gonio.__file__).parent / "_gonio.pyi").read_text())
    names = {n.name for n in stubs.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    names |= {t.id for n in stubs.body if isinstance(n, ast.AnnAssign) for t in [n.target]}
    public = {n for n in dir(gonio._gonio) if not n.startswith("_")} | {"__version__"}
    assert names == public
    for cls in stubs.body:
        if isinstance(cls, ast.ClassDef) and cls.name in ("Samples", "Material", "FitResult"):
            members = {n.name for n in cls.body if isinstance(n, ast.FunctionDef)}
            runtime = {n for n in vars(getattr(gonio, cls.name)) if not n.startswith("_")}
            assert runtime <= members, runtime - members
