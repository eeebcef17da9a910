#!/usr/bin/env python3
"""The Python module's overhead, measured in one run (docs/library.md "Speed").

    PYTHONPATH=build/release/python python3 python/bench/bench_python.py [--cli build/release/src/cli/gonio]

1. gonio.fit of 1,458,000 x 3 samples (the benchmark's size: classic Phong, 1 % noise) against
   the same fit_phong call timed inside C++ (target: the Python call costs at most 5 % more).
2. gonio.read of a whole MERL table (90 x 90 x 180 cells) into NumPy arrays (the views of every
   column) against `gonio info` on the same file (target: at most 10 % slower).
Other processes share the cores: each figure is the best of several runs.
"""
import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import gonio

N = 1_458_000
TRUTH = {"model": "phong", "variant": "classic",
         "channels": [{"name": "R", "wavelength_nm": 630}, {"name": "G", "wavelength_nm": 532},
                      {"name": "B", "wavelength_nm": 465}],
         "params": {"ka": [0.01, 0.02, 0.015], "kd": [0.5, 0.3, 0.2], "ks": [0.4, 0.35, 0.3],
                    "ns": 60.0}}


def best_of(repeat, work):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    here = pathlib.Path(__file__).resolve().parents[2]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cli", default=str(here / "build" / "release" / "src" / "cli" / "gonio"))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--samples", type=int, default=N)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (other processes share the cores: the best run is the figure)")

    material = gonio.Material.from_json(json.dumps(TRUTH))
    data = gonio.synth(material, f"random:{args.samples}", noise=0.01, seed=1)
    print(f"data: {len(data)} samples x {len(data.channels)} channels")
    # Interleaved, so that both see the same load.
    cpp_runs, python_runs = [], []
    for _ in range(args.repeat):
        cpp_runs += gonio._gonio._fit_seconds_in_cpp(data, 1)
        python_runs.append(best_of(1, lambda: gonio.fit(data)))
    cpp, python = min(cpp_runs), min(python_runs)
    fit_ratio = python / cpp
    print(f"fit: C++ {1e3 * cpp:.1f} ms, Python {1e3 * python:.1f} ms: {fit_ratio:.3f} x "
          f"(target <= 1.05)")

    with tempfile.TemporaryDirectory() as tmp:
        merl = pathlib.Path(tmp) / "table.binary"
        material.save(pathlib.Path(tmp) / "truth.json")
        subprocess.run([args.cli, "export", str(pathlib.Path(tmp) / "truth.json"), "--to", "merl",
                        "-o", str(merl)], check=True, capture_output=True)

        def read_into_numpy():
            s = gonio.read(merl)
            arrays = [s.theta_i_rad, s.phi_i_rad, s.theta_o_rad, s.phi_o_rad]
            arrays += [s.channel_values(c) for c in range(len(s.channels))]
            return arrays

        def info():
            subprocess.run([args.cli, "info", str(merl)], check=True, capture_output=True)

        read_into_numpy()  # the file in the page cache for both
        numpy_runs, info_runs = [], []
        for _ in range(args.repeat):
            numpy_runs.append(best_of(1, read_into_numpy))
            info_runs.append(best_of(1, info))
        numpy_read, cli_info = min(numpy_runs), min(info_runs)
    read_ratio = numpy_read / cli_info
    print(f"MERL table: gonio info {1e3 * cli_info:.1f} ms, gonio.read into NumPy "
          f"{1e3 * numpy_read:.1f} ms: {read_ratio:.3f} x (target <= 1.10)")
    ok = fit_ratio <= 1.05 and read_ratio <= 1.10
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
