# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Takagi–Sugeno scheduling of the impedance (M_d, B_d, K_d) (thesis chapter V.2).

Inputs (any subset, declared in ``config/fuzzy.yaml``): ``force`` = :math:`|F_{obs}|` (N),
``force_rate`` = :math:`d|F_{obs}|/dt` (N/s), ``closest_range`` = the smallest sonar reading (m).
Each input has membership functions; rule :math:`i` fires with the product (or minimum) of the
memberships of its antecedents, :math:`w_i`, and proposes constant consequents
:math:`(M_i, K_i, \zeta_i)` (zero-order TS). The output is the weighted mean

.. math::  M_d = \frac{\sum w_i M_i}{\sum w_i},\quad K_d = \frac{\sum w_i K_i}{\sum w_i},\quad
           \zeta = \frac{\sum w_i \zeta_i}{\sum w_i},\quad B_d = 2 \zeta \sqrt{M_d K_d}

so the damping follows the scheduled inertia and stiffness and stays near critical
(:math:`\zeta \approx 1`). Weak force: stiff tracking; strong force: soft, light reference that
deviates quickly. When no rule fires the ``default`` consequent is used.

``scheduled_axes: path_normal`` makes the impedance anisotropic in the frame of the desired path
(tangent t along :math:`\dot X_d`, normal n): the scheduled :math:`(M_d, B_d, K_d)` acts on the
normal only, the tangent keeps the fixed stiff ``along_path`` impedance

.. math::  Z_d = Z_t\, t t^T + Z_d(|F_{obs}|)\, n n^T

so a soft phase lets the reference leave the path sideways without lagging along it (the
obstacle force ahead also opposes the motion); see :meth:`.ImpedanceFilter.step_path_frame`.
"""

import dataclasses
import math
from pathlib import Path
from typing import Optional, Tuple, Union

from omni_mm.params import ConfigError, from_mapping, load_yaml, param, validate

INPUTS = ('force', 'force_rate', 'closest_range')
SHAPES = {'triangle': 3, 'trapezoid': 4, 'gaussian': 2, 'left': 2, 'right': 2}
SCHEDULED_AXES = ('all', 'path_normal')


@dataclasses.dataclass(frozen=True)
class MembershipFunction:
    """
    One fuzzy set of an input.

    Shapes: ``triangle`` (a, b, c); ``trapezoid`` (a, b, c, d); ``gaussian`` (mean, sigma);
    ``left`` shoulder (a, b): 1 below a, 0 above b; ``right`` shoulder (a, b): 0 below a,
    1 above b.
    """

    label: str = param('', 'name of the set, used by the rules')
    shape: str = param('triangle', 'shape of the membership function', choices=tuple(SHAPES))
    points: Tuple[float, ...] = param((0.0, 0.5, 1.0), 'break points (or mean, sigma)',
                                      min_length=2)

    def __post_init__(self):
        """Validate the shape's points (count, order, positive width)."""
        validate(self, f'set {self.label!r}')
        p = self.points
        if not self.label:
            raise ConfigError('membership function: empty label')
        if len(p) != SHAPES[self.shape]:
            raise ConfigError(f'set {self.label!r}: {self.shape} needs {SHAPES[self.shape]} '
                              f'points, got {len(p)}')
        if self.shape == 'gaussian':
            if p[1] <= 0.0:
                raise ConfigError(f'set {self.label!r}: sigma must be > 0, got {p[1]}')
        elif list(p) != sorted(p) or p[-1] <= p[0]:
            raise ConfigError(f'set {self.label!r}: points must be increasing, got {list(p)}')

    def __call__(self, x: float) -> float:
        """Return the membership degree of x, in [0, 1]."""
        p = self.points
        if self.shape == 'triangle':
            a, b, c = p
            if x == b:
                return 1.0
            if a < x < b:
                return (x - a) / (b - a)
            if b < x < c:
                return (c - x) / (c - b)
            return 0.0
        if self.shape == 'trapezoid':
            a, b, c, d = p
            if x < a or x > d:
                return 0.0
            if x < b:
                return (x - a) / (b - a)
            if x <= c:
                return 1.0
            return (d - x) / (d - c)
        if self.shape == 'gaussian':
            return math.exp(-0.5 * ((x - p[0]) / p[1]) ** 2)
        a, b = p
        rising = 0.0 if x <= a else 1.0 if x >= b else (x - a) / (b - a)
        return rising if self.shape == 'right' else 1.0 - rising


@dataclasses.dataclass(frozen=True)
class FuzzyInput:
    """One input variable and its fuzzy sets."""

    name: str = param('force', 'input variable', choices=INPUTS)
    sets: Tuple[MembershipFunction, ...] = param((), 'fuzzy sets of this input', min_length=1)

    def __post_init__(self):
        """Validate; labels must be unique."""
        validate(self, f'input {self.name!r}')
        labels = [s.label for s in self.sets]
        if len(set(labels)) != len(labels):
            raise ConfigError(f'input {self.name!r}: duplicate set labels {labels}')


@dataclasses.dataclass(frozen=True)
class Consequent:
    """Impedance proposed by a rule (zero-order TS)."""

    mass_kg: float = param(2.0, 'M_d', unit='kg', low=0.0, high=1e4, low_open=True)
    stiffness_n_per_m: float = param(40.0, 'K_d', unit='N/m', low=0.0, high=1e6)
    damping_ratio: float = param(1.0, 'zeta, B_d = 2 zeta sqrt(M_d K_d)', low=0.0, high=10.0)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'consequent')


@dataclasses.dataclass(frozen=True)
class FuzzyRule:
    """``IF <input> IS <set> AND ... THEN (M_d, K_d, zeta)``."""

    when: Tuple[str, ...] = param((), 'antecedents, each "input is set"', min_length=1)
    then: Consequent = dataclasses.field(default_factory=Consequent)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'rule')


@dataclasses.dataclass(frozen=True)
class FuzzyParams:
    """The whole Takagi–Sugeno system of ``config/fuzzy.yaml``."""

    inputs: Tuple[FuzzyInput, ...] = param((), 'input variables', min_length=1)
    rules: Tuple[FuzzyRule, ...] = param((), 'rule base', min_length=1)
    t_norm: str = param('product', 'AND operator', choices=('product', 'min'))
    default: Consequent = dataclasses.field(default_factory=Consequent)
    rate_filter_s: float = param(0.1, 'time constant of the first-order filter on d|F|/dt',
                                 unit='s', low=0.0, high=10.0)
    scheduled_axes: str = param('all', 'axes the scheduled impedance acts on: all (isotropic) '
                                'or path_normal (normal of the desired path; the tangent keeps '
                                'along_path)', choices=SCHEDULED_AXES)
    along_path: Consequent = dataclasses.field(default_factory=Consequent)

    def __post_init__(self):
        """Validate, and check that every antecedent names a declared input and set."""
        validate(self, 'fuzzy')
        names = [i.name for i in self.inputs]
        if len(set(names)) != len(names):
            raise ConfigError(f'fuzzy.inputs: duplicate inputs {names}')
        for k, rule in enumerate(self.rules):
            for text in rule.when:
                parse_antecedent(text, self.inputs, where=f'fuzzy.rules[{k}]')

    @classmethod
    def load(cls, path: Optional[Union[str, Path]] = None) -> 'FuzzyParams':
        """
        Load the ``fuzzy:`` section of ``path`` (default: installed config/fuzzy.yaml).

        :raises ConfigError: naming the file and the entry when something is wrong
        """
        if path is None:
            from omni_mm.resources import config_path
            path = config_path('fuzzy.yaml')
        data = load_yaml(Path(path)) or {}
        if not isinstance(data, dict) or 'fuzzy' not in data:
            raise ConfigError(f'{path}: no "fuzzy:" section')
        try:
            return from_mapping(cls, data['fuzzy'], where='fuzzy')
        except ConfigError as error:
            raise ConfigError(f'{path}: {error}') from None


def parse_antecedent(text: str, inputs: Tuple[FuzzyInput, ...],
                     where: str = 'rule') -> Tuple[int, int]:
    """
    Return (input index, set index) of an antecedent ``"force is weak"``.

    :raises ConfigError: when the text is malformed or names an unknown input or set
    """
    words = text.split()
    if len(words) != 3 or words[1].lower() != 'is':
        raise ConfigError(f'{where}: antecedent {text!r} must read "<input> is <set>"')
    for i, var in enumerate(inputs):
        if var.name == words[0]:
            for j, mf in enumerate(var.sets):
                if mf.label == words[2]:
                    return i, j
            raise ConfigError(f'{where}: input {words[0]!r} has no set {words[2]!r} '
                              f'(sets: {[s.label for s in var.sets]})')
    raise ConfigError(f'{where}: unknown input {words[0]!r} '
                      f'(declared: {[v.name for v in inputs]})')


class FuzzyImpedance:
    """Closed-form evaluator of the TS system, with the force-rate filter as its only state."""

    def __init__(self, params: FuzzyParams):
        self.params = params
        self._names = tuple(v.name for v in params.inputs)
        self._rules = tuple(
            (tuple(parse_antecedent(t, params.inputs) for t in r.when),
             r.then.mass_kg, r.then.stiffness_n_per_m, r.then.damping_ratio)
            for r in params.rules)
        self._product = params.t_norm == 'product'
        self.reset()

    def reset(self) -> None:
        """Forget the force history (rate estimate)."""
        self._last_force = None
        self.force_rate = 0.0

    @property
    def along_path(self) -> Tuple[float, float, float]:
        """Return the fixed (M_t, B_t, K_t) of the path tangent (``path_normal`` schedule)."""
        c = self.params.along_path
        return (c.mass_kg, 2.0 * c.damping_ratio * math.sqrt(c.mass_kg * c.stiffness_n_per_m),
                c.stiffness_n_per_m)

    @property
    def path_normal_only(self) -> bool:
        """Return True when the schedule acts on the path normal only (anisotropic)."""
        return self.params.scheduled_axes == 'path_normal'

    @property
    def input_names(self) -> Tuple[str, ...]:
        """Return the declared input names, in order."""
        return self._names

    def evaluate(self, force: float = 0.0, force_rate: float = 0.0,
                 closest_range: float = float('inf')) -> Tuple[float, float, float]:
        """
        Return (M_d, B_d, K_d) for the given inputs (stateless).

        :param force: |F_obs|, N
        :param force_rate: d|F_obs|/dt, N/s
        :param closest_range: smallest sonar reading, m (inf: no echo)
        """
        values = {'force': force, 'force_rate': force_rate, 'closest_range': closest_range}
        degrees = [[mf(values[var.name]) for mf in var.sets] for var in self.params.inputs]
        total = sm = sk = sz = 0.0
        for antecedents, m, k, z in self._rules:
            if self._product:
                w = 1.0
                for i, j in antecedents:
                    w *= degrees[i][j]
            else:
                w = min(degrees[i][j] for i, j in antecedents)
            total += w
            sm += w * m
            sk += w * k
            sz += w * z
        if total < 1e-12:
            d = self.params.default
            sm, sk, sz, total = d.mass_kg, d.stiffness_n_per_m, d.damping_ratio, 1.0
        mass, stiffness, zeta = sm / total, sk / total, sz / total
        return mass, 2.0 * zeta * math.sqrt(mass * stiffness), stiffness

    def update(self, force: float, dt: float,
               closest_range: float = float('inf')) -> Tuple[float, float, float]:
        """
        Update the filtered force rate with a new |F_obs| and return (M_d, B_d, K_d).

        :param force: |F_obs| at this tick, N
        :param dt: time since the previous tick, s
        :param closest_range: smallest sonar reading, m
        """
        if self._last_force is not None and dt > 0.0:
            raw = (force - self._last_force) / dt
            tau = self.params.rate_filter_s
            alpha = dt / (tau + dt) if tau > 0.0 else 1.0
            self.force_rate += alpha * (raw - self.force_rate)
        self._last_force = force
        return self.evaluate(force, self.force_rate, closest_range)
