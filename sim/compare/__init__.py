"""``uavtb compare``: detectors flown through the same closed loop on the same seeds, compared frame by frame
(docs/compare.md). ``core`` flies and compares, ``report`` writes the Markdown/HTML report and plots, ``cli`` adds
the command."""
