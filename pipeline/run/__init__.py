"""Running simulations: batches, sweeps and the sweep's worker processes.

The only stage that imports ``simulators``; imports ``pipeline.store``, ``eventlog`` and
``pipeline.errors``, never SQL, analysis or outputs (tests/test_layout.py).
"""
