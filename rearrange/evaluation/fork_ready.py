"""Imported last by the evaluation workers' fork server (``parallel.WORKER_PRELOAD``), after the
modules the workers need, for its one effect: ``gc.freeze()``, Python's documented step before
forking. Every object imported so far leaves the collector's sight, so a forked worker never
writes to their headers (their memory pages stay shared with the server), and the server's own
exit at the end of an evaluation skips the full collections over them (docs/scaling.md measures it)."""

import gc

gc.freeze()
