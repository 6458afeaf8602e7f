"""Timing: ``aced bench``'s update and env step rates (``bench``) and its choice of BLAS kernels
(``blas_kernels``). It builds agents and trainers directly, and imports neither ``sweeps`` nor
``results``.
"""
