"""Reports of a run: PNGs a person reads at a glance and one self-contained ``report.html``.

``rhino-hil report LOG.csv -o DIR`` (:mod:`.cli`) reads a per-cycle CSV log with its side files
(``.meta.json`` from the logger, ``.run.json`` from :mod:`.runinfo`), derives the series
(:mod:`.data`), draws them with matplotlib's Agg canvas (:mod:`.figures`) and writes the page
(:mod:`.build`).  ``rhino-hil run ... --report DIR`` and ``rhino-hil scenario run ... --report DIR``
do the same at the end of the run (:func:`.cli.finish_run`).

The package imports nothing heavy itself (``rhino-hil --help`` stays quick): import the
submodules (``rhino_hil.report.build`` ...).
"""
