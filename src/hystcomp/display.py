"""Rich display of results in Jupyter: a summary table and the result's figure.

:class:`RichDisplay` is a mixin: a result class that has a ``plot()`` returning a matplotlib
``Figure`` gains ``_repr_html_`` (which Jupyter calls to show an object) by inheriting from it.
The table lists the result's scalar attributes, its ``metrics`` with units (``mse`` in the
output unit squared, ``rmse``/``mae``/``max_abs_error`` in the output unit, ``*_percent`` in
%) and short arrays; a class may refine it with ``_summary_rows()``. The figure is embedded as
an inline PNG. matplotlib is imported only when a result is displayed.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import io
import math
from typing import Any

import numpy as np

__all__ = ["RichDisplay", "metric_unit"]

#: Arrays up to this length are listed in the summary table.
_SHORT_ARRAY = 6


def metric_unit(name: str, unit: str) -> str:
    """The unit of the metric ``name`` for signals in ``unit`` ("" when unknown)."""
    if name.endswith("percent"):
        return "%"
    if not unit:
        return ""
    if name == "mse":
        return f"{unit}²"
    if name in ("rmse", "mae", "max_abs_error"):
        return unit
    return ""


def _format(value: Any) -> str | None:
    """A short text for a scalar, string or short array; None for anything else."""
    if isinstance(value, (bool, np.bool_, str)):
        return str(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        v = float(value)
        return str(int(value)) if isinstance(value, (int, np.integer)) else (
            f"{v:.6g}" if math.isfinite(v) else str(v))
    if isinstance(value, np.ndarray) and value.ndim == 1 and 0 < value.size <= _SHORT_ARRAY:
        return "[" + ", ".join(f"{float(v):.6g}" for v in value) + "]"
    return None


class RichDisplay:
    """Mixin giving a result class ``_repr_html_``: summary table + ``self.plot()`` figure."""

    def _output_unit(self) -> str:
        unit = getattr(self, "output_unit", None)
        if unit is None:
            unit = getattr(getattr(self, "model", None), "output_unit", "")
        return unit or ""

    def _summary_rows(self) -> list[tuple[str, str, str]]:
        """``(name, value, unit)`` rows: metrics first, then scalar and short-array fields."""
        rows: list[tuple[str, str, str]] = []
        unit = self._output_unit()
        for name, value in (getattr(self, "metrics", None) or {}).items():
            text = _format(value)
            if text is not None:
                rows.append((name, text, metric_unit(name, unit)))
        fields = ([f.name for f in dataclasses.fields(self)] if dataclasses.is_dataclass(self)
                  else list(vars(self)))
        for name in fields:
            if name == "metrics" or name.startswith("_"):
                continue
            text = _format(getattr(self, name))
            if text is not None:
                rows.append((name, text, ""))
        return rows

    def _repr_html_(self) -> str:
        body = "".join(f"<tr><td>{html.escape(n)}</td><td>{html.escape(v)}</td>"
                       f"<td>{html.escape(u)}</td></tr>" for n, v, u in self._summary_rows())
        table = ("<table><thead><tr><th>quantity</th><th>value</th><th>unit</th></tr></thead>"
                 f"<tbody>{body}</tbody></table>")
        buf = io.BytesIO()
        self.plot().savefig(buf, format="png", dpi=80)
        img = base64.b64encode(buf.getvalue()).decode("ascii")
        return (f"<div><strong>{html.escape(type(self).__name__)}</strong>{table}"
                f'<img src="data:image/png;base64,{img}"/></div>')
