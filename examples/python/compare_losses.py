#!/usr/bin/env python3
"""Fit one data file with each loss and plot the fits against the data (matplotlib, no display).

    python3 compare_losses.py DATA [PLOT.png]

The linear loss weights bright samples most, log and cbrt weigh relative errors; the table shows
how each one's parameters and goodness differ, and the plot an in-plane slice at 30 degrees.
"""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")  # files only; works without a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import gonio  # noqa: E402

LOSSES = ["linear", "log", "cbrt"]


def in_plane(theta_i_deg, theta_o_deg):
    """Unit directions in the plane of incidence: light at theta_i, viewer at theta_o opposite."""
    ti, to = np.radians(theta_i_deg), np.radians(theta_o_deg)
    wi = np.stack([np.sin(ti), np.zeros_like(ti), np.cos(ti)], axis=1)
    wo = np.stack([-np.sin(to), np.zeros_like(to), np.cos(to)], axis=1)
    return wi, wo


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    data = pathlib.Path(sys.argv[1])
    plot = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else "losses.png")
    samples = gonio.read(data)

    fits = {loss: gonio.fit(samples, loss=loss) for loss in LOSSES}
    print(f"{'loss':8s} {'kd':>30s} {'ks':>30s} {'ns':>8s} {'median rel':>10s}")
    for loss, r in fits.items():
        kd = np.array2string(r.params["kd"], precision=4)
        ks = np.array2string(r.params["ks"], precision=4)
        ns = np.array2string(r.params["ns"], precision=2)
        print(f"{loss:8s} {kd:>30s} {ks:>30s} {ns:>8s} "
              f"{r.goodness['overall']['median_rel_error']:10.3%}")

    # The measured samples near the plane of incidence at theta_i ~ 30 degrees, against each fit.
    dphi = np.abs(((samples.phi_o - samples.phi_i) % 360) - 180)
    near = (np.abs(samples.theta_i - 30) < 5) & (dphi < 10)
    theta_o = np.linspace(0, 85, 200)
    wi, wo = in_plane(np.full_like(theta_o, 30.0), theta_o)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.scatter(samples.theta_o[near], samples.values[near, 0], s=8, c="k", label="data (channel 1)")
    for loss, r in fits.items():
        ax.plot(theta_o, r.material.eval(wi, wo)[:, 0], label=f"fit, {loss} loss")
    ax.set_xlabel("theta_o (degrees), theta_i = 30")
    ax.set_ylabel("f_r (1/sr)")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(plot, dpi=100)
    print("wrote", plot)


if __name__ == "__main__":
    main()
