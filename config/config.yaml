# phasemod survey configuration: the embedded default survey.
#
# Every other setting, its default and its meaning is in
# phasemod/config_schema.yaml (the one place for defaults; listed in
# docs/config.md).  Put a setting here, in a --configfile of your own, or on
# the command line to change it, e.g.
#   snakemake --cores all --config targets=my_targets.csv results=my_results
#   snakemake --cores all --configfile my_survey.yaml

# Targets table (CSV; columns in the README's "Targets table").
targets: config/targets.csv
# Output folder.
results: results
