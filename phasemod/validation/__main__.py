"""``python -m phasemod.validation``: score a validation survey and write its report."""

from phasemod.validation.report import main

raise SystemExit(main())
