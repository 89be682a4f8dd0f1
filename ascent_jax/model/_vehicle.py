"""The three-stage vehicle: mass model (docs/model.md, "Vehicle"), aerodynamics, and Cornelisse
ratios."""

import inspect
import warnings
from typing import Literal

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._util import (
    as_float_array,
    as_float_numpy,
    check_batch_shapes,
    check_choice,
    check_range,
    check_shape,
    is_concrete,
)
from ._parameters import check_field

PayloadReading = Literal["payload_in_stage3", "payload_on_top", "payload_in_total"]
PAYLOAD_READINGS: tuple[str, ...] = ("payload_in_stage3", "payload_on_top", "payload_in_total")

# Cornelisse's design ranges (docs/model.md, "Vehicle"). The printed text lost its zeros; the wider
# of the two
# restorations is the default, so that the warning fires only on clear outliers.
RATIO_RANGES: dict[str, tuple[float, float]] = {
    "PR": (0.01, 0.2),
    "PrR": (0.5, 0.9),
    "SE": (0.02, 0.5),
    "MR": (2.0, 10.0),
}


class MassRatioWarning(UserWarning):
    """A stage's Cornelisse ratio lies outside its usual design range (docs/model.md, "Vehicle")."""


def _all_defaults(given: dict) -> bool:
    """Whether every argument of `Vehicle.from_shares` in `given` equals its default."""
    defaults = inspect.signature(Vehicle.from_shares).parameters

    def same(value, default):
        if isinstance(value, str) or isinstance(default, str):
            return value == default
        try:
            return np.array_equal(np.asarray(value, dtype=float), np.asarray(default, float))
        except (TypeError, ValueError):
            return False

    return all(same(value, defaults[name].default) for name, value in given.items())


class StageRatios(eqx.Module):
    """Cornelisse ratios of the three sub-rockets, each of shape (3,), stage 1 first.

    PR = m_u,n/m_0,n (payload of sub-rocket n is everything above stage n),
    PrR = m_p,n/m_0,n, SE = m_c,n/(m_c,n + m_p,n), MR = m_0,n/(m_0,n − m_p,n).
    """

    PR: Float[Array, "... 3"]
    PrR: Float[Array, "... 3"]
    SE: Float[Array, "... 3"]
    MR: Float[Array, "... 3"]

    def out_of_range(self) -> list[str]:
        """Human-readable list of the ratios that leave RATIO_RANGES."""
        found = []
        for name, (lo, hi) in RATIO_RANGES.items():
            values = np.asarray(getattr(self, name))
            for stage, value in enumerate(np.atleast_1d(values).reshape(-1, 3)[0], start=1):
                if not lo <= value <= hi:
                    found.append(f"stage {stage}: {name} = {value:.4g} outside [{lo:g}, {hi:g}]")
        return found


class Vehicle(eqx.Module):
    """Masses and aerodynamics of a three-stage vehicle.

    Fields (all float64 arrays; stage 1 first):
        propellant_kg: m_p,n, kg, shape (3,).
        structure_kg: m_c,n, kg, dropped at stage n's burnout, shape (3,).
        payload_kg: m_u, kg.
        reference_area_m2: S, m² (default: the 0.55 m diameter of LAPAN RX-550).
        drag_coefficient: C_D (default 0.5, half-round nose).

    Build the study's vehicle with `Vehicle.from_shares()`; construct directly for any other.
    """

    propellant_kg: Float[Array, "3"]
    structure_kg: Float[Array, "3"]
    payload_kg: Float[Array, ""]
    reference_area_m2: Float[Array, ""]
    drag_coefficient: Float[Array, ""]

    def __init__(
        self,
        propellant_kg: Float[ArrayLike, "3"],
        structure_kg: Float[ArrayLike, "3"],
        payload_kg: Float[ArrayLike, ""] = 50.0,
        reference_area_m2: Float[ArrayLike, ""] = np.pi * 0.55**2 / 4.0,
        drag_coefficient: Float[ArrayLike, ""] = 0.5,
    ):
        self.propellant_kg = as_float_array("propellant_kg", propellant_kg)
        self.structure_kg = as_float_array("structure_kg", structure_kg)
        self.payload_kg = as_float_array("payload_kg", payload_kg)
        self.reference_area_m2 = as_float_array("reference_area_m2", reference_area_m2)
        self.drag_coefficient = as_float_array("drag_coefficient", drag_coefficient)

    def __check_init__(self):
        check_shape("propellant_kg", self.propellant_kg, (3,))
        check_shape("structure_kg", self.structure_kg, (3,))
        check_batch_shapes(dict(propellant_kg=(self.propellant_kg, 1),
                                structure_kg=(self.structure_kg, 1),
                                payload_kg=(self.payload_kg, 0),
                                reference_area_m2=(self.reference_area_m2, 0),
                                drag_coefficient=(self.drag_coefficient, 0)))
        if not is_concrete(self):
            return
        for field in ("propellant_kg", "structure_kg", "payload_kg", "reference_area_m2",
                      "drag_coefficient"):
            check_field(field, getattr(self, field))

    @classmethod
    def from_shares(
        cls,
        total_mass_kg: float = 12_800.0,
        shares: tuple[float, float, float] = (0.91, 0.075, 0.015),
        structural_efficiency: float | tuple[float, float, float] = 0.2,
        payload_kg: float = 50.0,
        reading: PayloadReading = "payload_in_stage3",
        reference_area_m2: float = np.pi * 0.55**2 / 4.0,
        drag_coefficient: float = 0.5,
        *,
        warn: bool | None = None,
    ) -> "Vehicle":
        """The study's mass model (docs/model.md, "Vehicle"): stages share `total_mass_kg` by
        `shares`.

        `structural_efficiency` is SE = m_c/(m_c + m_p), one value or one per stage.
        `reading` says where the payload sits (docs/model.md, "Vehicle"):
            "payload_in_stage3" (default): stage 3's share includes the payload; liftoff
                mass equals total_mass_kg.
            "payload_on_top": the payload is extra; liftoff = total_mass_kg + payload_kg.
            "payload_in_total": the shares are of total_mass_kg − payload_kg.
        Warns with MassRatioWarning when a Cornelisse ratio leaves its range (it never refuses).
        `warn`: True always checks, False never; None (default) checks unless every argument
        is the default: the study's own vehicle is known to leave the PR range at stage 3
        (0.26, docs/model.md "Vehicle"), and a warning on the defaults would teach users to
        ignore it.
        """
        check_field("total_mass_kg", total_mass_kg)
        check_field("payload_kg", payload_kg)
        check_choice("reading", reading, PAYLOAD_READINGS)
        if warn is not None and not isinstance(warn, bool):
            raise ValueError(f"warn = {warn!r} is not True, False or None")
        if warn is None:
            given = dict(total_mass_kg=total_mass_kg, shares=shares,
                         structural_efficiency=structural_efficiency, payload_kg=payload_kg,
                         reading=reading, reference_area_m2=reference_area_m2,
                         drag_coefficient=drag_coefficient)
            warn = not _all_defaults(given)
        shares_arr = as_float_numpy("shares", shares)
        check_shape("shares", shares_arr, (3,))
        check_range("shares", shares_arr, 0.0, 1.0, lo_open=True)
        if abs(shares_arr.sum() - 1.0) > 1e-9:
            raise ValueError(f"shares = {shares_arr.tolist()} sum to {shares_arr.sum():.12g}; "
                             "the valid value is 1")
        se = as_float_numpy("structural_efficiency", structural_efficiency)
        if se.shape not in ((), (3,)):
            raise ValueError(f"structural_efficiency has shape {se.shape}; expected one value "
                             "or one per stage (3,)")
        se = np.broadcast_to(se, (3,))
        check_field("structural_efficiency", se)

        base = total_mass_kg - payload_kg if reading == "payload_in_total" else total_mass_kg
        stage_mass = shares_arr * base
        if reading == "payload_in_stage3":
            stage_mass = stage_mass.copy()
            stage_mass[2] -= payload_kg
            if stage_mass[2] <= 0.0:
                raise ValueError(
                    f"payload_kg = {payload_kg:g} must be less than stage 3's share "
                    f"({shares_arr[2] * base:g} kg) under reading 'payload_in_stage3'"
                )
        vehicle = cls(
            propellant_kg=(1.0 - se) * stage_mass,
            structure_kg=se * stage_mass,
            payload_kg=payload_kg,
            reference_area_m2=reference_area_m2,
            drag_coefficient=drag_coefficient,
        )
        if warn:
            problems = vehicle.ratios().out_of_range()
            if problems:
                warnings.warn(
                    "Cornelisse ratios outside their design ranges: " + "; ".join(problems),
                    MassRatioWarning,
                    stacklevel=2,
                )
        return vehicle

    @property
    def sub_rocket_mass_kg(self) -> Float[Array, "3"]:
        """m_1, m_2, m_3 (kg): each sub-rocket's initial mass, payload and upper stages included."""
        stage = self.propellant_kg + self.structure_kg
        above = jnp.cumsum(stage[::-1])[::-1]
        return above + self.payload_kg

    @property
    def liftoff_mass_kg(self) -> Float[Array, ""]:
        """m_1, the mass at t = 0, kg."""
        return self.sub_rocket_mass_kg[0]

    def ratios(self) -> StageRatios:
        """The Cornelisse ratios of each sub-rocket (docs/model.md, "Vehicle")."""
        m0 = self.sub_rocket_mass_kg
        carried = jnp.concatenate([m0[1:], self.payload_kg[None]])
        return StageRatios(
            PR=carried / m0,
            PrR=self.propellant_kg / m0,
            SE=self.structure_kg / (self.structure_kg + self.propellant_kg),
            MR=m0 / (m0 - self.propellant_kg),
        )
