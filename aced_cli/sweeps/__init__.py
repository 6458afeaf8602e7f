"""Many runs launched: ``aced sweep``'s grid env x variant x seed, one ``aced train`` process per run.

``plan`` lists the runs and what their folders hold, ``preflight`` checks them before any starts,
``launch`` starts one, ``backends`` run them (a local pool or Ray), ``status`` shows how far they are
(``outcome``: the counts it shows, and the result) and ``sweep`` runs it all. It reads run folders
through ``runs``, and never imports ``results``.
"""
