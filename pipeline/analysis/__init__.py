"""Stage 3, analysis: the paper's tables, paired differences, analytics and comparisons,
all read through SQL.

Imports ``pipeline.sql``, ``pipeline.store``, ``eventlog`` and ``pipeline.errors``
(tests/test_layout.py).
"""
