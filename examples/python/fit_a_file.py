#!/usr/bin/env python3
"""Read a measured BRDF file (MERL .binary, ALTA, CSV, gonio store) and fit the Phong model.

    python3 fit_a_file.py DATA [OUT_FOLDER]

Prints the fitted parameters with their uncertainties, writes OUT_FOLDER/fit.json (the same
FIT.json `gonio fit -o` writes) and a Mitsuba 3 material made from the fit.
"""
import pathlib
import sys

import gonio


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    data = pathlib.Path(sys.argv[1])
    out = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else ".")
    out.mkdir(parents=True, exist_ok=True)

    samples = gonio.read(data)
    for note in samples.notes:
        print("note:", note)
    print(f"{data.name}: {len(samples)} samples, channels {', '.join(samples.channels)}")

    result = gonio.fit(samples)
    for name, value in result.params.items():
        sigma = result.stddev[name]
        print(f"  {name:3s} = {value}  +- {sigma}")
    print(f"  cost {result.cost:.6g}, converged {result.converged}, "
          f"median relative error {result.goodness['overall']['median_rel_error']:.3%}")
    for warning in result.warnings:
        print("warning:", warning)

    result.save(out / "fit.json")
    report = gonio.export(result, "mitsuba3", out / "material.xml", name=data.stem.replace(" ", "_"))
    print("wrote", out / "fit.json", "and", ", ".join(report["files"]))


if __name__ == "__main__":
    main()
