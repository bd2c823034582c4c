"""The Hammerstein model: a Prandtl-Ishlinskii hysteresis followed by linear dynamics, and its
exact compensator.

.. math::

    v = H[u] = p_0 u + \\sum_i p_i F_{r_i}[u],\\qquad
    g(k) = -\\sum_{i=1}^{n_a} a_i\\,g(k-i) + \\sum_{j=0}^{n_b-1} b_j\\,v(k-j),\\qquad
    y = g + c

(:ref:`theory §17 <theory-17>`): :math:`y = G(q)[H[u]] + c` with
:math:`G = B(q^{-1})/A(q^{-1})`, :math:`A = 1 + a_1 q^{-1} + \\dots`,
:math:`B = b_0 + b_1 q^{-1} + \\dots`, at the record's sample time. The output at sample k is
the end of the sample during which :math:`v(k)` was held, as for
:class:`~hystcomp.plants.LinearDynamics` (an exact ZOH discretisation of a strictly proper
continuous system has :math:`b_0 \\neq 0` in this convention), so G has relative degree 0 and
its inverse needs no preview. The scale shared by H and G is fixed by a unit static gain of
G, :math:`B(1) = A(1)`: the static loop (the output after the dynamics settle) is
:math:`H + c`. The offset acts after G, so the rest state (all zero) is an equilibrium at
:math:`u = 0`, :math:`y = c`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._kernels import models as _k
from .._validation import as_float, as_vector
from ..contract import Kernel
from ..errors import InversionError, ValidationError
from ..model_io import register_model
from ._base import KernelModel, PIPartModel, check_unit, frozen, lag_pole
from .pi import PIModel

__all__ = ["HammersteinModel", "HammersteinInverse", "StaticHammersteinModel",
           "StaticHammersteinInverse", "unit_gain_numerator"]

#: Relative tolerance of the unit static gain :math:`B(1) = A(1)` the model requires.
GAIN_TOLERANCE = 1e-9


def unit_gain_numerator(a, b) -> np.ndarray:
    """``b`` scaled so that :math:`G = B/A` has unit static gain: :math:`b\\,A(1)/B(1)`.

    Examples
    --------
    >>> unit_gain_numerator([-0.5], [1.0]).tolist()
    [0.5]
    """
    owner = "unit_gain_numerator"
    av = as_vector(a, "a", owner, allow_empty=True)
    bv = as_vector(b, "b", owner)
    gain = float(np.sum(bv))
    if gain == 0.0:
        raise ValidationError(f"b of {owner} must not sum to 0 (no static gain to scale); "
                              f"got {bv.tolist()!r}")
    return bv * ((1.0 + float(np.sum(av))) / gain)


def _radius(poly: np.ndarray) -> float:
    """Largest modulus of the roots of ``poly`` (highest power first); 0 for a constant."""
    return float(np.max(np.abs(np.roots(poly)))) if poly.size > 1 else 0.0


class _Dynamics:
    """The stable dynamics G = B/A at a sample time shared by the Hammerstein models: their
    validation, orders, poles and zeros."""

    a: np.ndarray
    b: np.ndarray

    def _set_dynamics(self, a, b, sample_time: float, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Validate and keep ``a``, ``b`` (stable, unit static gain) and ``sample_time``;
        returns writable copies of ``a`` and ``b`` for the kernel."""
        av = as_vector(a, "a", name, allow_empty=True)
        bv = as_vector(b, "b", name)
        self.a = frozen(av)
        self.b = frozen(bv)
        self.sample_time = as_float(sample_time, "sample_time", name, low=0.0, low_open=True)
        rho = self.pole_radius
        if not rho < 1.0:
            raise ValidationError(f"a of {name} must give stable dynamics (every pole, root of "
                                  f"1 + a_1 z^-1 + ..., inside the unit circle); got the "
                                  f"largest pole modulus {rho!r}")
        gain = float(np.sum(bv)) / (1.0 + float(np.sum(av)))
        if not abs(gain - 1.0) <= GAIN_TOLERANCE:
            raise ValidationError(f"b of {name} must give unit static gain, sum(b) = 1 + sum(a) "
                                  f"(the gain belongs to the hysteresis; scale b with "
                                  f"unit_gain_numerator); got the static gain {gain!r}")
        return av.copy(), bv.copy()

    @property
    def orders(self) -> tuple[int, int]:
        """``(na, nb)``: the lengths of ``a`` and ``b``."""
        return int(self.a.size), int(self.b.size)

    @property
    def poles(self) -> np.ndarray:
        """The poles of G (roots of :math:`z^{n_a} A(z^{-1})`)."""
        return np.roots(np.concatenate(([1.0], self.a))) if self.a.size else np.zeros(0)

    @property
    def zeros(self) -> np.ndarray:
        """The zeros of G (roots of :math:`z^{n_b-1} B(z^{-1})`)."""
        return np.roots(self.b) if self.b.size > 1 else np.zeros(0)

    @property
    def pole_radius(self) -> float:
        """Largest pole modulus of G (< 1: every model here is stable)."""
        return _radius(np.concatenate(([1.0], self.a)))

    @property
    def zero_radius(self) -> float:
        """Largest zero modulus of G (< 1 with :math:`b_0 \\neq 0`: minimum phase, so the
        inverse of G is stable); infinite when :math:`b_0 = 0`."""
        if self.b[0] == 0.0:
            return float("inf")
        return _radius(self.b)

    def _check_minimum_phase(self) -> None:
        """Raise :class:`~hystcomp.errors.InversionError` unless G is minimum phase."""
        rho = self.zero_radius
        if not rho < 1.0:
            raise InversionError(
                f"{type(self).__name__} is not compensable: its dynamics must be minimum phase "
                f"(b_0 != 0 and every zero inside the unit circle) for a stable inverse; got "
                f"b_0 = {float(self.b[0])!r} and the largest zero modulus {rho!r}")


class _Hammerstein(_Dynamics, PIPartModel):
    """Parameters, state and invertibility shared by the model and its compensator."""


    def __init__(self, p0: float, thresholds, weights, a, b, sample_time: float,
                 offset: float = 0.0, *, input_unit: str = "", output_unit: str = "") -> None:
        name = type(self).__name__
        self.play = PIModel(p0, thresholds, weights)
        self.offset = as_float(offset, "offset", name)
        av, bv = self._set_dynamics(a, b, sample_time, name)
        self.input_unit = check_unit(input_unit, "input_unit", name)
        self.output_unit = check_unit(output_unit, "output_unit", name)
        g = self._kernel_play()
        params = (g.thresholds.copy(), g.weights.copy(), g.p0, av, bv,
                  self.offset, self._inverse_form)
        self._kernel = Kernel(_k.hammerstein_step, params,
                              np.zeros(g.n_operators + av.size + bv.size - 1))

    def _fields(self) -> dict[str, Any]:
        h = self.play
        return {"p0": h.p0, "thresholds": h.thresholds, "weights": h.weights, "a": self.a,
                "b": self.b, "sample_time": self.sample_time, "offset": self.offset}

    def check_invertible(self) -> None:
        """Raise :class:`~hystcomp.errors.InversionError` unless H is invertible (p0 > 0,
        every cumulative slope > 0) and G is minimum phase (:math:`b_0 \\neq 0` and every
        zero inside the unit circle: :attr:`zero_radius` < 1)."""
        self.play.check_invertible()
        self._check_minimum_phase()

    is_invertible = PIModel.is_invertible

    def __repr__(self) -> str:
        na, nb = self.orders
        return (f"{type(self).__name__}(n_plays={self.n_operators}, na={na}, nb={nb}, "
                f"sample_time={self.sample_time:g})")


@register_model()
class HammersteinModel(_Hammerstein):
    """Hammerstein model: a classical PI hysteresis H followed by stable linear dynamics G.

    .. math::

        y(k) = g(k) + c,\\qquad
        g(k) = -\\sum_{i=1}^{n_a} a_i\\,g(k-i) + \\sum_{j=0}^{n_b-1} b_j\\,v(k-j),\\qquad
        v = p_0 u + \\sum_i p_i F_{r_i}[u]

    (:ref:`theory §17 <theory-17>`).

    Parameters
    ----------
    p0, thresholds, weights :
        The hysteresis H (a :class:`PIModel` without offset, kept as :attr:`play`).
    a : array_like, shape (na,)
        :math:`a_1..a_{n_a}` (may be empty: no poles); every pole inside the unit circle.
    b : array_like, shape (nb,)
        :math:`b_0..b_{n_b-1}`, ``nb >= 1``, with unit static gain ``sum(b) = 1 + sum(a)``
        (to 1e-9; :func:`unit_gain_numerator` scales a numerator): the gain is H's.
    sample_time : float
        :math:`T_s > 0`, s: the model runs at this sample time only.
    offset : float, default 0
        Output offset c (after G).
    input_unit, output_unit : str

    Notes
    -----
    State ``[z_1 .. z_n, g(k-1) .. g(k-na), v(k-1) .. v(k-nb+1)]``, zero at rest. Compensable
    iff H is invertible and G minimum phase (:meth:`check_invertible`); :meth:`inverse` is the
    exact compensator. Kernel: :func:`hystcomp._kernels.models.hammerstein_step`.

    References
    ----------
    E.-W. Bai, "An optimal two-stage identification algorithm for Hammerstein-Wiener nonlinear
    systems", Automatica 34(3), 1998.

    Examples
    --------
    >>> m = HammersteinModel(1.0, [0.5], [0.0], [-0.5], [0.5], sample_time=0.1)
    >>> m([1.0, 1.0, 1.0]).tolist()
    [0.5, 0.75, 0.875]
    >>> np.allclose(m.inverse()([0.5, 0.75, 0.875]), 1.0)
    True
    """

    def inverse(self) -> "HammersteinInverse":
        """The exact compensator :class:`HammersteinInverse` (units swapped).

        Raises
        ------
        InversionError
            H is not invertible or G is not minimum phase (the message names which).
        """
        self.check_invertible()  # the refusal names the model, not its compensator
        return self._paired(HammersteinInverse)

    def inverse_state(self, state=None) -> np.ndarray:
        """State of :meth:`inverse` matching the model state: H's inverse play state
        (:meth:`PIModel.inverse_state`) and the same past g and v."""
        return self._paired_state(state)


@register_model()
class HammersteinInverse(_Hammerstein):
    """The exact compensator of the :class:`HammersteinModel` with these parameters.

    The stable inverse of G, then the analytical PI inverse (:ref:`theory §3 <theory-3>`,
    :ref:`§17 <theory-17>`):

    .. math::

        v(k) = \\frac{1}{b_0}\\Bigl(g_d(k) + \\sum_{i=1}^{n_a} a_i\\,g_d(k-i)
               - \\sum_{j=1}^{n_b-1} b_j\\,v(k-j)\\Bigr),\\qquad u(k) = H^{-1}[v](k)

    with :math:`g_d = y_d - c`, so that the model driven by :math:`u` outputs :math:`y_d`
    exactly. G has relative degree 0 (module docstring), so no preview of the desired output
    is needed; a minimum-phase G makes the recursion in v stable; no low-pass filter is
    applied (a zero near -1 makes v ring at the Nyquist frequency, decaying as the zero's
    modulus per sample: smooth the reference, or fit a smaller ``nb`` or a tighter
    ``max_zero_radius``). The parameters are those of the forward model
    (units swapped: the input is the desired output).

    Raises
    ------
    InversionError
        At construction, when the forward model is not compensable.
    """

    _inverse_form = True

    def inverse(self) -> HammersteinModel:
        """The forward model this compensator inverts."""
        return self._paired(HammersteinModel)

    def inverse_state(self, state=None) -> np.ndarray:
        """State of the forward model matching this compensator's state."""
        return self._paired_state(state)


def _static_family(model: Any, owner: str):
    """The family of ``model``: a rate-independent forward family with an inverse."""
    from ..model_registry import families, family_of

    fam = family_of(model)
    if fam is None or fam.role != "forward" or "timed" in fam.tags or fam.inverse == "none":
        ok = sorted(f.load("model").__name__ for f in families().values()
                    if f.role == "forward" and "timed" not in f.tags and f.inverse != "none")
        raise TypeError(f"static of {owner} must be a rate-independent forward model with an "
                        f"inverse (one of {', '.join(dict.fromkeys(ok))}); got "
                        f"{type(model).__name__}")
    return fam


class _StaticHammerstein(_Dynamics, KernelModel):
    """Parameters and state shared by :class:`StaticHammersteinModel` and its compensator."""

    _inverse_form = False

    def __init__(self, static, a, b, sample_time: float, offset: float = 0.0, *,
                 input_time_constant: float = 0.0, input_unit: str = "",
                 output_unit: str = "") -> None:
        name = type(self).__name__
        _static_family(static, name)
        self.static = static
        self.offset = as_float(offset, "offset", name)
        av, bv = self._set_dynamics(a, b, sample_time, name)
        self.input_time_constant = as_float(input_time_constant, "input_time_constant", name,
                                            low=0.0)
        self.input_unit = check_unit(input_unit, "input_unit", name)
        self.output_unit = check_unit(output_unit, "output_unit", name)
        if self._inverse_form:
            self.check_invertible()
            sk = static.inverse().kernel(static.inverse_state())
        else:
            sk = static.kernel()
        ns = sk.initial_state.size
        lag = self.input_lag
        self._kernel = Kernel(_k.static_hammerstein(sk.step),
                              (sk.params, ns, av, bv, self.offset, self._inverse_form, lag),
                              np.concatenate((sk.initial_state,
                                              np.zeros(av.size + bv.size - 1 + (lag > 0)))))

    @property
    def input_lag(self) -> float:
        """The pole :math:`e^{-T_s/\\tau_{in}}` of the input lag L (0 for
        :math:`\\tau_{in} = 0`: no lag)."""
        return lag_pole(self.input_time_constant, self.sample_time)

    @property
    def n_static(self) -> int:
        """Length of the static part's state at the start of this model's state."""
        return self.n_state - self.a.size - self.b.size + 1 - (self.input_lag > 0)

    def _fields(self) -> dict[str, Any]:
        """The model-file fields: ``static`` is the static model's, with its ``model_type``."""
        s = self.static
        return {"static": {"model_type": s.model_type, **s.to_dict()}, "a": self.a,
                "b": self.b, "sample_time": self.sample_time, "offset": self.offset,
                "input_time_constant": self.input_time_constant}

    @classmethod
    def from_dict(cls, doc: dict[str, Any]):
        """The model of :meth:`to_dict`'s fields; the file keys are ignored.

        A file without ``input_time_constant`` (written before the input lag) has none (0).

        Raises
        ------
        DataFileError
            A missing or malformed field, or a static model of an unknown type.
        """
        from ..model_io import (nested_model, number_field, number_list, registered_models,
                                str_field)

        model = nested_model(doc, "static", cls.__name__, registered_models())
        tau = number_field(doc, "input_time_constant") if "input_time_constant" in doc else 0.0
        return cls(model, number_list(doc, "a"), number_list(doc, "b"),
                   number_field(doc, "sample_time"), number_field(doc, "offset"),
                   input_time_constant=tau, input_unit=str_field(doc, "input_unit"),
                   output_unit=str_field(doc, "output_unit"))

    def check_invertible(self) -> None:
        """Raise :class:`~hystcomp.errors.InversionError` unless the static part has an
        inverse and G is minimum phase (:attr:`zero_radius` < 1)."""
        check = getattr(self.static, "check_invertible", None)
        if check is not None:
            check()
        self._check_minimum_phase()

    is_invertible = PIModel.is_invertible

    def __repr__(self) -> str:
        na, nb = self.orders
        lag = (f", input_time_constant={self.input_time_constant:g}"
               if self.input_time_constant > 0 else "")
        return (f"{type(self).__name__}({type(self.static).__name__}, na={na}, nb={nb}, "
                f"sample_time={self.sample_time:g}{lag})")


@register_model()
class StaticHammersteinModel(_StaticHammerstein):
    """Hammerstein model over any invertible rate-independent model S: an optional
    first-order input lag L, S, then stable linear dynamics G.

    .. math::

        y(k) = g(k) + c,\\qquad
        g(k) = -\\sum_{i=1}^{n_a} a_i\\,g(k-i) + \\sum_{j=0}^{n_b-1} b_j\\,w(k-j),\\qquad
        w = S[x] - c,\\qquad x(k) = \\lambda\\,x(k-1) + (1 - \\lambda)\\,u(k)

    (:ref:`theory §17 <theory-17>`), G as in :class:`HammersteinModel` (unit static gain, so
    the static loop after the dynamics settle is S's own) and L the ZOH discretisation of
    :math:`1/(1 + \\tau_{in} s)`, :math:`\\lambda = e^{-T_s/\\tau_{in}}` (unit DC gain, the
    output at the end of the sample as for G). A lag before the hysteresis is what dynamics
    after it cannot represent: a coil's lag ahead of the material, or switching fields that
    move outwards by :math:`\\beta|\\dot u|` (to first order the hysteresis of
    :math:`u - \\beta\\dot u \\approx u(t - \\beta)`, :ref:`theory §19 <theory-19>`).

    Parameters
    ----------
    static : model
        S, a fitted model of a rate-independent forward family with an inverse (``mpi``,
        ``gpi``, ``kp``, ...); its offset and gain are the model's.
    a : array_like, shape (na,)
        :math:`a_1..a_{n_a}` (may be empty); every pole inside the unit circle.
    b : array_like, shape (nb,)
        :math:`b_0..b_{n_b-1}`, ``nb >= 1``, with ``sum(b) = 1 + sum(a)`` (to 1e-9).
    sample_time : float
        :math:`T_s > 0`, s.
    offset : float, default 0
        c: the level G starts from at rest (the rest state, all past g and w zero, is an
        equilibrium where S outputs c); it does not change the settled output.
    input_time_constant : float, default 0
        :math:`\\tau_{in} \\ge 0`, s, of L; 0: no lag (the model is S then G, bitwise).
    input_unit, output_unit : str

    Notes
    -----
    State ``[S's state, g(k-1) .. g(k-na), w(k-1) .. w(k-nb+1)]``, then ``x(k-1)`` with an
    input lag; S's rest state, then zeros at rest (the lag at rest at u = 0). Kernel:
    :func:`hystcomp._kernels.models.static_hammerstein` over S's kernel (one kernel for :meth:`step` and batch runs). :meth:`inverse` is the exact
    compensator.

    Examples
    --------
    >>> m = StaticHammersteinModel(PIModel(1.0, [0.5], [0.0]), [-0.5], [0.5], sample_time=0.1)
    >>> m([1.0, 1.0, 1.0]).tolist()
    [0.5, 0.75, 0.875]
    >>> np.allclose(m.inverse()([0.5, 0.75, 0.875]), 1.0)
    True
    """

    def inverse(self) -> "StaticHammersteinInverse":
        """The exact compensator :class:`StaticHammersteinInverse` (units swapped).

        Raises
        ------
        InversionError
            S has no inverse or G is not minimum phase.
        """
        self.check_invertible()
        return StaticHammersteinInverse(self.static, self.a, self.b, self.sample_time,
                                        self.offset,
                                        input_time_constant=self.input_time_constant,
                                        input_unit=self.output_unit,
                                        output_unit=self.input_unit)

    def inverse_state(self, state=None) -> np.ndarray:
        """State of :meth:`inverse` matching the model state: S's ``inverse_state`` of its
        part and the same past g and w."""
        s = self._checked_state(state, True)
        ns = self.n_static
        return np.concatenate((self.static.inverse_state(s[:ns]), s[ns:]))


@register_model()
class StaticHammersteinInverse(_StaticHammerstein):
    """The exact compensator of the :class:`StaticHammersteinModel` with these parameters:
    the stable inverse of G, then S's inverse, then the lead that inverts the input lag
    (:ref:`theory §17 <theory-17>`):

    .. math::

        w(k) = \\frac{1}{b_0}\\Bigl(g_d(k) + \\sum_{i=1}^{n_a} a_i\\,g_d(k-i)
               - \\sum_{j=1}^{n_b-1} b_j\\,w(k-j)\\Bigr),\\qquad x(k) = S^{-1}[w + c](k),
        \\qquad u(k) = \\frac{x(k) - \\lambda\\,x(k-1)}{1 - \\lambda}

    with :math:`g_d = y_d - c` (no lead without a lag, :math:`\\lambda = 0`). The lead is
    exact (L has relative degree 0) and stable; it amplifies what changes in one sample by
    :math:`1/(1 - \\lambda)`, so the command is as smooth as the reference. As for
    :class:`HammersteinInverse`, no preview is needed and a minimum-phase G keeps the
    recursion stable; S's inverse is ``static.inverse()`` (exact,
    or by bisection for ``kp``), started from ``static.inverse_state()``. The parameters are
    those of the forward model (units swapped).

    Raises
    ------
    InversionError
        At construction, when the forward model is not compensable.
    """

    _inverse_form = True

    def inverse(self) -> StaticHammersteinModel:
        """The forward model this compensator inverts."""
        return StaticHammersteinModel(self.static, self.a, self.b, self.sample_time,
                                      self.offset,
                                      input_time_constant=self.input_time_constant,
                                      input_unit=self.output_unit,
                                      output_unit=self.input_unit)
