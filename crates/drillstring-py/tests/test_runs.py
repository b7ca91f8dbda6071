"""modes, simulate, monte_carlo and map give the program's numbers, bit for bit."""

import math

import numpy as np
import pytest

import drillstring as ds
from conftest import SHORT_ENSEMBLE, SHORT_SIMULATION

pq = pytest.importorskip("pyarrow.parquet", reason="reading the program's Parquet files needs pyarrow")

# Wall times differ between any two runs; everything else is the same number.
TIMES = {"wall_time_s", "sample_loop_wall_time_s", "sample_steps_per_s"}


def plain(value):
    """A summary as its JSON form: tuples as lists, NaN as None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items() if k not in TIMES}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def assert_same_bits(python, program, name):
    """Equal bit for bit (NaN included), not within a tolerance."""
    a, b = np.asarray(python), np.asarray(program)
    assert a.shape == b.shape, name
    if a.dtype.kind == "f":
        assert a.dtype == b.dtype == np.float64, name
        assert np.array_equal(a.view(np.int64), b.view(np.int64)), name
    else:
        assert list(a) == list(b), name


def parquet(path):
    return pq.read_table(path).to_pydict()


def test_modes_are_the_programs_modes_json(cli_json):
    modes = ds.modes(ds.Case.default())
    program = cli_json("modes")
    assert program.pop("status") == "complete"
    assert plain(modes.summary) == program
    table = modes.table
    assert list(table["frequency_hz"]) == [m["frequency_hz"] for m in program["modes"]]
    assert table["type"] == [m["type"] for m in program["modes"]]
    # Section 5 of the specification: the first flexible modes of Table 3.2 (Hz, type).
    assert [round(f, 2) for f in table["frequency_hz"][:4]] == [0.20, 0.78, 0.78, 1.46]
    assert table["type"][:4] == ["torsional", "torsional", "axial", "torsional"]
    assert modes.neutral_point_m == program["neutral_point_m"]


def test_simulate_at_100_kn_is_the_programs_run(cli, cli_json, tmp_path):
    case = ds.Case.default()
    run = ds.simulate(case)
    program = cli_json("simulate", "--out", tmp_path / "sim")
    assert program.pop("status") == "complete"
    assert plain(run.summary) == plain(program)
    # Section 5 of the specification: S_ss ≈ 112 % at 100 kN, the bit never reverses axially.
    assert run.summary["stick_slip_severity_pct"] == pytest.approx(112.27, abs=0.005)
    assert run.summary["bit_reversed_axially"] is False
    columns = parquet(tmp_path / "sim/timeseries.parquet")
    assert list(run.timeseries) == list(columns)
    for name, values in run.timeseries.items():
        assert_same_bits(values, columns[name], name)


def test_simulate_returns_frames_and_spectra():
    run = ds.simulate(ds.Case.from_toml(SHORT_SIMULATION))
    t = run.timeseries["t_s"]
    assert t.dtype == np.float64 and t.flags["C_CONTIGUOUS"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(120.0)
    spectra = run.spectra()
    f, p = spectra["frequency_hz"], spectra["bit_speed_psd_rad2_s2_per_hz"]
    # The stick-slip cycle dominates the bit-speed spectrum (≈ 0.17 Hz at 100 kN).
    assert f[np.argmax(p[1:]) + 1] == pytest.approx(run.summary["dominant_frequency_hz"], abs=0.02)


def test_results_become_polars_and_pandas_frames():
    run = ds.simulate(ds.Case.from_toml(SHORT_SIMULATION))
    t = run.timeseries["t_s"]
    pl = pytest.importorskip("polars")
    frame = run.to_polars()
    assert isinstance(frame, pl.DataFrame) and frame.height == len(t)
    pd = pytest.importorskip("pandas")
    assert isinstance(run.to_pandas(), pd.DataFrame)


@pytest.fixture(scope="module")
def ensemble_case(tmp_path_factory):
    path = tmp_path_factory.mktemp("mc") / "case.toml"
    path.write_text(SHORT_ENSEMBLE)
    return path


@pytest.mark.parametrize("process", ["ou", "cp"])
def test_monte_carlo_is_the_programs_mc_sample_by_sample(cli, cli_json, ensemble_case, tmp_path, process):
    case = ds.Case.load(ensemble_case)
    mc = ds.monte_carlo(case, process=process, samples=64, seed=3)
    out = tmp_path / "mc"
    program = cli_json("mc", ensemble_case, "--process", process, "--samples", 64, "--seed", 3, "--quiet", "--out", out)
    assert plain(mc.summary) == plain(program[process])
    rows = parquet(out / "samples.parquet")
    assert set(rows.pop("process")) == {process}
    assert list(mc.samples) == list(rows)
    for name, values in mc.samples.items():
        assert_same_bits(values, rows[name], name)
    envelopes = parquet(out / "envelopes.parquet")
    envelopes.pop("process")
    assert list(mc.envelopes) == list(envelopes)
    for name, values in mc.envelopes.items():
        assert_same_bits(values, envelopes[name], name)


def test_monte_carlo_gives_the_same_numbers_on_one_and_two_threads(ensemble_case):
    case = ds.Case.load(ensemble_case)
    one = ds.monte_carlo(case, samples=40, seed=5, threads=1)
    two = ds.monte_carlo(case, samples=40, seed=5, threads=2)
    assert plain(one.summary) == plain(two.summary)
    for name, values in one.samples.items():
        assert_same_bits(values, two.samples[name], name)
    # The ECDF of Fig 4.30 is the sorted S_ss of the completed samples.
    severity = one.samples["stick_slip_severity_pct"]
    assert_same_bits(one.ecdf["stick_slip_severity_pct"], np.sort(severity), "ecdf")
    assert one.ecdf["probability"][-1] == 1.0


def test_monte_carlo_reports_progress_to_a_callable(ensemble_case):
    seen = []
    ds.monte_carlo(ds.Case.load(ensemble_case), samples=48, threads=1, progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1] == (48, 48)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_monte_carlo_draws_a_tqdm_bar(ensemble_case, capsys):
    pytest.importorskip("tqdm")
    mc = ds.monte_carlo(ds.Case.load(ensemble_case), samples=32, threads=1, progress=True)
    assert mc.summary["samples"] == 32
    assert "32/32" in capsys.readouterr().err


def test_monte_carlo_rejects_bad_arguments(ensemble_case):
    case = ds.Case.load(ensemble_case)
    with pytest.raises(ValueError, match='process "xx"'):
        ds.monte_carlo(case, process="xx", samples=8)
    with pytest.raises(ValueError, match="stochastic.samples"):
        ds.monte_carlo(case, samples=0)
    with pytest.raises(ValueError, match="threads"):
        ds.monte_carlo(case, samples=8, threads=0)
    with pytest.raises(ValueError, match="progress"):
        ds.monte_carlo(case, samples=8, progress="yes")


def test_map_is_the_programs_map(cli, tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(SHORT_SIMULATION)
    grid = ds.map(ds.Case.load(path), wob=[60, "100 kN"], rpm=[95.5])
    cli("map", path, "--wob", "60,100", "--rpm", "95.5", "--quiet", "--out", tmp_path / "map")
    program = parquet(tmp_path / "map/map.parquet")
    # The program's columns, and the stuck fraction and solver steps besides.
    assert set(program) <= set(grid.table)
    for name, values in program.items():
        assert_same_bits(grid.table[name], values, name)
    assert grid.severity.shape == (1, 2)
    # Onset of stick-slip between 68 and 70 kN (Section 5): none at 60 kN, severe at 100 kN.
    assert grid.severity[0, 0] < 10 < 50 < grid.severity[0, 1]


def test_sweep_is_the_programs_sweep(cli, tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(SHORT_SIMULATION)
    swept = ds.sweep(ds.Case.load(path), {"damping.alpha": [0.1, 0.4], "operation.weight_on_bit": ["100 kN"]})
    cli("sweep", path, "--set", "damping.alpha=0.1,0.4", "--set", "operation.weight_on_bit=100 kN", "--quiet", "--out", tmp_path / "sweep")
    program = parquet(tmp_path / "sweep/sweep.parquet")
    assert set(program) <= set(swept.table)
    for name, values in program.items():
        assert_same_bits(swept.table[name], values, name)
    assert swept.table["damping.alpha"] == ["0.1", "0.4"]


def test_sweep_rejects_what_the_program_rejects():
    with pytest.raises(ValueError, match="damping.alpa"):
        ds.sweep(ds.Case.default(), {"damping.alpa": [0.1]})
    with pytest.raises(ValueError, match="must be a list"):
        ds.sweep(ds.Case.default(), {"damping.alpha": 0.1})


def test_stability_finds_the_onset_of_stick_slip_between_68_and_70_kn():
    # Section 5 of the specification: at 95.5 RPM the onset lies between 68 and 70 kN; it is
    # the Hopf crossing of the first torsional mode (≈ 0.196 Hz, Table 3.2), at 120 RPM too.
    result = ds.stability(ds.Case.default(), rpm=[95.5, "120 rpm"])
    table = result.table
    assert list(table["rpm"]) == [95.5, 120.0]
    assert 68.0 <= table["onset_wob_kn"][0] <= 70.0, table["onset_wob_kn"]
    assert np.isfinite(table["onset_wob_kn"][1])
    assert all(0.19 <= f <= 0.20 for f in table["onset_frequency_hz"])
    assert list(table["onset_mode"]) == [1, 1]
    onset = result.scans[0]["scan"]["crossings"][0]
    assert onset["direction"] == "destabilizing" and onset["hopf"] is True
    assert onset["at"] == table["onset_wob_kn"][0] * 1e3


def test_stability_is_the_programs_stability(cli_json):
    result = ds.stability(ds.Case.default(), rpm=[60, 95.5])
    program = cli_json("stability", "--rpm", "60,95.5")
    # The program reports Ω converted back from rad/s; both scan the same Ω = rpm·π/30.
    assert [s["fixed_value"] for s in program["scans"]] == pytest.approx(list(result.table["rpm"]), rel=1e-15)
    assert [s["onset"] for s in program["scans"]] == list(result.table["onset_wob_kn"])
    assert [s["onset_frequency_hz"] for s in program["scans"]] == list(result.table["onset_frequency_hz"])
    assert [len(s["hidden_instabilities"]) for s in program["scans"]] == list(result.table["hidden_instabilities"])


def test_stability_rejects_an_empty_or_negative_speed():
    with pytest.raises(ValueError, match="rpm"):
        ds.stability(ds.Case.default(), rpm=[])
    with pytest.raises(ValueError, match="rpm"):
        ds.stability(ds.Case.default(), rpm=[-5])
