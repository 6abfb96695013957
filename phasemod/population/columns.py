"""Column metadata ``{column: (unit, description)}`` of the population tables (docs/columns.md)."""

from __future__ import annotations

__all__ = ["FRACTION_COLUMNS", "SURVEY_COMPLETENESS_COLUMNS", "SYSTEM_COLUMNS", "HISTOGRAM_COLUMNS",
           "SUMMARY_COLUMNS", "CROSSMATCH_COLUMNS", "TABLES"]


def _interval(name: str, unit: str, what: str, centre: str = "median") -> dict:
    """``{name, name_err_minus, name_err_plus}``: a quantity's median and its 68 per cent interval."""
    return {
        name: (unit, f"{what}: {centre}"),
        f"{name}_err_minus": (unit, f"{name}: {centre} - 15.9th percentile"),
        f"{name}_err_plus": (unit, f"{name}: 84.1st percentile - {centre}"),
    }


#: fraction_period.parquet and fraction_mass.parquet: one row per bin.
FRACTION_COLUMNS = {
    "porb_lo": ("d", "lower edge of the period bin (log-uniform periods within it)"),
    "porb_hi": ("d", "upper edge of the period bin"),
    "m2_lo": ("Msun", "lower edge of the companion-mass bin (population.m2_prior within it)"),
    "m2_hi": ("Msun", "upper edge of the companion-mass bin"),
    "n_targets": ("", "searched targets with a completeness (binary, long_period_candidate, not_detected)"),
    "n_detected": ("", "candidates in the bin at their posterior medians (m2: median over isotropic inclinations)"),
    "n_detected_mean": ("", "mean over the posterior draws of the candidates in the bin"),
    "n_detected_std": ("", "standard deviation over those draws"),
    "completeness_mean": ("", "mean over the targets of the bin-averaged completeness (isotropic inclinations, "
                              "eccentricities from population.eccentricity)"),
    "n_effective": ("", "sum of the targets' bin-averaged completeness: the targets the bin was searched in"),
    "fraction_raw": ("", "n_detected / n_targets, not corrected for completeness"),
    **_interval("fraction", "", "completeness-corrected binary fraction of the bin (uniform prior)",
                "posterior median"),
    "fraction_mode": ("", "fraction: posterior mode (maximum likelihood)"),
    "fraction_upper95": ("", "fraction: 95th percentile (upper bound where nothing was found)"),
    "n_floored": ("", "detected targets whose bin-averaged completeness was raised to population.min_completeness"),
    "kind": ("", "corrected (a bin inferred on its own); joint (fraction_mass: every bin inferred together, "
                 "phasemod.population.joint, so the population and not the m2 prior places candidates of unknown "
                 "inclination); lower_limit: fraction_period's row of orbits longer than the data (porb_lo = "
                 "the median span of the delays / detect.min_cycles_binary, porb_hi = inf): long_period_candidate "
                 "targets over the searched ones, completeness taken as 1"),
}
#: survey_completeness.parquet: the whole sample's completeness along one axis, or over (P, e).
SURVEY_COMPLETENESS_COLUMNS = {
    "axis": ("", "porb: against period, for m2 over population.m2_range; m2: against mass, over the period bins; "
                 "porb_e: against period and eccentricity (the e-P diagram's boundary)"),
    "porb": ("d", "period (axes porb, porb_e) or NaN"),
    "m2": ("Msun", "companion mass (axis m2) or NaN"),
    "e": ("", "eccentricity (axis porb_e) or NaN (axes porb, m2: averaged over population.eccentricity)"),
    "completeness_mean": ("", "mean over the searched targets of the completeness (isotropic inclinations)"),
    "completeness_p16": ("", "15.9th percentile over the targets"),
    "completeness_p50": ("", "median over the targets"),
    "completeness_p84": ("", "84.1st percentile over the targets"),
    "n_targets": ("", "targets averaged"),
}
#: systems.parquet: one row per candidate.
SYSTEM_COLUMNS = {
    "target": ("", "target id"),
    "status": ("", "target status (binary or long_period_candidate)"),
    "pulsators": ("", "1, or 2 for a PB2 system"),
    **_interval("porb", "d", "orbital period", "posterior median"),
    **_interval("asini", "s", "a1 sin i / c", "posterior median"),
    **_interval("e", "", "eccentricity", "posterior median"),
    **_interval("mass_function", "Msun", "mass function", "median of the draws"),
    "m1": ("Msun", "primary mass used"),
    "m2_min": ("Msun", "minimum companion mass (sin i = 1), median of the draws"),
    **_interval("q_measured", "", "mass ratio m2 / m1 measured from both orbits (PB2 / SB2); NaN otherwise"),
    **_interval("m2", "Msun", "companion mass (q m1 where measured, else isotropic inclinations)",
                "median of the draws"),
    **_interval("q", "", "mass ratio m2 / m1 of the same draws"),
    "m2_source": ("", "q (measured mass ratio) or isotropic (f(M) with isotropic inclinations)"),
    "draws_from": ("", "chains (the fit's MCMC samples) or quantiles (split normal from the catalogue)"),
    "completeness_own": ("", "mean over the searched targets of the completeness at this orbit's "
                             "(P, a1 sin i / c, e)"),
    "weight": ("", "1 / completeness_own: the systems this one stands for (inf where 0)"),
    "converged": ("", "the fit converged"),
    "counted": ("", "counted in the binary fractions (a searched target with a completeness)"),
}
#: histograms.parquet: distributions of the candidates (long form over quantities).
HISTOGRAM_COLUMNS = {
    "quantity": ("", "porb [d], e, mass_function [Msun], q_measured (PB2), q_min (m2_min / m1) or q (isotropic)"),
    "lo": ("", "lower bin edge, in the quantity's unit"),
    "hi": ("", "upper bin edge"),
    "n": ("", "candidates in the bin at their medians"),
    "n_err_minus": ("", "Poisson 68 per cent interval of n: n - lower bound"),
    "n_err_plus": ("", "Poisson 68 per cent interval of n: upper bound - n"),
    "n_draws_mean": ("", "mean count over the posterior draws"),
    "n_draws_std": ("", "standard deviation of the count over the draws"),
    "n_corrected": ("", "sum of the completeness weights (1 / completeness_own) of the candidates in the bin"),
}
#: summary.parquet: one row per item.
SUMMARY_COLUMNS = {
    "item": ("", "what is counted or measured"),
    "value": ("", "its value (NaN for a text item)"),
    "text": ("", "a description, or the value as text"),
}
#: The crossmatch table (phasemod.population.crossmatch).
CROSSMATCH_COLUMNS = {
    "kic": ("", "Kepler Input Catalogue id"),
    "match": ("", "found (in both), missed (published only) or new (ours only)"),
    "target": ("", "our target id"),
    "our_status": ("", "our status of the star (not_in_survey: no target with this KIC)"),
}
for _q, _unit in (("porb", "d"), ("asini", "s"), ("e", "")):
    CROSSMATCH_COLUMNS.update({
        f"{_q}_ours": (_unit, f"our {_q}"),
        f"{_q}_ours_err": (_unit, f"our {_q} 1-sigma error towards the published value"),
        f"{_q}_published": (_unit, f"published {_q}"),
        f"{_q}_published_err": (_unit, f"published {_q} 1-sigma error towards ours"),
        f"{_q}_z": ("", f"(ours - published) / combined error of {_q}"),
        f"{_q}_agrees": ("", f"|{_q}_z| <= n_sigma (NA where either is missing)"),
    })

#: Every table of the population rule with its columns (docs/make_column_docs.py).
TABLES = {
    "fraction_period.parquet": FRACTION_COLUMNS,
    "fraction_mass.parquet": FRACTION_COLUMNS,
    "survey_completeness.parquet": SURVEY_COMPLETENESS_COLUMNS,
    "systems.parquet": SYSTEM_COLUMNS,
    "histograms.parquet": HISTOGRAM_COLUMNS,
    "summary.parquet": SUMMARY_COLUMNS,
}
