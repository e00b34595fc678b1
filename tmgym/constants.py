"""Physical constants in SI units."""

#: Newtonian constant of gravitation, m^3 kg^-1 s^-2 (CODATA 2018).
G = 6.67430e-11

SECONDS_PER_HOUR = 3600.0
