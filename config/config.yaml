# phasemod survey configuration (validated against config/schema.yaml).
# Override any key on the command line, e.g.
#   snakemake --cores all --config targets=my_targets.csv results=my_results

# Targets table (CSV; columns in README "Targets table").
targets: config/targets.csv
# Output folder.
results: results
# Seed of every random draw (simulation, MCMC, injections), combined with the target id.
seed: 2016
# Targets per batch job: one Python process handles a whole batch per stage.
batch_size: 10
# Default primary mass [Msun] when the targets table gives none.
m1: 1.8

simulate:
  # Defaults for `source = simulate` rows; any StarSpec field (see phasemod.simulate).
  defaults:
    noise_mmag: 0.2
    spectrum: typical
    n_modes: 10

ingest:
  # Kepler FITS flux column (pdcsap | sap) and quality bitmask ("default" =
  # 121199, the bits a careful user masks; see README), robust outlier
  # clipping [sigma, on residuals from a running median of this window, d],
  # and the minimum time span [d] of a usable light curve.
  flux_column: pdcsap
  quality_bitmask: default
  clip_sigma: 5.0
  clip_window_days: 1.0
  min_span_days: 50.0

mast:
  # Archive root (its Kepler light-curve folder layout), local cache, and the
  # transfer settings: timeouts [s], retries with exponential backoff [s],
  # parallel transfers per target.
  base_url: https://archive.stsci.edu/pub/kepler/lightcurves
  cache_dir: resources/mast
  timeout: 60.0
  retries: 4
  backoff: 1.0
  max_workers: 4

filter:
  # High-pass filter (paper Sect 2.2.1): half-transmission frequency [c/d],
  # transition width [c/d], number of strong modes protected from edge leakage.
  cutoff: 5.0
  width: 2.0
  n_protect: 10

frequencies:
  # Search band [c/d] (paper: 5-44), at most max_modes modes with amplitude S/N
  # >= min_snr against the mean residual amplitude within noise_width [c/d].
  fmin: 5.0
  fmax: 44.0
  max_modes: 10
  min_snr: 10.0
  noise_width: 2.0

timedelays:
  # Segment length [d] (paper: 10 d), minimum fraction of cadences present in
  # a segment, minimum number of segments for a usable time-delay curve.
  segment_length: 10.0
  min_coverage: 0.5
  min_segments: 10
  # Adapt the segment length when the delays show an orbit whose amplitude
  # exceeds auto_segment_snr times the white-noise level: shorter segments for
  # short orbits, a non-commensurate length when P is near a multiple of it.
  auto_segment: true
  auto_segment_snr: 5.0
  # Prewhiten beat signals of unresolved mode pairs from the affected modes' delays.
  remove_beats: true
  # An unused pick 0.5-1 / segment_length from a used mode, with at least this
  # fraction of its amplitude, is fitted with the modes in every segment (it
  # follows the orbit too); weaker or closer picks are subtracted at their
  # global phase.
  partner_min_ratio: 0.1

detect:
  # Detection (phasemod.detection.DetectConfig): S/N of the highest time-delay
  # peak against the median-based noise; 4.0 flags ~0.3 per cent of simulated
  # single stars (README "Detection").  A peak needs min_cycles_binary cycles in
  # the data to be a `binary`; curvature beyond a line at curvature_alpha (F
  # test) makes a `long_period_candidate`; peaks not common to all modes
  # (consistency_alpha, with consistency_tolerance systematic spread) are
  # spurious and prewhitened (up to max_peaks).
  snr_threshold: 4.0
  min_cycles_binary: 1.5
  curvature_alpha: 1.0e-3
  consistency_alpha: 1.0e-3
  consistency_tolerance: 0.25
  max_peaks: 3
  n_permutations: 0
  min_segments: 10

limits:
  # Period grid [d] of the detection limits (log-spaced).
  porb_min: 10.0
  porb_max: 3000.0
  n_porb: 40

completeness:
  # Injection-recovery grid per target: periods [d], a1 sin i / c from
  # asini_min_factor to asini_max_factor times the threshold amplitude,
  # injections per cell (e and angles drawn as in phasemod.detection.completeness).
  porb_min: 10.0
  porb_max: 3000.0
  n_porb: 12
  n_asini: 10
  asini_min_factor: 0.25
  asini_max_factor: 25.0
  n_per_cell: 10
  # Whole-hound check on the light curve itself (phasemod.detection.injection): this
  # many orbits per not-detected target, a1 sin i / c between these factors times the
  # target's smallest detection limit (~2 s of CPU each).
  lightcurve_injections: 2
  lightcurve_asini_factors: [1.0, 10.0]
  # ... for the first this-many not-detected targets of each batch (a subset:
  # at ~2 s per injection, every target would double a survey's cost).
  lightcurve_targets_per_batch: 2

fit:
  # MCMC orbits (phasemod.fitting.fit_orbit) of `binary` targets, and of
  # `long_period_candidate` ones if include_long_period.  jitter: an extra
  # white-noise term fitted with the orbit (real delays scatter beyond their
  # formal errors, e.g. KIC 9651065 chi2_red ~ 8); a fit is converged when
  # split R-hat < rhat_target and ESS >= ess_target for every parameter,
  # within max_steps per chain (else it is flagged converged = False).
  include_long_period: true
  jitter: true
  n_chains: 4
  n_steps: 2500
  n_burn: 2000
  max_steps: 20000
  rhat_target: 1.01
  ess_target: 400
  max_period_factor: 4.0
  # Sect 4: RV files (rv_path, rv2_path in the targets table) switch on the
  # joint time-delay + RV fit; rv_jitter adds an RV white-noise term [km/s].
  # pb2: auto = split the modes between two stars from their per-mode delays
  # (phasemod.fitting.pb2) and fit both stars when each has a mode at
  # pb2_min_significance sigma; true/false force it on/off (a targets-table
  # `pulsators` column decides per star).
  rv_jitter: true
  pb2: auto
  pb2_min_significance: 5.0
