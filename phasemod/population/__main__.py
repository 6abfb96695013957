"""Population statistics of a finished survey from its results folder, outside the workflow.

    python -m phasemod.population RESULTS [--figures DIR] [--prefix P] [--tables DIR] [--configfile YAML]

reads ``RESULTS/catalogue/{targets,candidates,completeness,detection_limits}.parquet`` and the chain
files under ``RESULTS/chains/``, and writes the population figures into ``--figures`` (default
``RESULTS/figures/population``) as ``{prefix}{name}.png``, the tables into ``--tables`` if given,
and prints the headline numbers.  The settings are the survey's (``--configfile``: a survey config
whose ``population``, ``seed``, ``m1`` and ``completeness`` sections are used; default: the schema's).
The README's population figures of the default survey are made with

    .venv/bin/snakemake --cores all --config results=results
    .venv/bin/python -m phasemod.population results --figures docs/figures --prefix population_
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from phasemod.config import defaults
from phasemod.population.draws import chain_files
from phasemod.population.plots import population_figures
from phasemod.population.statistics import population_tables
from phasemod.tables import read_table, write_table

__all__ = ["main"]


def main(argv=None) -> dict:
    """Command-line entry point; returns the tables."""
    parser = argparse.ArgumentParser(prog="python -m phasemod.population", description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="the survey's results folder")
    parser.add_argument("--figures", type=Path, default=None, help="output folder of the figures")
    parser.add_argument("--prefix", default="", help="prefix of the figure file names")
    parser.add_argument("--tables", type=Path, default=None, help="also write the tables (Parquet) here")
    parser.add_argument("--configfile", type=Path, default=None, help="survey config (YAML)")
    args = parser.parse_args(argv)
    given = yaml.safe_load(args.configfile.read_text()) if args.configfile else {}
    config = defaults()
    for key, value in (given or {}).items():  # the survey's settings over the schema's, section by section
        config[key] = {**config[key], **value} if isinstance(value, dict) and isinstance(config.get(key), dict) \
            else value
    cat = args.results / "catalogue"
    frames = {name: read_table(cat / f"{name}.parquet")
              for name in ("targets", "candidates", "completeness", "detection_limits")}
    tables = population_tables(frames["targets"], frames["candidates"], frames["completeness"],
                               frames["detection_limits"], config["population"], chain_files([args.results / "chains"]),
                               seed=int(config["seed"]), default_m1=float(config["m1"]),
                               injected_eccentricity=config["completeness"]["eccentricity"],
                               min_cycles_binary=float(config["detect"]["min_cycles_binary"]))
    paths = population_figures(tables, args.figures or args.results / "figures" / "population", args.prefix)
    if args.tables:
        for name, value in tables.items():
            if isinstance(value, tuple):
                write_table(value[0], args.tables / f"{name}.parquet", {"stage": "population"}, value[1])
    summary = tables["summary"][0].set_index("item")["value"]
    print(f"{int(summary['candidates_counted'])} candidates counted; binary fraction "
          f"{summary['total_fraction']:.3f} -{summary['total_fraction_err_minus']:.3f} "
          f"+{summary['total_fraction_err_plus']:.3f}; figures: {', '.join(str(p) for p in paths.values())}")
    return tables


if __name__ == "__main__":
    main()
