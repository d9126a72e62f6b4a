"""Choosing the cycle: period T, estimation window T0 and the amplification Psi (Section IV, eq. 31).

Rules (each broken rule gives one warning, none is an error):

* human bandwidth: a person acts up to ~6 Hz (Section IV, refs [11], [12]);
  Assumption 2 (F_H constant over a cycle) needs 1/T well above it -- here at
  least ``bandwidth_factor`` (default 10) times, i.e. 1/T >= 60 Hz;
* vibration: the force is PWM-like at 1/T.  Vibration is felt up to 300 Hz at
  high amplitudes and up to 40 Hz at low amplitudes (Section IV, ref [11]), so
  1/T > 300 Hz is imperceptible at any amplitude, 40 Hz <= 1/T <= 300 Hz is
  perceptible at high amplitudes, 1/T < 40 Hz at any amplitude.  (The paper's own
  T = 10 ms, 100 Hz, is in the 40-300 Hz band: it gets the warning.);
* estimation: T0 must exceed the estimator's settling time (the paper:
  max_j 3 * 4/rho_j < T0 < T);
* amplification: T - T0 must leave room to amplify; with T - T0 < T0 the robot's
  peak force Psi F_H grows quickly (Psi -> inf as T0 -> T).

Psi = (Phi T + T0) / (T - T0)   (eq. 31, controller.estimator.psi).
"""

from dataclasses import asdict, dataclass, field

from comanip.controller.estimator import psi as _psi
from comanip.plant.validation import check_cycle, check_schedule, require_nonnegative, require_positive

from .jsonable import jsonable

__all__ = ["CycleResult", "cycle_check", "HUMAN_BANDWIDTH_HZ", "VIBRATION_LOW_HZ", "VIBRATION_HIGH_HZ"]

HUMAN_BANDWIDTH_HZ = 6.0  # Section IV: a human performs a task at up to 6 Hz
VIBRATION_LOW_HZ = 40.0  # Section IV: perception limit at low amplitudes
VIBRATION_HIGH_HZ = 300.0  # Section IV: perception limit at high amplitudes


@dataclass
class CycleResult:
    """Outcome of :func:`cycle_check`: times in s, frequencies in Hz; ``warnings`` one line per broken rule."""

    T: float
    T0: float
    Phi: float
    Psi: float
    cycle_frequency_hz: float
    amplification_time_s: float
    duty_amplify: float
    settling_s: float = None
    h: float = None
    warnings: list = field(default_factory=list)

    def to_dict(self):
        return jsonable(asdict(self))


def cycle_check(T, T0, Phi, settling=None, h=None, human_bandwidth=HUMAN_BANDWIDTH_HZ, bandwidth_factor=10.0):
    """Check a cycle (T, T0) and compute Psi of eq. 31.

    Parameters
    ----------
    T, T0 : float
        Cycle period and estimation window [s], 0 < T0 < T.
    Phi : float
        Wanted average amplification (>= 0).
    settling : float, optional
        Estimator settling time [s] (e.g. the analysis' settling_time_bound_s); T0 must exceed it.
    h : float, optional
        Macro step [s]; if given, T and T0 must be whole multiples of it (the controller's rule).
    human_bandwidth : float
        Highest frequency of the human's actions [Hz] (paper: 6).
    bandwidth_factor : float
        How far above the human bandwidth 1/T must be.

    Returns
    -------
    CycleResult

    Raises
    ------
    ParameterError
        T <= 0, T0 outside (0, T), Phi < 0, settling < 0, or (with h) T, T0 not multiples of h.
    """
    T, T0, Phi = check_cycle(T, T0, Phi)
    if h is not None:
        check_schedule(T, T0, Phi, h)
    human_bandwidth = require_positive("human_bandwidth", human_bandwidth)
    bandwidth_factor = require_positive("bandwidth_factor", bandwidth_factor)
    f = 1.0 / T
    res = CycleResult(
        T=T, T0=T0, Phi=Phi, Psi=_psi(T, T0, Phi), cycle_frequency_hz=f, amplification_time_s=T - T0,
        duty_amplify=(T - T0) / T, h=h,
    )  # fmt: skip
    w = res.warnings
    f_min = bandwidth_factor * human_bandwidth
    if f < f_min:
        w.append(
            f"human bandwidth: 1/T = {f:g} Hz is less than {bandwidth_factor:g} x the human's {human_bandwidth:g} Hz "
            f"(= {f_min:g} Hz); F_H is not nearly constant over a cycle (Assumption 2)"
        )
    if f < VIBRATION_LOW_HZ:
        w.append(
            f"vibration: 1/T = {f:g} Hz is below {VIBRATION_LOW_HZ:g} Hz, perceptible even at low amplitudes "
            f"(imperceptible only above {VIBRATION_HIGH_HZ:g} Hz)"
        )
    elif f <= VIBRATION_HIGH_HZ:
        w.append(
            f"vibration: 1/T = {f:g} Hz is in the {VIBRATION_LOW_HZ:g}-{VIBRATION_HIGH_HZ:g} Hz band, perceptible at "
            f"high amplitudes (imperceptible at any amplitude only above {VIBRATION_HIGH_HZ:g} Hz, T < "
            f"{1.0 / VIBRATION_HIGH_HZ * 1e3:.3g} ms)"
        )
    if settling is not None:
        settling = require_nonnegative("settling", settling)
        res.settling_s = settling
        if not T0 > settling:
            w.append(f"estimation: T0 = {T0:g} s does not exceed the estimator's settling time {settling:g} s")
    if T - T0 < T0:
        w.append(
            f"amplification: T - T0 = {T - T0:g} s is shorter than the estimation window T0 = {T0:g} s; "
            f"the robot applies Psi = {res.Psi:.4g} times the human force during it"
        )
    return res
