"""Coupled axial-torsional drill-string vibration (stick-slip), deterministic and stochastic.

The engine is drillstring's Rust library: the same numbers as the `drillstring` program for the
same case and seed. Long calls release the GIL and stop with KeyboardInterrupt on Ctrl-C.
Bad input raises ValueError with the program's message; a run that failed raises
SimulationError.
"""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

Columns = Dict[str, Union[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.bool_], List[str]]]
"""Named columns with SI units in their names, one numpy array each (strings as a list)."""

Progress = Union[None, bool, Callable[[float, float], Any]]
"""None or False (silent), True (a tqdm bar) or a callable progress(done, total)."""

class SimulationError(RuntimeError):
    """A run that failed (the integration diverged or could not continue), as opposed to bad
    input, which raises ValueError."""

class Case:
    """A drill-string case: the case file merged over the default case (the dissertation's case
    study) and validated exactly as the program validates it. Immutable: `with_` returns a new
    case. Pickles as its case file."""

    @staticmethod
    def default() -> "Case":
        """The default case: the dissertation's case study (Table 3.1, Sections 3.6 and 4.3)."""
    @staticmethod
    def from_toml(text: str) -> "Case":
        """A case from case-file text (TOML) merged over the default case."""
    @staticmethod
    def load(path: Union[str, "PathLike[str]"]) -> "Case":
        """A case from a case file merged over the default case."""
    def to_toml(self) -> str:
        """The complete case file (every key); `Case.from_toml` reads it back to the same case."""
    def with_(self, **keys: Union[float, int, str, bool]) -> "Case":
        """A copy with the given case-file keys set, e.g.
        `case.with_(**{"operation.weight_on_bit": "68 kN", "damping.alpha": 0.4})`.

        Keys are the case file's dotted keys (`string.section[1].elements` is 0-based;
        `bit_rock.tucker_wang.b1`..`b5` are accepted); values are numbers in SI units, strings
        with a unit ("95.5 rpm"), booleans or names. A bad key, unit or out-of-range value
        raises ValueError naming the key."""
    def __eq__(self, other: object) -> bool: ...

class Modes:
    """The modal analysis of a case (Section 3.6.2): Table 3.2 and the neutral point."""

    @property
    def table(self) -> Columns:
        """Table 3.2: `index`, `type` ("torsional"/"axial"), `frequency_hz`, `damping_ratio`
        (Eq 3.41), `in_reduced_model`."""
    @property
    def summary(self) -> Dict[str, Any]:
        """What `drillstring modes --json` prints, without its status."""
    @property
    def neutral_point_m(self) -> float:
        """Distance above the bit where the prestressed string turns from tension to
        compression, m."""
    def to_polars(self) -> Any:
        """The table as a polars DataFrame (needs polars)."""
    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame (needs pandas)."""

class Simulation:
    """One deterministic run (Section 3.6): its summary and time series."""

    @property
    def summary(self) -> Dict[str, Any]:
        """The keys of `summary.json` of `drillstring simulate`, without its status: S_ss
        (`stick_slip_severity_pct`, Eq 3.44), dominant frequency, ROP, extreme bit speeds, stuck
        fraction, window, operating point, solver statistics, warnings, wall time."""
    @property
    def timeseries(self) -> Columns:
        """The columns of `timeseries.parquet`: `t_s`, top and bit angle and speed, twist, bit
        axial displacement and speed, TOB, WOB, depth of cut, top torque."""
    def spectra(self) -> Columns:
        """Welch PSDs over the steady-state window (Figs 3.21, 3.31): `frequency_hz`,
        `bit_speed_psd_rad2_s2_per_hz`, `bit_axial_speed_psd_m2_s2_per_hz`."""
    def to_polars(self) -> Any:
        """The time series as a polars DataFrame (needs polars)."""
    def to_pandas(self) -> Any:
        """The time series as a pandas DataFrame (needs pandas)."""

class MonteCarlo:
    """A Monte Carlo ensemble of one process (Section 4.3)."""

    @property
    def summary(self) -> Dict[str, Any]:
        """The process's entry of `summary.json` of `drillstring mc`."""
    @property
    def samples(self) -> Columns:
        """The per-sample table of `samples.parquet` without `process`: `index`,
        `stick_slip_severity_pct`, `status`, `failure_time_s`, extreme speeds, the bit-speed
        energy, the initial H."""
    @property
    def envelopes(self) -> Columns:
        """The envelopes of `envelopes.parquet` without `process`: `t_s`, the deterministic bit
        speed, and mean/std/q025/q975 of bit speed, bit axial speed, TOB and A4."""
    @property
    def ecdf(self) -> Columns:
        """The ECDF of S_ss over the completed samples (Fig 4.30): `stick_slip_severity_pct`
        (sorted) and `probability`."""
    def to_polars(self) -> Any:
        """The per-sample table as a polars DataFrame (needs polars)."""
    def to_pandas(self) -> Any:
        """The per-sample table as a pandas DataFrame (needs pandas)."""

class StabilityMap:
    """S_ss over a WOB x Ω grid (Figs 3.32/3.33), or an ensemble at every point (Fig 4.31)."""

    @property
    def table(self) -> Columns:
        """One row per point, WOB-major: `wob_kn`, `rpm`, the point's scalars (the columns of
        `map.parquet`) and `status`."""
    @property
    def severity(self) -> npt.NDArray[np.float64]:
        """S_ss (%; the ensemble mean for a stochastic map), rows Ω (`rpm`), columns WOB
        (`wob_kn`): `contourf(wob_kn, rpm, severity)`."""
    @property
    def wob_kn(self) -> List[float]:
        """The WOB grid, kN."""
    @property
    def rpm(self) -> List[float]:
        """The Ω grid, RPM."""
    def to_polars(self) -> Any:
        """The table as a polars DataFrame (needs polars)."""
    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame (needs pandas)."""

class Stability:
    """Linear stability of steady drilling: per top speed, a scan of W̄ob with every crossing of
    the imaginary axis and the onset of stick-slip (the first destabilizing Hopf crossing)."""

    @property
    def table(self) -> Columns:
        """One row per top speed: `rpm`, `onset_wob_kn` (NaN without an onset in the range),
        `onset_frequency_hz`, `onset_mode` (Table 3.2 number, 0 without an onset) and
        `hidden_instabilities` (full-model instabilities a reduced analysis misses)."""
    @property
    def scans(self) -> List[Dict[str, Any]]:
        """Every scan in full: points, skipped values, crossings with their modes, hidden
        instabilities."""
    def to_polars(self) -> Any:
        """The table as a polars DataFrame (needs polars)."""
    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame (needs pandas)."""

class Sweep:
    """A parameter sweep: the scalars of a run (or an ensemble) of each case of the sweep."""

    @property
    def table(self) -> Columns:
        """One row per case: `case`, each swept key (its value as text), the case's scalars
        (the columns of `sweep.parquet`) and `status`."""
    def to_polars(self) -> Any:
        """The table as a polars DataFrame (needs polars)."""
    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame (needs pandas)."""

def modes(case: Case) -> Modes:
    """The modal analysis of `case`: Table 3.2 and the neutral point."""

def simulate(case: Case, *, progress: Progress = None) -> Simulation:
    """Integrates `case` for `simulation.duration`: the same run as `drillstring simulate`.
    `progress(seconds_simulated, duration)`."""

def monte_carlo(
    case: Case,
    process: str = "ou",
    samples: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    progress: Progress = None,
) -> MonteCarlo:
    """A Monte Carlo ensemble of `case` with the process "ou" (Eq 4.9) or "cp" (Eq 4.17): the
    same run as `drillstring mc --process ou|cp`. `samples` and `seed` override the case's
    `stochastic.samples` and `stochastic.seed`; sample i depends only on (seed, i), so any
    `threads` gives the same numbers. `progress(samples_done, samples)`."""

def map(
    case: Case,
    wob: Sequence[Union[float, str]],
    rpm: Sequence[Union[float, str]],
    samples: Optional[int] = None,
    process: str = "ou",
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    progress: Progress = None,
) -> StabilityMap:
    """The stability map of `case` over `wob` (kN, or strings with a unit) x `rpm` (RPM, or
    strings with a unit): the same points as `drillstring map`. Deterministic without `samples`;
    with `samples`, an ensemble of `process` at every point."""

def stability(case: Case, rpm: Sequence[Union[float, str]]) -> Stability:
    """Linear stability of `case`'s model at each top speed of `rpm` (RPM, or strings with a
    unit): a scan of W̄ob from the law's drilling threshold to the weight of the bottom section
    with the onset of stick-slip, as `drillstring stability --rpm ...` scans it."""

def sweep(
    case: Case,
    set: Dict[str, Sequence[Union[float, int, str, bool]]],
    zip: bool = False,
    samples: Optional[int] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    progress: Progress = None,
) -> Sweep:
    """A sweep of `case` over case-file keys, e.g. `sweep(case, {"damping.alpha": [0.1, 0.4]})`:
    the same cases as `drillstring sweep --set damping.alpha=0.1,0.4`. Several keys run their
    product, or with `zip=True` their i-th values together. Deterministic without `samples`;
    with `samples`, an ensemble of each case's `stochastic.process`."""
