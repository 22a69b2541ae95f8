"""Stage 4, outputs: figures, the report, the rerun viewer, terminal/CSV/JSON rendering and
atomic file writes.

Imports ``pipeline.analysis``, ``pipeline.sql``, ``pipeline.store``, ``eventlog`` and
``pipeline.errors`` (tests/test_layout.py).
"""
