"""Compiled numba kernels: plain float64 loops with explicit state and no validation.

This package is the only place that imports numba. Public wrappers validate their arguments and
call these kernels; a streaming ``step`` calls the same ``*_run`` kernel as the batch path with a
one-sample input, so streaming, batch and chunked evaluation are bitwise identical.
"""
