# The FIT.json of every model of the family (gonio fit --model NAME -o FIT.json) loads in Python
# with gonio.Material.load: its model, channels and parameters as the file holds them, and it
# evaluates as the fitted model (gonio.fit(..., model=NAME).material) does.
import json

import numpy as np
import pytest

import gonio
from conftest import run_cli

MODELS = ["phong", "phong-normalized", "blinn-phong", "ggx", "gltf", "mitsuba3", "pbrt", "mtl"]


@pytest.mark.parametrize("model", MODELS)
def test_the_fit_json_of_every_model_loads_and_evaluates(tmp_path, plastic_csv, model):
    path = tmp_path / f"{model}.fit.json"
    fix = ["--fix", "ka=0"] if model == "phong" else []
    run_cli("fit", plastic_csv, "--model", model, *fix, "-o", path)
    doc = json.loads(path.read_text())
    m = gonio.Material.load(path)
    assert m.model == doc["model"]
    assert m.channels == ["R", "G", "B"]
    for name, value in doc["params"].items():
        np.testing.assert_array_equal(m.params[name], np.asarray(value, dtype=float))
    wi = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.3, 0.4, np.sqrt(0.75)]])
    wo = np.array([[0.0, 0.0, 1.0], [-0.6, 0.0, 0.8], [0.0, -0.5, np.sqrt(0.75)]])
    f = m.eval(wi, wo)
    assert f.shape == (3, 3) and np.all(np.isfinite(f)) and f.max() > 0
    fitted = gonio.fit(plastic_csv, model=model, fix={"ka": 0.0} if model == "phong" else None)
    np.testing.assert_allclose(fitted.material.eval(wi, wo), f, rtol=1e-6)
    again = gonio.Material.from_json(m.to_json())
    np.testing.assert_array_equal(again.eval(wi, wo), f)
