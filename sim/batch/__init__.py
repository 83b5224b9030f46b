"""Batch runs (docs/batch.md): scenario regression suites (``uavtb regress``) and Monte Carlo encounter sweeps
(``uavtb sweep``) on local processes or Ray, with a resumable SQLite results store and reports."""
