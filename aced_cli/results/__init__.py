"""Results read from run folders: ``aced report``, ``plot``, ``info`` and ``collect``.

``report`` builds Table 3's figures, ``tables`` prints them, ``stats`` gives the intervals over seeds,
``aggregate`` the statistics across tasks, ``plot`` the learning curves, ``info`` one run at a glance
and ``collect`` copies finished runs into a results tree. It reads run folders through ``runs``, and
never imports ``sweeps``.
"""
