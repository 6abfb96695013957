"""Population statistics of a finished survey (issue 19): from the candidate list to binary fractions.

Modules, in the order the statistics are built:

* :mod:`~phasemod.population.config`: the ``population`` settings;
* :mod:`~phasemod.population.geometry`: a1 sin i / c from masses, m2 from f(M), isotropic inclinations;
* :mod:`~phasemod.population.sensitivity`: each target's completeness over (P, a1 sin i / c), averaged
  over a bin of companions;
* :mod:`~phasemod.population.eccentricity`: the completeness of eccentric orbits (their first harmonic);
* :mod:`~phasemod.population.draws`: posterior draws of each candidate (chains or catalogue quantiles);
* :mod:`~phasemod.population.fraction`: the binary fraction of a bin as a posterior;
* :mod:`~phasemod.population.statistics`: every table of the ``population`` rule;
* :mod:`~phasemod.population.columns`: their column metadata;
* :mod:`~phasemod.population.plots`, :mod:`~phasemod.population.html`,
  :mod:`~phasemod.population.candidate_pages`: figures, the summary and candidate-table pages, one page
  per candidate;
* :mod:`~phasemod.population.outputs`: everything the ``population`` rule writes;
* :mod:`~phasemod.population.synthetic`: synthetic catalogues with known answers (tests, benchmarks);
* :mod:`~phasemod.population.crossmatch`: our catalogue against a published one, by KIC.
"""
