"""Phase-current sensor + bipolar ADC (virtual plant part).

Signal chain (all in plain floats on the hot path)::

    v    = gain * (i_true + noise) + offset          # the real part, V
    v    = clip(v, -adc_range_v, +adc_range_v)       # ADC input saturation
    code = round_half_up(v / lsb), lsb = 2 * adc_range_v / 2**adc_bits
    code = clip(code, -2**(bits-1), 2**(bits-1) - 1) # signed (two's complement) code
    i    = (code * lsb - nominal_offset_v) / nominal_gain_v_per_a   # what the driver computes

``noise`` is white Gaussian with std ``noise_std_a`` (A, referred to the
input), drawn from ``numpy.random.default_rng(seed)`` in blocks so a run is
reproducible.  The noise stream is only consumed when ``noise_std_a > 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CurrentSensorParams", "CurrentSensor"]

_BLOCK = 4096


@dataclass(frozen=True)
class CurrentSensorParams:
    """True and nominal (driver-believed) characteristics of one current sensor + ADC."""

    gain_v_per_a: float = 0.1
    """True sensitivity of the part, V/A."""
    offset_v: float = 0.0
    """True output offset of the part at 0 A, V."""
    noise_std_a: float = 0.0
    """Input-referred white-noise standard deviation, A."""
    adc_bits: int = 12
    """ADC resolution, bits (signed codes -2**(bits-1) .. 2**(bits-1)-1)."""
    adc_range_v: float = 3.3
    """ADC reads [-adc_range_v, +adc_range_v], V."""
    nominal_gain_v_per_a: float = 0.1
    """Gain the driver uses to convert volts back to amps, V/A."""
    nominal_offset_v: float = 0.0
    """Offset the driver subtracts before conversion, V."""
    ideal: bool = False
    """True: ``read`` returns the true current exactly."""

    def __post_init__(self) -> None:
        b = self.adc_bits
        if isinstance(b, bool) or not isinstance(b, int) or not 1 <= b <= 32:
            raise ValueError(f"CurrentSensorParams: field 'adc_bits': bad value {b!r}: must be an int in 1..32")
        for name in ("adc_range_v", "nominal_gain_v_per_a"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"CurrentSensorParams: field {name!r}: bad value {v!r}: must be a finite number > 0")
        for name in ("gain_v_per_a", "offset_v", "nominal_offset_v"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"CurrentSensorParams: field {name!r}: bad value {v!r}: must be a finite number")
        s = self.noise_std_a
        if not (isinstance(s, (int, float)) and math.isfinite(s) and s >= 0.0):
            raise ValueError(f"CurrentSensorParams: field 'noise_std_a': bad value {s!r}: must be a finite number >= 0")

    @property
    def lsb_v(self) -> float:
        """ADC step, ``2 * adc_range_v / 2**adc_bits``, V."""
        return 2.0 * self.adc_range_v / (1 << self.adc_bits)

    @property
    def code_min(self) -> int:
        """Most negative ADC code."""
        return -(1 << (self.adc_bits - 1))

    @property
    def code_max(self) -> int:
        """Most positive ADC code."""
        return (1 << (self.adc_bits - 1)) - 1


class CurrentSensor:
    """Current sensor with gain/offset error, noise, ADC quantisation and saturation."""

    __slots__ = (
        "params",
        "_gain",
        "_offset",
        "_std",
        "_range",
        "_lsb",
        "_cmin",
        "_cmax",
        "_nom_off",
        "_nom_gain",
        "_ideal",
        "_rng",
        "_buf",
        "_k",
    )

    def __init__(self, params: CurrentSensorParams | None = None, seed: int | None = 0) -> None:
        p = CurrentSensorParams() if params is None else params
        self.params = p
        self._gain = float(p.gain_v_per_a)
        self._offset = float(p.offset_v)
        self._std = float(p.noise_std_a)
        self._range = float(p.adc_range_v)
        self._lsb = p.lsb_v
        self._cmin = p.code_min
        self._cmax = p.code_max
        self._nom_off = float(p.nominal_offset_v)
        self._nom_gain = float(p.nominal_gain_v_per_a)
        self._ideal = bool(p.ideal)
        self.reseed(seed)

    def reseed(self, seed: int | None) -> None:
        """Restart the noise stream from ``seed``."""
        self._rng = np.random.default_rng(seed)
        self._buf: list[float] = []
        self._k = 0

    def _noise(self) -> float:
        k = self._k
        buf = self._buf
        if k >= len(buf):
            buf = self._buf = self._rng.standard_normal(_BLOCK).tolist()
            k = 0
        self._k = k + 1
        return buf[k] * self._std

    def read_code(self, i_true: float) -> int:
        """Raw signed ADC code for true current ``i_true`` (A)."""
        if self._std:
            v = self._gain * (i_true + self._noise()) + self._offset
        else:
            v = self._gain * i_true + self._offset
        r = self._range
        if v > r:
            v = r
        elif v < -r:
            v = -r
        code = math.floor(v / self._lsb + 0.5)
        if code > self._cmax:
            return self._cmax
        if code < self._cmin:
            return self._cmin
        return code

    def code_to_amps(self, code: int) -> float:
        """Driver-side conversion of an ADC code with the nominal gain/offset, A."""
        return (code * self._lsb - self._nom_off) / self._nom_gain

    def read(self, i_true: float) -> float:
        """Measured current (A) as the driver sees it; exactly ``i_true`` in ideal mode."""
        if self._ideal:
            return i_true
        return (self.read_code(i_true) * self._lsb - self._nom_off) / self._nom_gain
