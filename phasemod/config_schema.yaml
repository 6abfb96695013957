$schema: "https://json-schema.org/draft/2020-12/schema"
# The one place where phasemod's survey settings and their defaults live.
# phasemod.config reads it (defaults, validation); the workflow validates its
# config against it (rules/common.smk); docs/config.md is generated from it.
# Every setting has a default and a description; a section's default is {}
# so that its settings' defaults fill in.
description: phasemod survey configuration
type: object
additionalProperties: false
properties:
  targets:
    type: string
    description: Targets table (CSV; columns in the README's "Targets table"). The workflow needs it (config/config.yaml).
  results:
    type: string
    description: Output folder. The workflow needs it (config/config.yaml).
  seed:
    type: integer
    minimum: 0
    default: 2016
    description: Seed of every random draw (simulation, MCMC, injections), combined with the target id.
  batch_size:
    type: integer
    minimum: 1
    default: 50
    description: >-
      Targets per batch job, as an upper mean: batches are made from the target ids (README "Running a
      survey"), so they hold between half and all of this many on average. One Python process handles a
      whole batch per stage; each job costs ~3 s of start-up (measured with full batches: 9 per cent
      overhead at 50, 27 per cent at 10; docs/performance).
  job_memory_mb:
    type: [number, "null"]
    exclusiveMinimum: 0
    default: 2000
    description: >-
      Memory of one batch job [MB = 1e6 bytes]: the SLURM profile's smallest per-batch mem_mb (2000, ingest
      and filter). Before each target, every stage estimates from its number of points (and the batch's light
      curves it holds) what the job will need (phasemod.survey.memory, docs/robustness.md); a target that
      would not fit becomes a `failed` row with the reason instead of the whole batch job being killed for
      running out of memory. A full Kepler short-cadence star (2 million points) is estimated at ~1.6 GB
      (measured peaks below 1 GB). null = no check (ingest.max_points still is).
  m1:
    type: number
    exclusiveMinimum: 0
    default: 1.8
    description: Primary mass [Msun] of a target whose targets-table row gives none (the paper's 1.8 Msun).
  validation:
    type: object
    additionalProperties: false
    description: >-
      Score the survey as a hare-and-hounds validation (rules/validation.smk); the rule exists only when
      this section is given (config/validation.yaml).
    properties:
      report:
        type: string
        default: docs/validation.md
        description: Markdown report written by the rule `validation`.
      figures:
        type: string
        default: docs/validation
        description: Folder of the report's figures.
  simulate:
    type: object
    additionalProperties: false
    default: {}
    properties:
      defaults:
        type: object
        default: {}
        description: >-
          Defaults for `source = simulate` rows: any phasemod.simulate.StarSpec field; a row's own
          columns take precedence. Besides the three below, e.g. the real-star effects (all off unless
          given; phasemod.simulate.StarSpec): wander_fraction, wander_delay_rms [s], wander_timescale [d],
          wander_amp_frac (intrinsic phase and amplitude wander of a fraction of the modes, each mode its
          own process), pair_fraction, pair_amp_ratio, pair_separation_min / _max [c/d] (unresolved close
          pairs), combinations, comb_coupling [1/mmag] (combination frequencies of the strongest modes).
        properties:
          noise_mmag:
            type: number
            minimum: 0
            default: 0.2
            description: White noise per cadence [mmag].
          spectrum:
            enum: [typical, radial3, realistic]
            default: typical
            description: >-
              Kind of pulsation spectrum (phasemod.simulate.SPECTRUM_KINDS): typical = the strongest
              n_modes of a schematic l <= l_max spectrum; radial3 = three radial overtones; realistic =
              every mode of l <= l_max with Kepler-like amplitudes (n_modes ignored).
          n_modes:
            type: [integer, string]
            minimum: 1
            pattern: "^all$"
            default: 10
            description: >-
              Modes of a typical spectrum kept (the strongest), or "all" = every mode of the spectrum (the
              crowding experiments). A row's own n_modes (a number) takes precedence; an empty cell takes
              this. (null is refused: it used to read as missing, i.e. 12 modes.)
  ingest:
    type: object
    additionalProperties: false
    default: {}
    properties:
      flux_column:
        enum: [pdcsap, sap, PDCSAP_FLUX, SAP_FLUX]
        default: pdcsap
        description: Kepler and TESS (SPOC, TESS-SPOC) FITS flux column.
      quality_bitmask:
        type: [string, integer]
        default: default
        description: Kepler quality flags masked; "default" = 121199, the bits a careful user masks.
      tess_quality_bitmask:
        type: [string, integer]
        default: default
        description: >-
          TESS quality flags (QUALITY) masked, in SPOC, TESS-SPOC and QLP files; "default" = 17087, lightkurve's
          default (attitude tweak, safe mode, coarse point, Earth point, Argabrightening, momentum dump, manual
          exclude, impulsive outlier, bad calibration); "hard" = 24255 (also cosmic rays and stray light),
          "hardest" = 65535, "none" = 0, or an integer.
      qlp_flux_column:
        enum: [sap, kspsap, SAP_FLUX, KSPSAP_FLUX]
        default: sap
        description: >-
          Flux of QLP FFI light curves: SAP_FLUX (as lightkurve's default) or the detrended KSPSAP_FLUX
          (DET_FLUX from sector 56). flux_column chooses PDCSAP_FLUX / SAP_FLUX of SPOC and TESS-SPOC files.
      clip_sigma:
        type: [number, "null"]
        exclusiveMinimum: 0
        default: 5.0
        description: Robust outlier clipping [sigma] on residuals from a running median (null = none).
      clip_window_days:
        type: number
        exclusiveMinimum: 0
        default: 1.0
        description: Window of that running median [d].
      min_span_days:
        type: number
        minimum: 0
        default: 50.0
        description: Minimum time span [d] of a usable light curve.
      max_file_mb:
        type: number
        exclusiveMinimum: 0
        default: 200.0
        description: >-
          Largest input file accepted, decompressed [MB = 1e6 bytes]: a FITS file's headers are checked
          against it before its data is read (and it must end with its last HDU: trailing bytes are a bad
          download), a text file as it streams. Kepler long-cadence quarters are ~0.5 MB, short-cadence
          months ~5 MB.
      max_points:
        type: integer
        minimum: 1
        default: 2500000
        description: >-
          Most points (input rows, all files together) one target may have. A larger target is a `failed`
          row naming this setting: at ingest, as soon as its files pass the cap, and again at every later
          stage, long before a batch job could run out of memory. The default admits a full Kepler
          short-cadence star (~2 million points); `python benchmarks/bench_memory.py` measures the peak memory.
  mast:
    type: object
    additionalProperties: false
    default: {}
    properties:
      base_url:
        type: string
        default: https://archive.stsci.edu/pub/kepler/lightcurves
        description: Archive root, in its Kepler light-curve folder layout.
      tess_base_url:
        type: string
        default: https://archive.stsci.edu/missions/tess
        description: Archive root of the TESS mission tree; SPOC light curves (2 min, 20 s) of `tic` rows are in tid/s{sector}/{tic16 in four parts}/.
      hlsp_base_url:
        type: string
        default: https://archive.stsci.edu/hlsps
        description: Archive root of the high-level science products; the FFI light curves of TESS-SPOC (tess-spoc/s{sector}/target/...) and QLP (qlp/s{sector}/...).
      tess_products:
        type: array
        items:
          enum: [spoc, tess-spoc, qlp]
        default: [spoc, tess-spoc, qlp]
        description: TESS products looked for, in order of preference; each sector takes the first that has the star (SPOC 2-min before the FFI light curves).
      tess_sectors:
        type: [string, "null"]
        default: null
        description: Sectors searched for `tic` rows without a `sectors` column (e.g. "14-26;40-41"); null = 1 to tess_max_sector (one listing per sector and product, so give the sectors where known).
      tess_max_sector:
        type: integer
        minimum: 1
        default: 100
        description: Last sector searched when no sectors are given.
      tess_fast:
        type: boolean
        default: false
        description: Also download SPOC 20-s light curves (*_fast-lc.fits, ~6 times the size of the 2-min files; the reader then keeps the 20-s data of that sector).
      cache_dir:
        type: string
        default: resources/mast
        description: Local cache of downloaded files (shared by surveys).
      timeout:
        type: number
        exclusiveMinimum: 0
        default: 60.0
        description: Timeout of one network read [s] (each wait for data; deadline bounds the whole request).
      deadline:
        type: number
        exclusiveMinimum: 0
        default: 600.0
        description: Overall limit of one request, connection to last byte [s]; a response still arriving is cut off (and retried). 600 s lets a 30-MB file come at 50 kB/s.
      max_file_mb:
        type: number
        exclusiveMinimum: 0
        default: 200.0
        description: Largest response accepted [MB = 1e6 bytes]; larger (announced or counted) is refused, not retried. Kepler long-cadence files are ~0.5 MB, TESS 20-s files up to ~30 MB.
      retries:
        type: integer
        minimum: 0
        default: 4
        description: Retries of a failed transfer, with exponential backoff (not of certificate failures, redirects from https to http or oversize files).
      backoff:
        type: number
        minimum: 0
        default: 1.0
        description: First backoff [s], doubled at each retry; each wait is drawn between half and all of it (jitter).
      max_backoff:
        type: number
        minimum: 0
        default: 60.0
        description: Longest wait between retries [s]; a 429/503 whose Retry-After asks for longer is not retried.
      max_workers:
        type: integer
        minimum: 1
        default: 4
        description: Parallel transfers per target.
      stale_part_age:
        type: number
        minimum: 0
        default: 900.0
        description: An unlocked .part file (a killed download's) last written longer ago than this [s] is removed; keep it above timeout.
      offline:
        type: boolean
        default: false
        description: "Read the cache only, never open a connection: for compute nodes without internet. Fill the cache first on a node with internet (`snakemake download`); a star not in the cache is then a failed row."
  filter:
    type: object
    additionalProperties: false
    default: {}
    properties:
      cutoff:
        type: number
        exclusiveMinimum: 0
        default: 5.0
        description: High-pass filter (paper Sect 2.2.1) half-transmission frequency [c/d].
      width:
        type: number
        exclusiveMinimum: 0
        default: 2.0
        description: Its transition width [c/d].
      n_protect:
        type: integer
        minimum: 0
        default: 10
        description: Strong modes protected from edge leakage.
  frequencies:
    type: object
    additionalProperties: false
    default: {}
    properties:
      fmin:
        type: number
        minimum: 0
        default: 5.0
        description: Lower edge of the mode search band [c/d] (paper 5-44).
      fmax:
        type: number
        exclusiveMinimum: 0
        default: 44.0
        description: Upper edge of the mode search band [c/d].
      max_modes:
        type: integer
        minimum: 1
        default: 10
        description: At most this many modes are extracted.
      min_snr:
        type: number
        minimum: 0
        default: 10.0
        description: Amplitude S/N a mode needs, against the mean residual amplitude within noise_width.
      noise_width:
        type: number
        exclusiveMinimum: 0
        default: 2.0
        description: Width [c/d] of the window of that noise level.
  timedelays:
    type: object
    additionalProperties: false
    default: {}
    properties:
      segment_length:
        type: number
        exclusiveMinimum: 0
        default: 10.0
        description: Segment length [d] (paper 10 d), adapted to the orbit when auto_segment is on.
      min_coverage:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: Minimum fraction of cadences present in a segment.
      min_segments:
        type: integer
        minimum: 1
        default: 10
        description: Minimum number of segments of a usable time-delay curve.
      auto_segment:
        type: boolean
        default: true
        description: >-
          Adapt the segment length when the delays show an orbit: shorter segments for short orbits, a
          non-commensurate length when P is near a multiple of it.
      auto_segment_snr:
        type: number
        minimum: 0
        default: 5.0
        description: Amplitude, in units of the white-noise level, an orbit needs to adapt the segments.
      remove_beats:
        type: boolean
        default: true
        description: Prewhiten beat signals of unresolved mode pairs from the affected modes' delays.
      partner_min_ratio:
        type: number
        minimum: 0
        default: 0.1
        description: >-
          An unused pick 0.5-1 / segment_length from a used mode, with at least this fraction of its
          amplitude, is fitted with the modes in every segment (it follows the orbit too); weaker or
          closer picks are subtracted at their global phase.
      min_orbital_period:
        type: number
        exclusiveMinimum: 0
        default: 2.0
        description: >-
          Shortest orbit [d] whose phase-modulation sidelobes (picks at nu +- k/P of the modes) are
          recognised and kept in the light curve; subtracting them would delete the orbit from the delays.
      modulated_neighbours:
        type: boolean
        default: true
        description: >-
          Measure the delays twice: in the second pass no unused pick within 1 / segment_length of a
          measured mode is subtracted at a fixed phase. A pick at nu +- k/P of a used mode, for the
          orbit the first pass's delays show, is kept as that orbit's sidelobe; the other neighbours
          are subtracted phase-modulated by the first pass's mean delays (they carry the orbit too).
      noise_model:
        type: boolean
        default: true
        description: >-
          Give each mode's delays its measured errors (white scale and excess scatter, such as intrinsic
          phase wander or beats, measured against the other modes) before they are averaged and searched.
  detect:
    type: object
    additionalProperties: false
    default: {}
    properties:
      snr_threshold:
        type: number
        exclusiveMinimum: 0
        default: 4.0
        description: S/N of the highest time-delay peak, against the median-based noise, of a detection.
      fmin_cycles:
        type: number
        exclusiveMinimum: 0
        default: 1.0
        description: Lowest searched frequency, in cycles per data span.
      fmax:
        type: [number, "null"]
        default: null
        description: Highest searched frequency [c/d]; null = 1/(2 segment) - 1/span.
      oversample:
        type: number
        minimum: 1
        default: 10.0
        description: Frequency grid points per resolution element 1/span.
      weighted:
        type: boolean
        default: true
        description: Weight the spectrum and fits by 1/tau_err^2.
      mask_harmonics:
        type: integer
        minimum: 1
        default: 10
        description: Harmonics of the peak masked from the noise estimate.
      min_cycles_binary:
        type: number
        minimum: 0
        default: 1.5
        description: Cycles in the data a peak needs to be a `binary` (else `long_period_candidate`).
      curvature_degree:
        type: integer
        minimum: 2
        default: 3
        description: Degree of the polynomial tested against a straight line.
      curvature_alpha:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 1.0e-3
        description: False-alarm probability of the curvature F test (`long_period_candidate`).
      consistency_alpha:
        type: number
        minimum: 0
        maximum: 1
        default: 1.0e-3
        description: A peak whose per-mode coefficients disagree at p below this is spurious (prewhitened).
      consistency_tolerance:
        type: number
        minimum: 0
        default: 0.25
        description: Relative systematic spread between the modes' signals tolerated on top of their errors.
      consistency_antiphase:
        type: boolean
        default: true
        description: Accept modes that show the signal in antiphase (PB2 binaries).
      null_noise:
        type: boolean
        default: false
        description: >-
          Measure each time-delay peak against the star's own orbit-free noise at that frequency (the modes'
          deviations from their common signal, combined with random signs), not only against the median
          noise of the spectrum: red noise (modes wandering in phase) then does not pass as an orbit.
          Off by default until calibrated at survey scale (docs/detection.md).
      null_fap:
        type: number
        minimum: 0
        maximum: 1
        default: 1.0e-2
        description: >-
          A coherent time-delay peak is a detection only if its false-alarm probability against the star's
          own orbit-free curves (each mode's deviation from the other modes, with every mode's response to
          the common signal fitted at once, combined with random signs: the star's red noise, beats and
          leakage, without the orbit) is below this; 0 switches the test off.  Calibrated on 1035
          realistic simulated single stars, 60 binaries and 161 binaries near each star's detection limit
          (S/N 4-10 by construction; docs/detection.md, 2026-12-24 evening): singles flagged 3 (0.29 per
          cent) at 1e-2, 1 at 5e-3 to 1e-3, 0 at 3e-4; near-limit binaries found 51, 47, 36, 29 per cent
          at 1e-2, 5e-3, 1e-3, 3e-4.  The default 1e-2 is the threshold with at most 0.3 per cent of singles
          flagged and the best completeness.  The real KIC 9651065 has 1e-10.
      null_draws:
        type: integer
        minimum: 10
        default: 100
        description: Orbit-free curves (random sign patterns) drawn for that false-alarm probability.
      beat_fraction:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: >-
          A time-delay peak is a beat, not an orbit, when at least this share of its phase modulation (the
          modes' chi^2 at the peak) lies in modes whose segment amplitudes swing at the same frequency by as
          much as their phases (a beat with an unresolved neighbour, such as a rotational multiplet component,
          moves both; an orbit moves only the phase); a beat is prewhitened like a peak not common to all
          modes.  0 switches the test off.
      beat_am_snr:
        type: number
        minimum: 0
        default: 4.0
        description: >-
          S/N of a mode's amplitude modulation at the peak frequency (against the mean of its amplitude
          spectrum nearby) from which that mode counts as beating.
      sign_blind_fap:
        type: number
        minimum: 0
        maximum: 1
        default: 1.0e-3
        description: >-
          False-alarm probability below which the sign-blind search (the modes' delay powers added, for two
          pulsating stars whose delays cancel in the mean) makes a binary, when the coherent search found
          none and the modes show the signal in both signs; 0 switches it off.
      max_peaks:
        type: integer
        minimum: 1
        default: 3
        description: At most this many spurious peaks are prewhitened.
      n_permutations:
        type: integer
        minimum: 0
        default: 0
        description: Permutations of the permutation FAP (0 = analytic FAP only).
      min_segments:
        type: integer
        minimum: 5
        default: 10
        description: Fewer usable segments make the target `unsuitable`.
  limits:
    type: object
    additionalProperties: false
    default: {}
    properties:
      porb_min:
        type: number
        exclusiveMinimum: 0
        default: 10.0
        description: Shortest period [d] of the detection-limit grid (log-spaced).
      porb_max:
        type: number
        exclusiveMinimum: 0
        default: 3000.0
        description: Longest period [d] of that grid.
      n_porb:
        type: integer
        minimum: 2
        default: 40
        description: Periods of that grid.
  completeness:
    type: object
    additionalProperties: false
    default: {}
    description: Injection-recovery of orbits into each target's own delay curve.
    properties:
      porb_min:
        type: number
        exclusiveMinimum: 0
        default: 10.0
        description: Shortest period [d] of the grid (log-spaced cells).
      porb_max:
        type: number
        exclusiveMinimum: 0
        default: 3000.0
        description: Longest period [d] of the grid.
      n_porb:
        type: integer
        minimum: 1
        default: 12
        description: Period cells.
      asini_min:
        type: [number, "null"]
        default: null
        description: Smallest a1 sin i / c [s]; null = asini_min_factor x the threshold amplitude.
      asini_max:
        type: [number, "null"]
        default: null
        description: Largest a1 sin i / c [s]; null = asini_max_factor x the threshold amplitude.
      asini_min_factor:
        type: number
        exclusiveMinimum: 0
        default: 0.25
        description: Smallest a1 sin i / c in units of the amplitude of a peak at the S/N threshold.
      asini_max_factor:
        type: number
        exclusiveMinimum: 0
        default: 25.0
        description: Largest a1 sin i / c in the same units.
      n_asini:
        type: integer
        minimum: 1
        default: 10
        description: a1 sin i / c cells (log-spaced).
      n_per_cell:
        type: integer
        minimum: 1
        default: 10
        description: Injections per cell.
      eccentricity:
        type: object
        default: {distribution: uniform, low: 0.0, high: 0.8}
        description: Distribution of the injected eccentricities (phasemod.detection.completeness.draw_values).
      varpi:
        type: object
        default: {distribution: uniform, low: 0.0, high: 6.283185307179586}
        description: Distribution of the injected varpi [rad].
      phi_p:
        type: object
        default: {distribution: uniform, low: 0.0, high: 1.0}
        description: Distribution of the injected periastron phases [0, 1).
      harmonics_tol:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-4
        description: Relative size of the last harmonic kept in the eq 12 series of an injected orbit.
  injections:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      Whole-hound check (phasemod.detection.injection): orbits injected into the light curves of
      not-detected targets and recovered by the survey's own hound (frequencies, delays, detection).
    properties:
      per_target:
        type: integer
        minimum: 0
        default: 2
        description: Orbits injected per target (0 = no whole-hound injections).
      targets_per_batch:
        type: [integer, "null"]
        minimum: 0
        default: 2
        description: >-
          The first this-many not-detected targets of each batch get them; null = every not-detected
          target. Each injection is one run of the hound and the detection on the light curve
          (0.56 CPU s per injection on 16 realistic simulated Kepler stars, docs/performance/detection.md).
      asini_factors:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [1.0, 10.0]
        description: a1 sin i / c range of the injections, in units of the target's smallest detection limit.
  population:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      Completeness-corrected population statistics of a finished survey (phasemod.population, rule
      `population`): binary fraction against orbital period and companion mass, the e-P diagram, f(M) and
      mass-ratio distributions.
    properties:
      porb_bins:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        default: [10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0]
        description: >-
          Edges [d] of the period bins of the binary fraction (increasing); within a bin periods are taken
          as log-uniform. The first and last edges are also the period range of the fraction against m2.
      m2_bins:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        default: [0.0125, 0.08, 0.2, 0.5, 1.0, 2.0]
        description: >-
          Edges [Msun] of the companion-mass bins of the binary fraction (increasing; 0.0125-0.08 is the
          brown-dwarf range).
      m2_range:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
        default: [0.08, 2.0]
        description: >-
          Companion masses [Msun] counted in the binary fraction against period (stellar companions by
          default): the fraction is that of targets with a companion of m2 in this range in each period bin.
      m2_prior:
        enum: [log_uniform, uniform]
        default: log_uniform
        description: >-
          Distribution of m2 assumed within a mass bin (and within m2_range) when a target's completeness
          is averaged over it, and when the unknown inclination of a detected single-lined binary is
          marginalised (isotropic orientations) to give its m2.
      n_draws:
        type: integer
        minimum: 1
        default: 200
        description: >-
          Posterior draws per candidate (from its MCMC chains where the file exists, else from the
          catalogue's 15.9/50/84.1 per cent points as a split normal), each with an isotropic inclination;
          the fraction's posterior is the mixture over draws.
      use_chains:
        type: boolean
        default: true
        description: Draw candidates' orbits from their chain files (results/chains/*/<target>.npz) where present.
      n_cosi:
        type: integer
        minimum: 2
        default: 24
        description: Inclination points (uniform in cos i) of the isotropic average of a target's completeness.
      n_sub:
        type: integer
        minimum: 1
        default: 8
        description: Quadrature points per bin, in log P and in m2, of that average.
      converged_only:
        type: boolean
        default: false
        description: Count only candidates whose fit converged (else every binary with a candidate row).
      min_completeness:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.001
        description: >-
          Floor of a detected target's bin-averaged completeness (a detection where the injections found
          none would otherwise make the fraction's likelihood zero); counted in n_floored.
      eccentricity:
        type: [object, "null"]
        default: null
        description: >-
          Eccentricities assumed for a companion whose e is unknown (the completeness of a bin), as
          completeness.eccentricity (e.g. {distribution: beta, a: 0.867, b: 3.03}); null = the injections'
          own completeness.eccentricity. An orbit of eccentricity e is found as a circular one of a1 sin i / c
          times the first harmonic's xi_1(e, varpi) (phasemod.population.eccentricity); a candidate's own
          completeness uses its fitted e.
      n_ecc:
        type: integer
        minimum: 1
        default: 4
        description: Amplitude factors (quantiles of xi_1 over those eccentricities and varpi) of that average.
      long_period:
        type: boolean
        default: true
        description: >-
          Add a row "P > span / detect.min_cycles_binary" to fraction_period: the long_period_candidate
          targets (fewer than detect.min_cycles_binary cycles in the data, or curvature; fitted or not)
          over the searched targets, uncorrected (a lower limit). Unfitted ones (fit.include_long_period
          false) are in no other bin.
  figures:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      Per-target figures of the detect stage that cost drawing time (issue 18: drawn only where they
      help a person).
    properties:
      vetting:
        enum: [candidates, all, none]
        default: candidates
        description: >-
          Which targets get a vetting figure (results/figures/vetting/{batch}/{target}_vetting.png,
          phasemod.survey.plots.vetting_figure: the light curve's amplitude spectrum with the modes used,
          left out, sidelobes and close pairs marked; each mode's delays, their weighted mean and the
          detection's curve; the time-delay periodogram with the threshold, the peak and the FAP; the
          sign-blind statistic for a sign-blind detection). candidates = detection status binary or
          long_period_candidate; all = every target with a detection row; none = no vetting figure
          (~0.5 s each on a laptop core).
      vetting_sample:
        type: integer
        minimum: 0
        default: 1
        description: >-
          ... and, unless vetting is none, this many other targets of each batch (not_detected first, in
          the batch's order), so that the non-detections can be looked at too.
      limits:
        enum: [candidates, all, none]
        default: candidates
        description: >-
          Which targets get a detection-limit figure and a completeness map
          (results/figures/batches/{batch}/{target}_limits.png and {target}_completeness.png,
          phasemod.survey.plots.plot_detection_limit and plot_completeness), chosen as for vetting;
          all = every target with limits (on request: a few tenths of a second of CPU per figure,
          two figures per target). Every target's limits and completeness are in
          detection_limits.parquet and completeness.parquet, and in figures/survey_limits.png,
          whichever is chosen.
      limits_sample:
        type: integer
        minimum: 0
        default: 1
        description: >-
          ... and, unless limits is none, this many other targets of each batch (not_detected first, in
          the batch's order; the same target as the vetting sample while the two samples are equal).
  fit:
    type: object
    additionalProperties: false
    default: {}
    description: MCMC orbits (phasemod.fitting) of `binary` targets and, with include_long_period, of `long_period_candidate` ones.
    properties:
      include_long_period:
        type: boolean
        default: true
        description: Also fit `long_period_candidate` targets.
      jitter:
        type: boolean
        default: false
        description: >-
          Fit an extra white-noise term s [s] with the orbit, added to the delay errors in quadrature
          (real delays scatter beyond their formal errors, e.g. KIC 9651065 chi2_red ~ 8). Off by default
          since the error scale (next) does this job for the effective errors of the time-delay stage
          and can also shrink them; with both on, k and s trade off along a ridge and the sampler mixes
          more slowly (their rms gates convergence).
      error_scale:
        type: boolean
        default: true
        description: >-
          Fit a factor k of the delay errors with the orbit (errors sqrt(k^2 sigma^2 + jitter^2), ln k
          uniform on 0.1-10): the time-delay stage's errors can be too large as well as too small for a
          star, and only a factor can shrink them (docs/performance/fitting.md, coverage).
      asini_prior:
        enum: [modified_jeffreys, uniform]
        default: modified_jeffreys
        description: >-
          Prior of a1 sin i / c (and a2 sin i / c): modified Jeffreys 1 / (asini + a0), log-uniform above
          the knee a0 = median delay error x sqrt(2 / n) and uniform below it, or uniform (which favours
          large orbits: posterior medians of a1 sin i / c high by 0.2-0.5 sigma at low S/N,
          docs/performance/fitting.md).
      gradient:
        type: boolean
        default: true
        description: Fit a linear trend of the delays (a slow frequency drift) with the orbit.
      instrument_zero_points:
        type: boolean
        default: true
        description: >-
          Joint Kepler + TESS delays (an `instrument` column): one zero point per instrument in the orbit
          fit, integrated out (passbands shift a mode's phase; docs/tess.md); false = one for both.
          Joint PM + RV and PB2 fits have one zero point either way.
      zero_point_width:
        type: [number, "null"]
        exclusiveMinimum: 0
        default: null
        description: Gaussian prior width [s] of each instrument's offset (null = flat, the offset unknown).
      n_chains:
        type: integer
        minimum: 2
        default: 4
        description: Independent chains.
      n_steps:
        type: integer
        minimum: 100
        default: 2500
        description: Production steps per chain.
      n_burn:
        type: integer
        minimum: 0
        default: 2000
        description: Burn-in steps per chain.
      max_steps:
        type: integer
        minimum: 100
        default: 20000
        description: >-
          Most steps per chain before the fit is flagged `converged = False`, unless the run is on its
          way to the targets (max_extension).
      rhat_target:
        type: number
        exclusiveMinimum: 1
        default: 1.01
        description: A fit is converged when the split R-hat of every parameter is below this ...
      ess_target:
        type: number
        exclusiveMinimum: 0
        default: 400
        description: ... and the effective sample size of every parameter at least this.
      de_fraction:
        type: number
        minimum: 0
        maximum: 1
        default: 0.0
        description: >-
          Share of the MCMC steps that are differential-evolution moves (a scaled difference of two
          burn-in states, ter Braak & Vrugt 2008), the others Gaussian random-walk steps; the archive is
          frozen for production, so production is exact Metropolis-Hastings. 0 = random walk only (the
          default: in the first-harmonic parametrisation DE moves did not mix faster,
          docs/performance/fitting.md).
      max_readapt:
        type: integer
        minimum: 0
        default: 2
        description: >-
          Most unconverged production runs whose chains spread beyond what the proposal was built for
          that are turned into burn-in (proposal adapted again, production restarted); their steps count
          towards max_steps.
      max_extension:
        type: number
        minimum: 1
        default: 3.0
        description: >-
          A run not converged at max_steps whose chains agree (R-hat < 1.05) and whose smallest ESS,
          growing in proportion to its steps, would meet ess_target within this many times max_steps
          goes on up to that; runs far from the targets stop at max_steps. 1 = always stop at max_steps.
      max_period_factor:
        type: number
        exclusiveMinimum: 0
        default: 4.0
        description: Longest period searched, in units of the data span.
      n_bins:
        type: [integer, "null"]
        minimum: 2
        default: null
        description: Phase-bin the delays into this many bins before sampling (null = no binning).
      rv_jitter:
        type: boolean
        default: true
        description: Fit an RV white-noise term [km/s] in joint time-delay + RV fits (Sect 4).
      pb2:
        enum: [auto, true, false]
        default: auto
        description: >-
          auto = split the modes between two stars from their per-mode delays (phasemod.fitting.pb2) and
          fit both stars when each has a mode at pb2_min_significance sigma; true/false force it on/off
          (a targets-table `pulsators` column decides per star).
      pb2_min_significance:
        type: number
        exclusiveMinimum: 0
        default: 5.0
        description: Significance [sigma] of a mode's orbit for the PB2 split.
