"""Physical constants and unit conversions used throughout phasemod.

Plain floats (SI), so that importing them costs nothing and numba can inline them.
Values: speed of light exact (SI 2019); solar and Jovian mass parameters are the
IAU 2015 nominal values (Resolution B3), so masses follow from GM without the
poorly known G alone.
"""

#: Speed of light [m / s] (exact).
C_LIGHT = 299_792_458.0
#: Nominal solar mass parameter G M_sun [m^3 / s^2] (IAU 2015 B3).
GM_SUN = 1.3271244e20
#: Nominal Jovian mass parameter G M_Jup [m^3 / s^2] (IAU 2015 B3).
GM_JUP = 1.2668653e17
#: Jupiter mass in solar masses.
MJUP_IN_MSUN = GM_JUP / GM_SUN
#: Seconds per day.
DAY = 86_400.0
#: Kepler's time zero: BKJD = BJD - 2454833 (days).
BKJD_OFFSET = 2_454_833.0
#: Offset of the catalogue time scale: time columns are BJD - 2400000 (days).
BJD_REFERENCE = 2_400_000.0
#: BKJD -> BJD - 2400000: add this number of days.
BKJD_TO_CATALOGUE = BKJD_OFFSET - BJD_REFERENCE
#: TESS time (BTJD) is BJD - 2457000 [d].
BTJD_OFFSET = 2_457_000.0
#: BTJD + this = BJD - 2400000 [d].
BTJD_TO_CATALOGUE = BTJD_OFFSET - BJD_REFERENCE
#: Kepler long-cadence sampling interval [d] (1765.4629 s = 29.4244 min).
KEPLER_LC_CADENCE = 1765.4629 / DAY
#: Kepler's heliocentric orbital period [d].
KEPLER_ORBITAL_PERIOD = 372.5
