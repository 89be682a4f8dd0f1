"""The cubic Hermite piece: the one form of it that the motor tables (thrust between knots) and
the peak search (loads between samples) share.

Written as the line through the ends plus a bend that vanishes when both end slopes equal the
line's: a table whose slopes are its secants (or whose bend is switched off) then gives the
linear interpolation bit for bit.
"""

__all__ = ["hermite", "hermite_slope"]


def hermite(r0, r1, d0, d1, theta, bend=1.0):
    """The cubic Hermite with values r0, r1 and end slopes d0, d1 (per unit of the interval) at
    θ ∈ [0, 1]; `bend` = 0 gives the straight line from r0 to r1. NumPy or JAX arrays."""
    delta = r1 - r0
    line = r0 + theta * delta
    return line + bend * (theta * (1.0 - theta)
                          * ((1.0 - theta) * (d0 - delta) + theta * (delta - d1)))


def hermite_slope(r0, r1, d0, d1, theta, bend=1.0):
    """d/dθ of `hermite` at θ (per unit of the interval)."""
    delta = r1 - r0
    a, b = d0 - delta, delta - d1
    g = (1.0 - theta) * a + theta * b
    return delta + bend * ((1.0 - 2.0 * theta) * g + theta * (1.0 - theta) * (b - a))
