"""Bridges from hystcomp to other libraries (optional extras).

:mod:`hystcomp.interop.control`
    python-control: plants, controllers and closed loops as discrete
    ``control.NonlinearIOSystem`` objects, and :class:`~hystcomp.plants.LinearDynamics` to and
    from ``control.ss`` / ``control.tf`` (extra ``[control]``).
"""
