"""Where a flight is on the spherical Earth (docs/model.md, "Launch site and the rotating
Earth").

The inertial frame is the Earth-fixed frame at t = 0: origin at the Earth's centre, +z through
the north pole, +x through latitude 0, longitude 0; the Earth turns about +z at ω. A point at
geocentric latitude φ and longitude λ has the unit vector

    û = (cos φ cos λ, cos φ sin λ, sin φ)                        up
    ê = (−sin λ, cos λ, 0)                                       east
    n̂ = (−sin φ cos λ, −sin φ sin λ, cos φ)                      north

and a horizontal direction of heading ψ (clockwise from north) is cos ψ n̂ + sin ψ ê.

Every function here is pure NumPy-or-JAX arithmetic on arrays of any leading shape.
"""

import jax.numpy as jnp

__all__ = ["basis", "great_circle", "heading_of", "inclination_rad", "latitude_longitude"]


def basis(latitude_rad, longitude_rad):
    """(up, east, north) unit vectors at a latitude and longitude, each (..., 3)."""
    cp, sp = jnp.cos(latitude_rad), jnp.sin(latitude_rad)
    cl, sl = jnp.cos(longitude_rad), jnp.sin(longitude_rad)
    zero = jnp.zeros_like(cp * cl)
    up = jnp.stack([cp * cl, cp * sl, sp + zero], axis=-1)
    east = jnp.stack([-sl + zero, cl + zero, zero], axis=-1)
    north = jnp.stack([-sp * cl, -sp * sl, cp + zero], axis=-1)
    return up, east, north


def latitude_longitude(r_vec):
    """Geocentric (latitude, longitude) in rad of a position (..., 3), in the frame it is given
    in."""
    x, y, z = r_vec[..., 0], r_vec[..., 1], r_vec[..., 2]
    return jnp.arctan2(z, jnp.hypot(x, y)), jnp.arctan2(y, x)


def heading_of(r_vec, v_vec):
    """Heading ψ (rad, clockwise from north) of the horizontal part of v_vec (..., 3) at the
    position r_vec (..., 3); 0 on the polar axis, where north is undefined.

    With ρ = √(x² + y²): v·ê = (x v_y − y v_x)/ρ and v·n̂ = (ρ² v_z − z (x v_x + y v_y))/(ρ|r|),
    so ψ is the atan2 of the two numerators scaled by ρ|r| > 0: no sin or cos of the latitude
    and longitude (four transcendentals per point on a sweep's half-million phase ends)."""
    x, y, z = r_vec[..., 0], r_vec[..., 1], r_vec[..., 2]
    vx, vy, vz = v_vec[..., 0], v_vec[..., 1], v_vec[..., 2]
    norm = jnp.sqrt(x * x + y * y + z * z)
    return jnp.arctan2(norm * (x * vy - y * vx), (x * x + y * y) * vz - z * (x * vx + y * vy))


def great_circle(latitude0_rad, longitude0_rad, heading0_rad, angle_rad):
    """The point at central angle `angle_rad` along the great circle that leaves (φ0, λ0) at
    heading ψ0: its (latitude, longitude, heading), rad. The path of a flight on a non-rotating
    Earth, whose velocity stays in the launch plane."""
    up0, east0, north0 = basis(latitude0_rad, longitude0_rad)
    along0 = (jnp.cos(heading0_rad)[..., None] * north0
              + jnp.sin(heading0_rad)[..., None] * east0)
    c, s = jnp.cos(angle_rad)[..., None], jnp.sin(angle_rad)[..., None]
    up = c * up0 + s * along0
    along = -s * up0 + c * along0
    lat, lon = latitude_longitude(up)
    return lat, lon, heading_of(up, along)


def inclination_rad(latitude_rad, heading_rad):
    """Inclination of the orbit through a point at latitude φ moving horizontally at inertial
    heading ψ: cos i = cos φ sin ψ (the orbit's normal is û × (horizontal direction); the radial
    part of the velocity does not turn the plane). 0 for due east on the equator, 90° for due
    north, > 90° westward (retrograde)."""
    c = jnp.clip(jnp.cos(latitude_rad) * jnp.sin(heading_rad), -1.0, 1.0)
    return jnp.arccos(c)
