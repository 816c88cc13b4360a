"""Batteries, chargers, the charging strategy and breakdowns: the energy arithmetic.

The one home of every energy rule, shared by the simulator, the dispatcher,
``check`` and the metrics (docs/energy.md):

* energy in kWh, consumption per metre in kWh/m, power in kW, the state of
  charge (SoC) as a fraction 0..1 of the capacity;
* 1 T = 1 s, so a power of ``P`` kW moves ``P / 3600`` kWh per T.

**The drain rule.**  A move of ``L`` metres drains ``L * per_metre_loaded``
kWh when the AGV carries a load (from the end of its pickup to its dropoff
arrival; a job without pickup carries none) and ``L * per_metre_empty``
otherwise.  Standing (any time neither
moving, handling, charging nor broken) drains ``standing_power``; handling a
load drains ``handling_power``; a broken AGV drains nothing.  Charging adds
energy at the charger's power (:class:`ChargeCurve`), and the SoC never
exceeds 1.

Everything here is a pure function of its arguments.

Examples
--------
>>> b = Battery(capacity_kwh=10.0, per_metre_empty=0.001, per_metre_loaded=0.002,
...             standing_kw=0.36)
>>> b.drive_energy(5.0, loaded=True), b.standing_energy(100.0)
(0.01, 0.01)
>>> b.soc_after_drain(0.5, 0.01 + 0.01)
0.498
>>> ChargeCurve(36.0).charge_time(0.5, 0.9, 10.0)
400.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from workshop_sim.core.seeding import derive_rng
from workshop_sim.vehicle.durations import Duration

#: T per hour: a power of P kW moves P / SECONDS_PER_HOUR kWh per T (1 T = 1 s).
SECONDS_PER_HOUR = 3600.0

#: How a charger is chosen (:attr:`ChargingStrategy.choice`), the default first.
CHARGER_CHOICES = ("nearest-free", "shortest-wait")

#: What failure times count (:attr:`Failures.clock`), the default first.
FAILURE_CLOCKS = ("operating", "clock")

#: What happens to a failed AGV's task (:attr:`Failures.on_failure`), the default first.
ON_FAILURE = ("resume", "requeue")


def power_energy(power_kw: float, duration: float) -> float:
    """kWh that ``power_kw`` moves in ``duration`` T.

    Examples
    --------
    >>> power_energy(3.6, 10.0)
    0.01
    """
    return power_kw * duration / SECONDS_PER_HOUR


class _Checked:
    """A frozen record whose ``problem()`` says why its figures cannot be (checked when built)."""

    def problem(self) -> str | None:
        """Why these figures cannot be, or None; each record says what it requires."""
        return None

    def __post_init__(self) -> None:
        problem = self.problem()
        if problem is not None:
            raise ValueError(problem)


@dataclass(frozen=True)
class Battery(_Checked):
    """One AGV's battery and what its work drains from it.

    Parameters
    ----------
    capacity_kwh : float
        Usable capacity (kWh), > 0.
    initial_soc : float
        The charge at time 0, a fraction of the capacity (0..1).
    per_metre_empty, per_metre_loaded : float
        kWh per metre driven without and with a load.
    standing_kw : float
        kW drawn while standing (waiting, parked, turning on the spot).
    handling_kw : float or None
        kW drawn while loading or unloading; None: ``standing_kw``.

    Examples
    --------
    >>> b = Battery(2.0, initial_soc=0.8, per_metre_empty=0.01, per_metre_loaded=0.02)
    >>> b.initial_kwh, b.handling_power, b.fraction(0.5)
    (1.6, 0.0, 0.25)
    >>> Battery(0.0)
    Traceback (most recent call last):
    ...
    ValueError: capacity must be > 0, got 0.0
    """

    capacity_kwh: float
    initial_soc: float = 1.0
    per_metre_empty: float = 0.0
    per_metre_loaded: float = 0.0
    standing_kw: float = 0.0
    handling_kw: float | None = None

    def problem(self) -> str | None:
        """Why these figures are not a battery, or None."""
        if not (math.isfinite(self.capacity_kwh) and self.capacity_kwh > 0):
            return f"capacity must be > 0, got {self.capacity_kwh}"
        if not 0 <= self.initial_soc <= 1:
            return f"initial must be a fraction 0..1, got {self.initial_soc}"
        for name in ("per_metre_empty", "per_metre_loaded", "standing_kw", "handling_kw"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                return f"{name} must be finite and >= 0, got {value}"
        return None

    @property
    def handling_power(self) -> float:
        """kW drawn while handling (``handling_kw``, else ``standing_kw``)."""
        return self.standing_kw if self.handling_kw is None else self.handling_kw

    @property
    def initial_kwh(self) -> float:
        """The energy at time 0 (kWh)."""
        return self.initial_soc * self.capacity_kwh

    def drive_energy(self, length_m: float, loaded: bool) -> float:
        """kWh a move of ``length_m`` metres drains, with or without a load."""
        return length_m * (self.per_metre_loaded if loaded else self.per_metre_empty)

    def standing_energy(self, duration: float) -> float:
        """kWh ``duration`` T of standing drains."""
        return power_energy(self.standing_kw, duration)

    def handling_energy(self, duration: float) -> float:
        """kWh ``duration`` T of loading or unloading drains."""
        return power_energy(self.handling_power, duration)

    def fraction(self, kwh: float) -> float:
        """``kwh`` as a fraction of the capacity."""
        return kwh / self.capacity_kwh

    def empty_trip(self, length_m: float) -> float:
        """The fraction of the capacity a drive of ``length_m`` metres without a load drains
        (a trip to a charger).

        Examples
        --------
        >>> Battery(capacity_kwh=2.0, per_metre_empty=0.01).empty_trip(50.0)
        0.25
        """
        return self.fraction(self.drive_energy(length_m, loaded=False))

    def soc_after_drain(self, soc: float, kwh: float) -> float:
        """The SoC after draining ``kwh`` from ``soc`` (it may go below 0: running empty).

        Examples
        --------
        >>> Battery(4.0).soc_after_drain(0.5, 1.0)
        0.25
        """
        return soc - kwh / self.capacity_kwh

    def standing_time_to(self, soc: float, floor: float) -> float:
        """T of standing from ``soc`` until the SoC falls to ``floor`` (``inf`` if it never does).

        Examples
        --------
        >>> Battery(1.0, standing_kw=9.0).standing_time_to(0.5, 0.25)
        100.0
        >>> Battery(1.0).standing_time_to(0.5, 0.0)
        inf
        """
        if soc <= floor:
            return 0.0
        if self.standing_kw <= 0:
            return math.inf
        return (soc - floor) * self.capacity_kwh * SECONDS_PER_HOUR / self.standing_kw

    def to_dict(self) -> dict[str, Any]:
        """As a scenario writes it (``battery:`` keys); ``handling_power`` only when set."""
        out: dict[str, Any] = {
            "capacity": self.capacity_kwh,
            "initial": self.initial_soc,
            "per_metre_empty": self.per_metre_empty,
            "per_metre_loaded": self.per_metre_loaded,
            "standing_power": self.standing_kw,
        }
        if self.handling_kw is not None:
            out["handling_power"] = self.handling_kw
        return out


@dataclass(frozen=True)
class ChargeCurve(_Checked):
    """A charger's power (kW) as a function of the SoC: constant, optionally tapering.

    Below ``taper_above`` the charger delivers ``power_kw``; at and above it,
    ``taper_power_kw`` (the constant-current then constant-voltage shape of a
    lithium charge, as two constant steps).  Times are exact for this
    piecewise-constant power.

    Examples
    --------
    >>> c = ChargeCurve(40.0, taper_above=0.75, taper_power_kw=20.0)
    >>> c.charge_time(0.5, 1.0, 8.0)  # 2 kWh at 40 kW, then 2 kWh at 20 kW
    540.0
    >>> c.soc_after(0.5, 540.0, 8.0)
    1.0
    >>> c.soc_after(0.5, 180.0, 8.0), c.soc_after(0.5, 360.0, 8.0)
    (0.75, 0.875)
    >>> c.soc_after(0.95, 10_000.0, 8.0)
    1.0
    """

    power_kw: float
    taper_above: float | None = None
    taper_power_kw: float | None = None

    def problem(self) -> str | None:
        """Why these figures are not a charge curve, or None."""
        if not (math.isfinite(self.power_kw) and self.power_kw > 0):
            return f"power must be > 0, got {self.power_kw}"
        if (self.taper_above is None) != (self.taper_power_kw is None):
            return "give taper_above and taper_power together"
        if self.taper_above is not None and not 0 < self.taper_above < 1:
            return f"taper_above must be strictly between 0 and 1, got {self.taper_above}"
        tp = self.taper_power_kw
        if tp is not None and not (math.isfinite(tp) and tp > 0):
            return f"taper_power must be > 0, got {tp}"
        return None

    @property
    def knee(self) -> float:
        """The SoC where the power changes (1.0 without a taper)."""
        return 1.0 if self.taper_above is None else self.taper_above

    @property
    def late_power(self) -> float:
        """kW above the knee."""
        return self.power_kw if self.taper_power_kw is None else self.taper_power_kw

    def charge_time(self, soc_from: float, soc_to: float, capacity_kwh: float) -> float:
        """T to charge ``capacity_kwh`` kWh from ``soc_from`` to ``soc_to`` (0 if not above).

        Examples
        --------
        >>> ChargeCurve(9.0).charge_time(0.25, 0.5, 1.0)
        100.0
        """
        if soc_to <= soc_from:
            return 0.0
        k = self.knee
        early = max(0.0, min(soc_to, k) - soc_from)
        late = max(0.0, soc_to - max(soc_from, k))
        # kWh x 3600 / kW: exact whenever the figures are whole numbers.
        e = early * capacity_kwh * SECONDS_PER_HOUR / self.power_kw
        return e + late * capacity_kwh * SECONDS_PER_HOUR / self.late_power

    def soc_after(self, soc: float, duration: float, capacity_kwh: float) -> float:
        """The SoC after charging for ``duration`` T from ``soc`` (never above 1).

        Examples
        --------
        >>> ChargeCurve(9.0).soc_after(0.25, 100.0, 1.0)
        0.5
        """
        k = self.knee
        t = duration
        if soc < k:
            to_knee = self.charge_time(soc, k, capacity_kwh)
            if t <= to_knee:
                return soc + power_energy(self.power_kw, t) / capacity_kwh
            soc, t = k, t - to_knee
        return min(1.0, soc + power_energy(self.late_power, t) / capacity_kwh)

    def to_dict(self) -> dict[str, Any]:
        """As a scenario writes it (a station's ``charging:`` keys)."""
        out: dict[str, Any] = {"power": self.power_kw}
        if self.taper_above is not None:
            out["taper_above"] = self.taper_above
            out["taper_power"] = self.taper_power_kw
        return out


@dataclass(frozen=True)
class ChargingStrategy(_Checked):
    """When AGVs go to charge, for how long, and which charger they choose.

    Parameters
    ----------
    charge_below : float
        After a job, an AGV whose SoC is below this goes to charge.
    charge_until : float
        It charges until its SoC reaches this.
    opportunity : bool
        An idle AGV (no task to take) charges meanwhile, when a charger is free.
    choice : str
        ``nearest-free``: the nearest charger that is free now (else the nearest);
        ``shortest-wait``: the charger with the least expected travel plus
        queue time.
    reserve : float
        SoC kept after a job and the trip from its last stop to the nearest
        charger: a job that would leave less is not assigned (the AGV charges first).

    Examples
    --------
    >>> ChargingStrategy().to_dict()
    {'charge_below': 0.3, 'charge_until': 0.9, 'opportunity': False, 'choice': 'nearest-free', 'reserve': 0.05}
    >>> ChargingStrategy(charge_below=0.9, charge_until=0.5)
    Traceback (most recent call last):
    ...
    ValueError: charge_until (0.5) must be above charge_below (0.9)
    """  # noqa: E501

    charge_below: float = 0.3
    charge_until: float = 0.9
    opportunity: bool = False
    choice: str = CHARGER_CHOICES[0]
    reserve: float = 0.05

    def problem(self) -> str | None:
        """Why these figures are not a strategy, or None."""
        for name in ("charge_below", "charge_until", "reserve"):
            if not 0 <= getattr(self, name) <= 1:
                return f"{name} must be a fraction 0..1, got {getattr(self, name)}"
        if not self.charge_until > self.charge_below:
            return (
                f"charge_until ({self.charge_until:g}) must be above "
                f"charge_below ({self.charge_below:g})"
            )
        if not self.reserve < self.charge_until:
            return f"reserve ({self.reserve:g}) must be below charge_until ({self.charge_until:g})"
        if self.choice not in CHARGER_CHOICES:
            return f"choice must be one of {', '.join(CHARGER_CHOICES)}, got {self.choice!r}"
        return None

    def to_dict(self) -> dict[str, Any]:
        """As a scenario writes it (the ``charging:`` section)."""
        return {
            "charge_below": self.charge_below,
            "charge_until": self.charge_until,
            "opportunity": self.opportunity,
            "choice": self.choice,
            "reserve": self.reserve,
        }


def exponential_duration(data: Any) -> Duration:
    """A failure time as a scenario writes it: a bare number is the mean of an exponential.

    Examples
    --------
    >>> exponential_duration(3600)
    Duration(kind='exponential', params=(3600.0,))
    >>> exponential_duration({"constant": 60}).kind
    'constant'
    """
    if isinstance(data, int | float) and not isinstance(data, bool):
        return Duration("exponential", (float(data),))
    return Duration.from_data(data)


@dataclass(frozen=True)
class Failures:
    """Breakdowns of one AGV: time between failures, time to repair, what counts, what follows.

    Parameters
    ----------
    mtbf, mttr : Duration
        Time between failures and time to repair (T); in a scenario a bare
        number is the mean of an exponential (:func:`exponential_duration`).
    clock : str
        ``operating``: the time between failures counts only while the AGV
        works (drives, turns, handles); ``clock``: it counts all the time it is
        not broken.
    on_failure : str
        ``resume``: the AGV carries on with its task after the repair;
        ``requeue``: the task goes back to the queue for any AGV.

    The k-th failure of an AGV draws from ``derive_rng(seed, "failure", agv_id, k)``
    (:func:`failure_draws`), the same whatever else the run draws.

    Examples
    --------
    >>> f = Failures(exponential_duration(3600), exponential_duration(300))
    >>> f.to_dict()
    {'mtbf': {'exponential': 3600.0}, 'mttr': {'exponential': 300.0}, 'clock': 'operating', 'on_failure': 'resume'}
    """  # noqa: E501

    mtbf: Duration
    mttr: Duration
    clock: Literal["operating", "clock"] = "operating"
    on_failure: Literal["requeue", "resume"] = "resume"

    def __post_init__(self) -> None:
        if self.clock not in FAILURE_CLOCKS:
            raise ValueError(f"clock must be one of {', '.join(FAILURE_CLOCKS)}")
        if self.on_failure not in ON_FAILURE:
            raise ValueError(f"on_failure must be one of {', '.join(ON_FAILURE)}")

    def to_dict(self) -> dict[str, Any]:
        """As a scenario writes it (the ``failures:`` keys)."""

        def written(d: Duration) -> Any:
            # A bare number reads back as an exponential mean, so a constant keeps its key.
            return {"constant": d.params[0]} if d.kind == "constant" else d.to_data()

        return {
            "mtbf": written(self.mtbf),
            "mttr": written(self.mttr),
            "clock": self.clock,
            "on_failure": self.on_failure,
        }


def failure_draws(seed: int, agv_id: str, k: int, failures: Failures) -> tuple[float, float]:
    """The k-th failure of ``agv_id`` (k = 0, 1, ...): (time to it, repair time), in T.

    The time to it counts from the previous repair (or from 0) on the failure
    clock (:attr:`Failures.clock`).

    Examples
    --------
    >>> f = Failures(exponential_duration(100), Duration.constant(5))
    >>> up, repair = failure_draws(1, "A", 0, f)
    >>> up > 0, repair, failure_draws(1, "A", 0, f) == (up, repair)
    (True, 5.0, True)
    """
    rng = derive_rng(seed, "failure", agv_id, k)
    return failures.mtbf.draw(rng), failures.mttr.draw(rng)
