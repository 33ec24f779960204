"""Properties of the fluid that fills the cavity (and the pores of its absorbers).

Only what the acoustics needs: density, sound speed, ratio of specific heats,
Prandtl number, dynamic viscosity and static pressure. :meth:`Fluid.air` gives
dry air at a temperature and a pressure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Fluid"]

# Specific gas constant of dry air, J/(kg·K).
_R_AIR = 287.05
# Sutherland's law for air: reference viscosity at 0 °C and Sutherland constant.
_MU_0 = 1.716e-5  # Pa·s at 273.15 K
_SUTHERLAND = 110.4  # K
_KELVIN = 273.15

# (name, lower, upper, lower_open, upper_open, unit) for each field.
_RANGES = (
    ("density", 0.0, math.inf, True, True, "kg/m³"),
    ("sound_speed", 0.0, math.inf, True, True, "m/s"),
    ("gamma", 1.0, 5.0 / 3.0, True, False, ""),
    ("prandtl", 0.0, math.inf, True, True, ""),
    ("viscosity", 0.0, math.inf, True, True, "Pa·s"),
    ("pressure", 0.0, math.inf, True, True, "Pa"),
    ("loss_factor", 0.0, math.inf, False, True, ""),
)


def _interval(lower: float, upper: float, lower_open: bool, upper_open: bool) -> str:
    return f"{'(' if lower_open else '['}{lower:g}, {upper:g}{')' if upper_open else ']'}"


@dataclass(frozen=True)
class Fluid:
    """A homogeneous, lossless-in-the-bulk fluid (by default air at 20 °C, 1 atm).

    The defaults are rounded values for air at 20 °C and 101325 Pa; they agree
    with ``Fluid.air(20.0)`` to better than 0.2 % (density 1.2041, sound speed
    343.21, viscosity 1.813e-5).

    Parameters
    ----------
    density : float
        Mass density ρ, kg/m³.
    sound_speed : float
        Adiabatic sound speed c, m/s.
    gamma : float
        Ratio of specific heats γ = c_p/c_v, in (1, 5/3].
    prandtl : float
        Prandtl number N_Pr (dimensionless).
    viscosity : float
        Dynamic viscosity η, Pa·s.
    pressure : float
        Static (ambient) pressure P₀, Pa.
    loss_factor : float
        Bulk losses of the cavity's air, ``η ≥ 0``: a complex bulk modulus
        ``ρc²(1 + jη)``, so that waves in the cavity travel at
        :attr:`wave_speed` ``= c √(1 + jη)`` and decay (default 0). The
        admittance models of porous materials use the lossless ``c``.

    Raises
    ------
    ValueError
        If a field is not finite or outside its allowed range; the message
        names the field, its value and the range.
    """

    density: float = 1.204
    sound_speed: float = 343.2
    gamma: float = 1.4
    prandtl: float = 0.71
    viscosity: float = 1.81e-5
    pressure: float = 101325.0
    loss_factor: float = 0.0

    def __post_init__(self) -> None:
        for name, lower, upper, lower_open, upper_open, unit in _RANGES:
            value = getattr(self, name)
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"Fluid.{name} must be a real number, got {value!r}") from None
            below = x <= lower if lower_open else x < lower
            above = x >= upper if upper_open else x > upper
            if not math.isfinite(x) or below or above:
                rng = _interval(lower, upper, lower_open, upper_open)
                raise ValueError(
                    f"Fluid.{name} = {x!r} is outside the allowed range {rng} {unit}".rstrip()
                )
            # Store plain floats so that numpy scalars or ints behave the same downstream.
            object.__setattr__(self, name, x)

    @classmethod
    def air(cls, temperature: float = 20.0, pressure: float = 101325.0) -> Fluid:
        """Dry air at a given temperature and static pressure.

        Parameters
        ----------
        temperature : float
            Temperature θ in °C, in (-273.15, 1000].
        pressure : float
            Static pressure in Pa, > 0.

        Returns
        -------
        Fluid
            With ``c = 331.3 sqrt(1 + θ/273.15)`` m/s, the density of an ideal
            gas ``ρ = P/(R T)`` (R = 287.05 J/(kg·K)), the viscosity from
            Sutherland's law (1.716e-5 Pa·s at 0 °C, S = 110.4 K), γ = 1.4 and
            N_Pr = 0.71.
        """
        theta = float(temperature)
        if not math.isfinite(theta) or theta <= -_KELVIN or theta > 1000.0:
            raise ValueError(
                f"temperature = {temperature!r} is outside the allowed range (-273.15, 1000] °C"
            )
        p = float(pressure)
        if not math.isfinite(p) or p <= 0.0:
            raise ValueError(f"pressure = {pressure!r} is outside the allowed range (0, inf) Pa")
        kelvin = theta + _KELVIN
        viscosity = (
            _MU_0 * (kelvin / _KELVIN) ** 1.5 * (_KELVIN + _SUTHERLAND) / (kelvin + _SUTHERLAND)
        )
        return cls(
            density=p / (_R_AIR * kelvin),
            sound_speed=331.3 * math.sqrt(1.0 + theta / _KELVIN),
            gamma=1.4,
            prandtl=0.71,
            viscosity=viscosity,
            pressure=p,
        )

    @property
    def wave_speed(self) -> complex:
        """Sound speed of the cavity's waves, ``c √(1 + jη)`` m/s (complex with bulk losses)."""
        return complex(self.sound_speed * (1.0 + 1j * self.loss_factor) ** 0.5)

    @property
    def impedance(self) -> float:
        """Characteristic impedance ρc of the fluid, Pa·s/m."""
        return self.density * self.sound_speed

    @property
    def bulk_modulus(self) -> float:
        """Adiabatic bulk modulus ρc², Pa."""
        return self.density * self.sound_speed**2
