"""Sound field of a piston radiator (paper section IV-A, equations 1-3).

Shared by the ultrasonic sensor model and the simulator's echo model, so that both agree on
where the sound pressure suffices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

AIR_DENSITY_KG_M3 = 1.2041
SPEED_OF_SOUND_M_S = 344.0
PARTICLE_VELOCITY_M_S = 5e-8


@dataclass(frozen=True)
class PistonRadiator:
    """A circular membrane of radius ``radius_m`` oscillating at ``frequency_hz`` in a medium.

    Defaults are the paper's: R = 1 cm, f = 40 kHz, air.
    """

    radius_m: float = 0.01
    frequency_hz: float = 40_000.0
    density_kg_m3: float = AIR_DENSITY_KG_M3
    speed_of_sound_m_s: float = SPEED_OF_SOUND_M_S
    particle_velocity_m_s: float = PARTICLE_VELOCITY_M_S

    @property
    def wavenumber_rad_m(self) -> float:
        """``k = 2 pi f / c``."""
        return 2.0 * math.pi * self.frequency_hz / self.speed_of_sound_m_s

    @property
    def ka(self) -> float:
        """``k R``, the dimensionless membrane size (7.306 for the defaults)."""
        return self.wavenumber_rad_m * self.radius_m

    @property
    def amplitude_pa(self) -> float:
        """``2 rho0 c v0``, the peak of the on-axis pressure (eq. 1)."""
        return 2.0 * self.density_kg_m3 * self.speed_of_sound_m_s * self.particle_velocity_m_s

    def on_axis_pressure(self, range_m: ArrayLike) -> NDArray[np.float64]:
        """Eq. 1: ``p(r) = 2 rho0 c v0 sin(k R^2 / (4 r))`` (magnitude), pascal."""
        r = np.asarray(range_m, dtype=np.float64)
        with np.errstate(divide="ignore"):
            arg = self.wavenumber_rad_m * self.radius_m**2 / (4.0 * r)
        return np.asarray(self.amplitude_pa * np.abs(np.sin(arg)), dtype=np.float64)

    def directivity(self, angle_rad: ArrayLike) -> NDArray[np.float64]:
        """Eq. 2: ``Gamma(phi) = 2 J1(kR sin phi) / (kR sin phi)``, 1 on the axis."""
        x = self.ka * np.sin(np.asarray(angle_rad, dtype=np.float64))
        small = np.abs(x) < 1e-9
        safe = np.where(small, 1.0, x)
        return np.asarray(np.where(small, 1.0, 2.0 * special.j1(safe) / safe), dtype=np.float64)

    def pressure(self, range_m: ArrayLike, angle_rad: ArrayLike) -> NDArray[np.float64]:
        """Eq. 3: ``p(r, phi) = p(r) Gamma(phi)``, magnitude in pascal; side lobes count by magnitude."""
        return np.asarray(self.on_axis_pressure(range_m) * np.abs(self.directivity(angle_rad)), dtype=np.float64)

    @property
    def first_null_rad(self) -> float:
        """Smallest angle where ``Gamma`` vanishes: ``kR sin phi = j_{1,1}`` (31.63 deg for the defaults).

        ``pi/2`` when the membrane is too small to have a null.
        """
        j11 = float(special.jn_zeros(1, 1)[0])
        return math.asin(j11 / self.ka) if self.ka > j11 else math.pi / 2

    @property
    def near_field_peak_m(self) -> float:
        """Range of the last on-axis maximum of eq. 1: ``k R^2 / (4 r) = pi / 2`` (0.0116 m for the defaults)."""
        return self.wavenumber_rad_m * self.radius_m**2 / (2.0 * math.pi)
