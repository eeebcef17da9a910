# Every exception the module raises: ValueError for bad arguments (naming them), FileNotFoundError
# and OSError for the file system, gonio.FormatError for files gonio cannot read, gonio.DeviceError
# for device failures; nothing crashes the interpreter.
import numpy as np
import pytest

import gonio
from conftest import DATA


def test_the_exception_classes():
    assert issubclass(gonio.FormatError, ValueError)
    assert issubclass(gonio.DeviceError, RuntimeError)
    assert issubclass(gonio.Error, RuntimeError)


def test_an_unknown_model_names_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown model 'cook-torrance' \(known: .*ggx"):
        gonio.fit(DATA / "plastic.csv", model="cook-torrance")


@pytest.mark.parametrize("options,message", [
    ({"max_theta": 95}, "max_theta"),
    ({"loss": "square"}, "loss"),
    ({"variant": "modified"}, "variant|modified"),
    ({"robust": "huber"}, "robust"),
    ({"ns": "both"}, "ns must be shared or per-channel"),
    ({"ns_range": (5.0, 1.0)}, "ns_range"),
    ({"threads": -1}, "threads"),
    ({"fix": {"nu": 10.0}}, "fixed|nu"),
    ({"fix": {"ns": -5.0}}, "fixed|ns"),
    ({"model": "ggx", "robust": "huber:1"}, "robust"),
    ({"model": "gltf", "loss": "log"}, "loss"),
])
def test_bad_fit_options(options, message):
    with pytest.raises(ValueError, match=message):
        gonio.fit(DATA / "plastic.csv", **options)


def test_bad_options_elsewhere(tmp_path):
    m = gonio.Material.load(DATA / "plastic.json")
    with pytest.raises(ValueError, match="format"):
        gonio.export(m, "obj", tmp_path / "x.obj")
    with pytest.raises(ValueError, match="material_name"):
        gonio.export(m, "mtl", tmp_path / "x.mtl", name="two words")
    with pytest.raises(ValueError, match="shading"):
        gonio.render(m, shading="wireframe", width=16, height=16)
    with pytest.raises(ValueError, match="width"):
        gonio.render(m, width=0, height=16)
    with pytest.raises(ValueError):
        gonio.synth(m, "nonsense:5")
    with pytest.raises(ValueError, match="noise"):
        gonio.synth(m, "random:10", noise=-1)
    with pytest.raises(ValueError, match="cannot write"):
        gonio.read(DATA / "plastic.csv").save(tmp_path / "x.txt")
    with pytest.raises(ValueError, match="progress"):
        gonio.acquire("sim", "random:5", tmp_path / "s", progress=3)
    with pytest.raises(ValueError, match="seed|noise"):
        gonio.acquire("sim:noise=-4", "random:5", tmp_path / "s")
    with pytest.raises(ValueError, match="must be gonio.Samples or a path"):
        gonio.fit(42)


@pytest.mark.parametrize("bad,needed", [
    (np.zeros(10, dtype=np.float32), "theta_i must be a float64 NumPy array of shape \\(n,\\), got dtype float32"),
    (np.zeros((10, 1)), "theta_i must be a float64 NumPy array of shape \\(n,\\)"),
    ([0.0] * 10, "theta_i must be a float64 NumPy array"),
])
def test_samples_refuses_wrong_arrays_naming_them(bad, needed):
    z = np.zeros(10)
    with pytest.raises(ValueError, match=needed):
        gonio.Samples(bad, z, z, z, np.ones((10, 3)))


def test_samples_checks_every_array_against_the_first():
    z = np.zeros(10)
    with pytest.raises(ValueError, match=r"phi_o must be a float64 NumPy array of shape \(10,\)"):
        gonio.Samples(z, z, z, np.zeros(9), np.ones((10, 3)))
    with pytest.raises(ValueError, match=r"values must be .* shape \(10, channels\)"):
        gonio.Samples(z, z, z, z, np.ones((9, 3)))
    with pytest.raises(ValueError, match=r"sigma must be .* shape \(10, 3\)"):
        gonio.Samples(z, z, z, z, np.ones((10, 3)), sigma=np.ones((10, 2)))
    with pytest.raises(ValueError, match="channels must name 3"):
        gonio.Samples(z, z, z, z, np.ones((10, 3)), channels=["R"])


def test_eval_refuses_wrong_directions_naming_them():
    m = gonio.Material.load(DATA / "plastic.json")
    good = np.array([[0.0, 0.0, 1.0]] * 4)
    with pytest.raises(ValueError, match=r"wi must be a float64 NumPy array of shape \(n, 3\)"):
        m.eval(good[:, :2], good)
    with pytest.raises(ValueError, match=r"wo must be a float64 NumPy array of shape \(4, 3\)"):
        m.eval(good, good[:3])
    with pytest.raises(ValueError, match="dtype int64"):
        m.eval(good.astype(np.int64), good)


def test_missing_files(tmp_path):
    missing = tmp_path / "nothing.csv"
    for call in (lambda: gonio.read(missing), lambda: gonio.fit(missing),
                 lambda: gonio.Material.load(tmp_path / "nothing.json"),
                 lambda: gonio.export(tmp_path / "nothing.json", "mtl", tmp_path / "x.mtl"),
                 lambda: gonio.render(tmp_path / "nothing.json"),
                 lambda: gonio.acquire("sim", None, tmp_path / "no-session", resume=True)):
        with pytest.raises(FileNotFoundError) as e:
            call()
        assert e.value.filename and "nothing" in e.value.filename or "no-session" in e.value.filename
    m = gonio.Material.load(DATA / "plastic.json")
    with pytest.raises(FileNotFoundError):
        gonio.export(m, "mtl", tmp_path / "no" / "folder" / "x.mtl")


def test_other_file_system_failures(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    s = gonio.read(DATA / "plastic.csv")
    with pytest.raises(OSError) as e:
        s.save(blocker / "inside.csv")  # a file is not a folder, even for root
    assert not isinstance(e.value, (ValueError, FileNotFoundError))
    with pytest.raises(OSError):
        gonio.fit(DATA / "plastic.csv").save(blocker / "fit.json")


def test_files_gonio_cannot_read(tmp_path, merl_file):
    garbage = tmp_path / "garbage.csv"
    garbage.write_text("this is not\na sample file\n")
    with pytest.raises(gonio.FormatError, match="garbage.csv"):
        gonio.read(garbage)
    truncated = tmp_path / "cut.binary"
    truncated.write_bytes(merl_file.read_bytes()[:100000])
    with pytest.raises(gonio.FormatError, match="cut.binary") as e:
        gonio.read(truncated)
    assert isinstance(e.value, ValueError)
    bad_json = tmp_path / "bad.json"
    bad_json.write_text('{"model": "phong", "params": {"kd": [-1]}}')
    with pytest.raises(gonio.FormatError, match="bad.json"):
        gonio.Material.load(bad_json)
    with pytest.raises(gonio.FormatError):
        gonio.Material.from_json("{not json")
    (tmp_path / "folder").mkdir()
    with pytest.raises(gonio.FormatError, match="not a gonio session"):
        gonio.read(tmp_path / "folder")


def test_a_device_failure(tmp_path):
    with pytest.raises(gonio.DeviceError, match="axis omega") as e:
        gonio.acquire("sim:faults=stall:omega@10", "random:100", tmp_path / "s")
    assert "resume" in str(e.value)


def test_a_session_that_exists_is_not_overwritten(tmp_path):
    gonio.acquire("sim", "random:20", tmp_path / "s", pack=False)
    with pytest.raises(ValueError, match="already holds a session"):
        gonio.acquire("sim", "random:20", tmp_path / "s")
