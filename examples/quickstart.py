"""drillstring from Python: the bit-speed spectra of Fig 3.21 and the S_ss ECDFs of Fig 4.30.

    pip install ./crates/drillstring-py matplotlib
    python examples/quickstart.py [--samples 1000] [--out quickstart-figures]

The same steps, cell by cell, are in examples/quickstart.ipynb.
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import drillstring as ds

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--samples", type=int, default=1000, help="samples per ensemble (the dissertation's 1000)")
parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("quickstart-figures"))
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

# The dissertation's case study (Table 3.1) at Ω = 95.5 RPM; W̄ob set with a unit string.
case = ds.Case.default()
print(case)
modes = ds.modes(case)
print("first flexible modes, Hz:", np.round(modes.table["frequency_hz"][:5], 3))

# Fig 3.21: bit-speed spectra of the deterministic runs at 65 kN (no stick-slip) and 100 kN.
fig, (history, spectrum) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
for wob, color in [("65 kN", "tab:blue"), ("100 kN", "tab:red")]:
    run = ds.simulate(case.with_(**{"operation.weight_on_bit": wob}))
    s = run.summary
    print(f"W̄ob = {wob}: S_ss = {s['stick_slip_severity_pct']:.2f} %, dominant frequency {s['dominant_frequency_hz']:.3f} Hz")
    ts = run.timeseries
    late = ts["t_s"] >= s["window_end_s"] - 30.0
    history.plot(ts["t_s"][late], ts["bit_speed_rad_s"][late], color=color, lw=1, label=f"W̄ob = {wob}")
    psd = run.spectra()
    spectrum.semilogy(psd["frequency_hz"], psd["bit_speed_psd_rad2_s2_per_hz"], color=color, lw=1, label=f"W̄ob = {wob}")
history.axhline(s["top_speed_rad_s"], color="0.5", lw=0.8, ls=":", zorder=3, label="top speed Ω")
history.set(xlabel="time t (s)", ylabel="bit speed (rad/s)", title="Bit speed, last 30 s")
spectrum.set(xlabel="frequency (Hz)", ylabel="PSD of bit speed ((rad/s)²/Hz)", xlim=(0, 2), ylim=(1e-12, None), title="Bit-speed spectrum (Fig 3.21)")
for ax in (history, spectrum):
    ax.legend(fontsize=9)
    ax.grid(alpha=0.3)
fig.savefig(args.out / "fig_3_21_bit_speed_spectra.png", dpi=150)

# Fig 4.30: ECDFs of S_ss of the O-U and CP ensembles at 100 kN, with the deterministic value.
fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
for process, color in [("ou", "tab:blue"), ("cp", "tab:orange")]:
    mc = ds.monte_carlo(case, process=process, samples=args.samples, seed=1)
    stats = mc.summary["stick_slip_severity_pct"]
    print(f"{process}: mean S_ss {stats['mean']:.2f} %, std {stats['std']:.2f} %, {mc.summary['samples']} samples")
    ecdf = mc.ecdf
    ax.step(ecdf["stick_slip_severity_pct"], ecdf["probability"], where="post", color=color, label=process.upper())
ax.axvline(mc.summary["deterministic_stick_slip_severity_pct"], color="k", ls="--", lw=1, label="deterministic")
ax.set(xlabel="stick-slip severity S_ss (%)", ylabel="empirical CDF", ylim=(0, 1.02), title=f"ECDF of S_ss, W̄ob = 100 kN (Fig 4.30), {args.samples} samples")
ax.legend()
ax.grid(alpha=0.3)
fig.savefig(args.out / "fig_4_30_severity_ecdf.png", dpi=150)
print(f"figures in {args.out}/")
