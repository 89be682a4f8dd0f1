"""The continuous design: each stage's motor (Isp, mass flow) and the two coasts
(docs/model.md, "Motor catalogue" and "Design")."""

import equinox as eqx
from jaxtyping import Array, ArrayLike, Float

from .._util import (
    as_float_array,
    check_batch_shapes,
    check_range,
    check_shape,
    is_concrete,
    numeric_repr,
)

__all__ = ["Design"]


class Design(eqx.Module):
    """The continuous design: motors and coasts. Any leading batch shape.

    isp_s: specific impulse of each stage's motor, s, shape (..., 3).
    mdot_kgs: mass flow of each stage's motor, kg/s, shape (..., 3).
    coast_s: (t_c1, t_c2), the coasts after stage-1 and stage-2 burnout, s, shape (..., 2).
    """

    isp_s: Float[Array, "... 3"]
    mdot_kgs: Float[Array, "... 3"]
    coast_s: Float[Array, "... 2"]

    def __repr__(self) -> str:
        return numeric_repr(self)

    def __init__(self, isp_s: ArrayLike, mdot_kgs: ArrayLike, coast_s: ArrayLike = (0.0, 0.0)):
        self.isp_s = as_float_array("isp_s", isp_s)
        self.mdot_kgs = as_float_array("mdot_kgs", mdot_kgs)
        self.coast_s = as_float_array("coast_s", coast_s)

    def __check_init__(self):
        check_shape("isp_s", self.isp_s, (3,))
        check_shape("mdot_kgs", self.mdot_kgs, (3,))
        check_shape("coast_s", self.coast_s, (2,))
        check_batch_shapes(dict(isp_s=(self.isp_s, 1), mdot_kgs=(self.mdot_kgs, 1),
                                coast_s=(self.coast_s, 1)))
        if not is_concrete(self):
            return
        check_range("isp_s", self.isp_s, 0.0, lo_open=True)
        check_range("mdot_kgs", self.mdot_kgs, 0.0, lo_open=True)
        check_range("coast_s", self.coast_s, 0.0)

    @classmethod
    def from_catalogue(
        cls,
        codes,
        coast1_s: float = 0.0,
        coast2_s: float = 0.0,
        catalogue=None,
    ) -> "Design":
        """The design that flies catalogue motors `codes` (one per stage, e.g. ("1D","2B","3C"))."""
        from ._catalogue import load_catalogue

        catalogue = load_catalogue() if catalogue is None else catalogue
        codes = tuple(codes)
        if len(codes) != 3:
            raise ValueError(f"motors = {list(codes)} has {len(codes)} codes; expected 3 "
                             "(one per stage)")
        motors = []
        for stage, code in enumerate(codes, start=1):
            motor = catalogue[code]
            if motor.stage != stage:
                raise ValueError(f"motors[{stage - 1}] = {code!r} is a stage-{motor.stage} "
                                 f"motor; stage {stage} takes one of "
                                 f"{[m.code for m in catalogue.stage(stage)]}")
            motors.append(motor)
        return cls(
            isp_s=[m.isp_s for m in motors],
            mdot_kgs=[m.mdot_kgs for m in motors],
            coast_s=[coast1_s, coast2_s],
        )
