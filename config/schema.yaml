$schema: "https://json-schema.org/draft/2020-12/schema"
description: phasemod survey configuration
type: object
additionalProperties: false
required: [targets, results, seed, batch_size, filter, frequencies, timedelays]
properties:
  targets: {type: string, description: targets table (CSV)}
  results: {type: string, description: output folder}
  seed: {type: integer, minimum: 0}
  batch_size: {type: integer, minimum: 1}
  m1: {type: number, exclusiveMinimum: 0, default: 1.8}
  validation:
    type: object
    description: score the survey as a hare-and-hounds validation (rules/validation.smk)
    additionalProperties: false
    properties:
      report: {type: string, description: Markdown report written by the rule validation}
      figures: {type: string, description: folder of its figures}
  simulate:
    type: object
    additionalProperties: false
    properties:
      defaults: {type: object}
  ingest:
    type: object
    additionalProperties: false
    properties:
      flux_column: {type: string, enum: [pdcsap, sap, PDCSAP_FLUX, SAP_FLUX]}
      quality_bitmask: {type: [string, integer]}
      clip_sigma: {type: [number, "null"], exclusiveMinimum: 0}
      clip_window_days: {type: number, exclusiveMinimum: 0}
      min_span_days: {type: number, minimum: 0}
  mast:
    type: object
    additionalProperties: false
    properties:
      base_url: {type: string}
      cache_dir: {type: string}
      timeout: {type: number, exclusiveMinimum: 0}
      retries: {type: integer, minimum: 0}
      backoff: {type: number, minimum: 0}
      max_workers: {type: integer, minimum: 1}
  filter:
    type: object
    additionalProperties: false
    required: [cutoff, width, n_protect]
    properties:
      cutoff: {type: number, exclusiveMinimum: 0}
      width: {type: number, exclusiveMinimum: 0}
      n_protect: {type: integer, minimum: 0}
  frequencies:
    type: object
    additionalProperties: false
    required: [fmin, fmax, max_modes, min_snr, noise_width]
    properties:
      fmin: {type: number, minimum: 0}
      fmax: {type: number, exclusiveMinimum: 0}
      max_modes: {type: integer, minimum: 1}
      min_snr: {type: number, minimum: 0}
      noise_width: {type: number, exclusiveMinimum: 0}
  timedelays:
    type: object
    additionalProperties: false
    required: [segment_length, min_coverage, min_segments]
    properties:
      segment_length: {type: number, exclusiveMinimum: 0}
      min_coverage: {type: number, minimum: 0, maximum: 1}
      min_segments: {type: integer, minimum: 1}
      auto_segment: {type: boolean, default: true}
      auto_segment_snr: {type: number, minimum: 0, default: 5.0}
      remove_beats: {type: boolean, default: true}
      partner_min_ratio: {type: number, minimum: 0, default: 0.1}
  detect:
    type: object
    additionalProperties: false
    properties:
      snr_threshold: {type: number, exclusiveMinimum: 0}
      fmin_cycles: {type: number, exclusiveMinimum: 0}
      fmax: {type: ["number", "null"]}
      oversample: {type: number, exclusiveMinimum: 0}
      weighted: {type: boolean}
      mask_harmonics: {type: integer, minimum: 0}
      min_cycles_binary: {type: number, minimum: 0}
      curvature_degree: {type: integer, minimum: 2}
      curvature_alpha: {type: number, exclusiveMinimum: 0, maximum: 1}
      consistency_alpha: {type: number, minimum: 0, maximum: 1}
      consistency_tolerance: {type: number, minimum: 0}
      consistency_antiphase: {type: boolean}
      max_peaks: {type: integer, minimum: 0}
      n_permutations: {type: integer, minimum: 0}
      min_segments: {type: integer, minimum: 1}
  limits:
    type: object
    additionalProperties: false
    properties:
      porb_min: {type: number, exclusiveMinimum: 0}
      porb_max: {type: number, exclusiveMinimum: 0}
      n_porb: {type: integer, minimum: 2}
  completeness:
    type: object
    additionalProperties: false
    properties:
      porb_min: {type: number, exclusiveMinimum: 0}
      porb_max: {type: number, exclusiveMinimum: 0}
      n_porb: {type: integer, minimum: 1}
      asini_min: {type: ["number", "null"]}
      asini_max: {type: ["number", "null"]}
      asini_min_factor: {type: number, exclusiveMinimum: 0}
      asini_max_factor: {type: number, exclusiveMinimum: 0}
      n_asini: {type: integer, minimum: 1}
      n_per_cell: {type: integer, minimum: 1}
      eccentricity: {type: object}
      lightcurve_injections: {type: integer, minimum: 0}
      lightcurve_targets_per_batch: {type: integer, minimum: 0}
      lightcurve_asini_factors:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
  fit:
    type: object
    additionalProperties: false
    properties:
      include_long_period: {type: boolean}
      jitter: {type: boolean}
      gradient: {type: boolean}
      n_chains: {type: integer, minimum: 2}
      n_steps: {type: integer, minimum: 100}
      n_burn: {type: integer, minimum: 0}
      max_steps: {type: integer, minimum: 100}
      rhat_target: {type: number, exclusiveMinimum: 1}
      ess_target: {type: number, exclusiveMinimum: 0}
      max_period_factor: {type: number, exclusiveMinimum: 0}
      rv_jitter: {type: boolean}
      pb2: {enum: [auto, true, false]}
      pb2_min_significance: {type: number, exclusiveMinimum: 0}
      n_bins: {type: ["integer", "null"], minimum: 2}
