"""Stage 3, analysis: the paper's tables, paired differences, analytics and comparisons,
all read through SQL; their intervals, tests and power from one statistics module
(``stats``, on SciPy).

Imports ``pipeline.sql``, ``pipeline.store``, ``eventlog`` and ``pipeline.errors``
(tests/test_layout.py).
"""
