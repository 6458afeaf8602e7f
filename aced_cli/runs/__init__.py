"""Run folders read and named: what the sweep and the result commands share, below both.

``folders`` finds and reads run folders (what ``aced train --out`` writes), ``variants`` names runs
by the settings they change, and ``grid`` reads and writes a sweep folder's sweep.json. Nothing here
imports ``sweeps``, ``results``, ``benchmark`` or ``cli``.
"""
