"""The one registry of model types (ROS-free): what ``lfd fit``, the learner node, the
fitting pipeline and the model files know about each kind of model.

Each :class:`ModelType` names the type once (``"dmp"``, ``"cartesian_dmp"``, ``"seds"``,
``"gmr"``, ``"jtds"``, ``"assistance"``: the ``--model`` choice, the ``model_type``
parameter and the ``type`` field of model files), points at its class (``"module:Class"``,
imported when first needed), says how it is fitted, and lists the hyperparameters it
exposes. A hyperparameter's default is read from the class's ``__init__`` signature
(scikit-learn style), so it is written once, in the class; a pipeline default that differs
from the class default is stated in its :class:`Hyperparameter` here, as is the default of
one that only the fitter reads (:attr:`Hyperparameter.fitter_only`: ``k_selection``, how
SEDS and GMR choose K). Everything else is derived:

* :mod:`lfd_ros.models.serialization` looks classes up by ``type`` (and old spellings,
  :attr:`ModelType.aliases`);
* :mod:`lfd_ros.pipeline` validates and fits with :meth:`ModelType.resolve` and
  :attr:`ModelType.fitter`;
* ``lfd fit`` builds ``--model`` and one flag per :func:`shared_hyperparameters` entry;
* the learner node declares one parameter per :func:`shared_hyperparameters` entry, and a
  test checks ``config/learner.yaml`` against them;
* a type fitted from more than the state lists its :class:`Channel` s (the assistance's
  ``reference`` and ``force``): the pipeline reads and attaches them, ``lfd fit`` has a
  ``--<channel>-topic`` flag and the learner a ``<channel>_topic`` parameter for each
  (:func:`shared_channels`).

Models that expose a hyperparameter of the same name (``n_weights`` of both DMPs) share one
flag and one learner parameter, so they must agree on its type and default.

>>> from lfd_ros.models import registry
>>> registry.model_names()
('dmp', 'cartesian_dmp', 'seds', 'gmr', 'jtds', 'assistance', 'lpvds')
>>> registry.get("seds").defaults()
{'n_components': 5, 'k_selection': 'reproduction', 'objective': 'mse'}
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from lfd_ros.data.demonstration import DemonstrationSet
from lfd_ros.models.base import MotionModel

#: ``n_weights`` / ``n_components`` value meaning "choose automatically" (for the models
#: whose :class:`Hyperparameter` has ``automatic`` set).
AUTO = 0
#: Model type of a :class:`~lfd_ros.pipeline.FitConfig`, ``lfd fit`` and the learner when
#: none is given.
DEFAULT_MODEL = "dmp"


class _FromClass:
    """Marker default: read the default from the model class's ``__init__`` signature."""

    def __repr__(self) -> str:
        return "FROM_CLASS"


FROM_CLASS: Any = _FromClass()

#: ``fitter(model_type, hyperparameters, demonstrations, random_state)`` → the fitted model
#: and details for the fit summary. ``hyperparameters`` are resolved (every exposed one,
#: validated, by registry name).
Fitter = Callable[
    ["ModelType", dict[str, Any], DemonstrationSet, "int | None"],
    tuple[MotionModel, dict[str, Any]],
]


@dataclass(frozen=True)
class Hyperparameter:
    """One hyperparameter a model type exposes to ``lfd fit`` and the learner.

    Attributes
    ----------
    name : str
        Registry name: the ``FitConfig`` hyperparameter, the learner parameter and (with
        ``-`` for ``_``) the ``lfd fit`` flag.
    description : str
        What it is, in a few words (units included).
    argument : str
        The model class's ``__init__`` argument it sets ("" = ``name``).
    default : object
        Pipeline default; :data:`FROM_CLASS` (the usual case) reads it from the class.
    minimum, maximum : float or None
        Bounds of a number (inclusive); None = unbounded.
    choices : tuple of str
        Allowed strings; empty = the ``Literal`` annotation of the class argument, if any.
    automatic : str
        For integers: how 0 (:data:`AUTO`) chooses the value, e.g. "DTW elbow"; "" = 0 is
        not allowed.
    fitter_only : bool
        Read by the model type's :attr:`ModelType.fitter` only, not an argument of the
        model class (e.g. how an automatic value is chosen): it states its ``default`` (and
        ``choices``) here, and :meth:`ModelType.new_model` does not pass it.
    """

    name: str
    description: str
    argument: str = ""
    default: Any = FROM_CLASS
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    automatic: str = ""
    fitter_only: bool = False

    @property
    def class_argument(self) -> str:
        """The ``__init__`` argument of the model class this hyperparameter sets."""
        return self.argument or self.name


@dataclass(frozen=True)
class ResolvedHyperparameter:
    """A hyperparameter with its default and choices resolved, for one model type or merged
    over every model type that exposes the name (:func:`shared_hyperparameters`).

    Attributes
    ----------
    name : str
    default : object
        Its type is the hyperparameter's type (int, float, str or bool).
    description : str
        :attr:`Hyperparameter.description` with the choices, if any.
    models : tuple of str
        Model types exposing it.
    minimum, maximum : float or None
        Bounds of a number other than :data:`AUTO`.
    choices : tuple of str
    automatic : tuple of (str, str)
        ``(model type, how)`` for the types where 0 means "choose automatically".
    """

    name: str
    default: Any
    description: str
    models: tuple[str, ...]
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    automatic: tuple[tuple[str, str], ...] = ()

    @property
    def kind(self) -> type:
        """Type of the values: ``int``, ``float``, ``str`` or ``bool``."""
        return type(self.default)

    @property
    def automatic_for(self) -> tuple[str, ...]:
        """Model types for which 0 means "choose automatically"."""
        return tuple(model for model, _ in self.automatic)

    @property
    def help(self) -> str:
        """One line for ``lfd fit --help``, the learner parameter and config/learner.yaml:
        the description, the models and what 0 means where it applies."""
        automatic = "".join(f"; {AUTO} = automatic for {model}: {how}"
                            for model, how in self.automatic)
        return f"{self.description} [{', '.join(self.models)}]{automatic}"

    @property
    def lowest(self) -> float | None:
        """Smallest accepted number, counting :data:`AUTO` where it applies."""
        if self.automatic and self.minimum is not None:
            return min(AUTO, self.minimum)
        return self.minimum

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is not valid ("<name> must be …, got …"), or None when it is."""
        if self.kind is str:
            if not isinstance(value, str):
                return f"{self.name} must be a string, got {value!r}"
            if self.choices and value not in self.choices:
                return f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}"
            return None
        if self.kind is bool:
            return None if isinstance(value, bool) else (
                f"{self.name} must be true or false, got {value!r}")
        accepted = int if self.kind is int else (int, float)
        if isinstance(value, accepted) and not isinstance(value, bool) \
                and (self.lowest is None or value >= self.lowest) \
                and (self.maximum is None or value <= self.maximum):
            return None
        wanted = "an integer" if self.kind is int else "a number"
        automatic = f", or {AUTO} for automatic" if self.automatic else ""
        return f"{self.name} must be {wanted} {self.range_text()}{automatic}, got {value!r}"

    def range_text(self) -> str:
        """The bounds other than :data:`AUTO` as text, e.g. "in [1, 100000]" or ">= 0"."""
        low, high = self.minimum, self.maximum
        if low is not None and high is not None:
            return f"in [{low:g}, {high:g}]"
        if low is not None:
            return f">= {low:g}"
        return f"<= {high:g}" if high is not None else "(any value)"


def fit_with_constructor(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, dict[str, Any]]:
    """The default :data:`Fitter`: ``Class(**hyperparameters).fit(demonstrations)``, with
    ``random_state`` when the class takes one; no details."""
    model = model_type.new_model(hyperparameters, random_state)
    return model.fit(demonstrations), {}  # type: ignore[attr-defined]


@dataclass(frozen=True)
class Channel:
    """A second recorded signal a model type is fitted from, besides the state: its topic
    is read like the state's and attached as extra columns
    (:func:`lfd_ros.data.channels.attach_channels`).

    Attributes
    ----------
    name : str
        Column prefix and the key of ``FitConfig.channel_topics``; ``<name>_topic`` is the
        learner parameter and ``--<name>-topic`` the ``lfd fit`` flag.
    default_topic : str
        Where the recorder writes it.
    description : str
        What it is (units included).
    """

    name: str
    default_topic: str
    description: str

    @property
    def parameter(self) -> str:
        """The learner parameter (and, with ``-``, the ``lfd fit`` flag): ``<name>_topic``."""
        return f"{self.name}_topic"


#: ``evaluate(model, demonstrations)`` → the fit summary's ``reproduction_error``.
Evaluator = Callable[[MotionModel, DemonstrationSet], float]


@dataclass(frozen=True)
class ModelType:
    """One registered model type.

    Attributes
    ----------
    name : str
        The one spelling: ``--model``, ``model_type``, ``FitConfig.model`` and the ``type``
        field of model files.
    class_path : str
        ``"module:Class"`` of the :class:`~lfd_ros.models.base.MotionModel` subclass.
    description : str
        One line for help texts.
    hyperparameters : tuple of Hyperparameter
        What ``lfd fit`` and the learner expose.
    fitter : Fitter
        How the pipeline fits it (:func:`fit_with_constructor` unless the type has an
        automatic choice or extra details to report).
    aliases : tuple of str
        Older spellings of the ``type`` field that model files may still carry.
    common_target : bool
        True for dynamical systems ``ẋ = f(x)`` that need every demonstration to end at
        one target: the pipeline then shifts them to their mean goal unless told otherwise.
    channels : tuple of Channel
        Signals read besides the state (their columns reach the fitter with the state's).
    preprocessing : tuple of (str, object)
        :class:`~lfd_ros.data.preprocessing.Preprocessing` fields this type always sets
        (e.g. ``("normalize_time", False)``: it needs the demonstrations' real durations).
    evaluate : Evaluator or None
        How the fit summary's reproduction error is computed (None: the open-loop
        reproduction, :func:`lfd_ros.evaluation.rollout.reproduction_error`).
    """

    name: str
    class_path: str
    description: str
    hyperparameters: tuple[Hyperparameter, ...] = ()
    fitter: Fitter = field(default=fit_with_constructor)
    aliases: tuple[str, ...] = ()
    common_target: bool = False
    channels: tuple[Channel, ...] = ()
    preprocessing: tuple[tuple[str, Any], ...] = ()
    evaluate: Evaluator | None = None

    def model_class(self) -> type[MotionModel]:
        """The model class, imported on first use."""
        module, _, name = self.class_path.partition(":")
        cls: type[MotionModel] = getattr(importlib.import_module(module), name)
        return cls

    def hyperparameter(self, name: str) -> Hyperparameter:
        """The declaration of hyperparameter ``name``; ValueError naming the known ones."""
        for hyperparameter in self.hyperparameters:
            if hyperparameter.name == name:
                return hyperparameter
        known = ", ".join(h.name for h in self.hyperparameters) or "none"
        raise ValueError(f"model {self.name} has no hyperparameter {name!r} (it has: {known})")

    def resolved(self) -> tuple[ResolvedHyperparameter, ...]:
        """Every exposed hyperparameter with its default (from the class where not stated
        here) and choices."""
        cls = self.model_class()
        parameters = inspect.signature(cls).parameters
        try:
            annotations = typing.get_type_hints(cls.__init__)
        except (NameError, TypeError):  # an annotation that does not resolve: no choices
            annotations = {}
        resolved = []
        for declared in self.hyperparameters:
            argument = declared.class_argument
            default = declared.default
            if declared.fitter_only:
                if default is FROM_CLASS:
                    raise TypeError(f"{self.name}: hyperparameter {declared.name} is read by "
                                    "the fitter only; state its default in the registry")
            elif argument not in parameters:
                raise TypeError(f"{self.name}: {cls.__name__}.__init__ has no argument "
                                f"{argument!r} for hyperparameter {declared.name}")
            elif default is FROM_CLASS:
                default = parameters[argument].default
                if default is inspect.Parameter.empty:
                    raise TypeError(f"{self.name}: {cls.__name__}.__init__ argument "
                                    f"{argument!r} has no default; state one in the registry")
            choices = declared.choices or _literal_choices(annotations.get(argument))
            resolved.append(ResolvedHyperparameter(
                name=declared.name,
                default=default,
                description=declared.description + (f": {' | '.join(choices)}" if choices else ""),
                models=(self.name,),
                minimum=declared.minimum,
                maximum=declared.maximum,
                choices=choices,
                automatic=((self.name, declared.automatic),) if declared.automatic else (),
            ))
        return tuple(resolved)

    def defaults(self) -> dict[str, Any]:
        """Default of every exposed hyperparameter, by registry name."""
        return {h.name: h.default for h in self.resolved()}

    def resolve(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """Every exposed hyperparameter: ``given`` values over the defaults, validated.

        Names this model type does not expose are skipped (other types may take them;
        :func:`validate_hyperparameters` refuses names no type takes). Raises ValueError
        naming the hyperparameter and what is wrong.
        """
        values = {}
        for hyperparameter in self.resolved():
            value = given.get(hyperparameter.name, hyperparameter.default)
            others = automatic_models(hyperparameter.name)
            if _is_auto(value) and not hyperparameter.automatic and others:
                raise ValueError(
                    f"{hyperparameter.name}: automatic ({AUTO}) is for model "
                    f"{', '.join(others)}; give {self.name} a number "
                    f"{hyperparameter.range_text()}")
            reason = hyperparameter.problem(value)
            if reason:
                raise ValueError(f"{reason} (model {self.name})")
            values[hyperparameter.name] = value
        return values

    def constructor_arguments(self, hyperparameters: Mapping[str, Any]) -> dict[str, Any]:
        """``hyperparameters`` (registry names) as the class's ``__init__`` arguments (the
        :attr:`Hyperparameter.fitter_only` ones left out)."""
        return {h.class_argument: hyperparameters[h.name] for h in self.hyperparameters
                if h.name in hyperparameters and not h.fitter_only}

    def new_model(
        self, hyperparameters: Mapping[str, Any], random_state: int | None = FROM_CLASS
    ) -> MotionModel:
        """An unfitted model with these hyperparameters, and ``random_state`` when given
        and the class takes one (:data:`FROM_CLASS`: the class's own default)."""
        cls = self.model_class()
        arguments = self.constructor_arguments(hyperparameters)
        if random_state is not FROM_CLASS and "random_state" in inspect.signature(cls).parameters:
            arguments["random_state"] = random_state
        return cls(**arguments)


def _is_auto(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value == AUTO


def _literal_choices(annotation: Any) -> tuple[str, ...]:
    if typing.get_origin(annotation) is typing.Literal:
        return tuple(str(choice) for choice in typing.get_args(annotation))
    return ()


# ---------------------------------------------------------------------------- the registry

_MODEL_TYPES: dict[str, ModelType] = {}


def register(model_type: ModelType) -> ModelType:
    """Add a model type; ValueError when its name or an alias is taken or a hyperparameter
    is listed twice. Returns it (usable as a one-liner at module level)."""
    taken = set(_MODEL_TYPES) | {alias for m in _MODEL_TYPES.values() for alias in m.aliases}
    for spelling in (model_type.name, *model_type.aliases):
        if spelling in taken:
            raise ValueError(f"model type {spelling!r} is already registered")
    names = [h.name for h in model_type.hyperparameters]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"model {model_type.name}: hyperparameter listed twice: "
                         f"{', '.join(duplicates)}")
    _MODEL_TYPES[model_type.name] = model_type
    return model_type


def unregister(name: str) -> None:
    """Remove a registered model type (tests register and remove dummy types)."""
    get(name)
    del _MODEL_TYPES[name]


def model_types() -> tuple[ModelType, ...]:
    """Every registered model type, in registration order."""
    return tuple(_MODEL_TYPES.values())


def model_names() -> tuple[str, ...]:
    """The name of every registered model type, in registration order."""
    return tuple(_MODEL_TYPES)


def get(name: str) -> ModelType:
    """The model type called ``name``; ValueError naming the known types."""
    model_type = _MODEL_TYPES.get(name)
    if model_type is None:
        raise ValueError(f"model must be one of {', '.join(_MODEL_TYPES)}, got {name!r}")
    return model_type


def for_type_field(type_field: str) -> ModelType | None:
    """The model type a model file's ``type`` names (its name or an old alias), or None."""
    for model_type in _MODEL_TYPES.values():
        if type_field == model_type.name or type_field in model_type.aliases:
            return model_type
    return None


def for_class(cls: type) -> ModelType | None:
    """The model type whose class is ``cls`` (or its nearest registered base), or None.

    Compares ``module:Class`` paths, so no other model module is imported.
    """
    by_path = {m.class_path: m for m in _MODEL_TYPES.values()}
    for klass in cls.__mro__:
        model_type = by_path.get(f"{klass.__module__}:{klass.__qualname__}")
        if model_type is not None:
            return model_type
    return None


def automatic_models(hyperparameter: str) -> tuple[str, ...]:
    """Model types for which ``hyperparameter`` = 0 means "choose automatically"."""
    return tuple(m.name for m in _MODEL_TYPES.values()
                 if any(h.name == hyperparameter and h.automatic for h in m.hyperparameters))


def shared_hyperparameters() -> tuple[ResolvedHyperparameter, ...]:
    """Every hyperparameter name of any registered type, merged over the types exposing it:
    one ``lfd fit`` flag and one learner parameter each.

    Raises TypeError when two types expose one name with different defaults or types (one
    flag and one parameter hold one default).
    """
    merged: dict[str, list[ResolvedHyperparameter]] = {}
    for model_type in _MODEL_TYPES.values():
        for resolved in model_type.resolved():
            merged.setdefault(resolved.name, []).append(resolved)
    shared = []
    for name, variants in merged.items():
        first = variants[0]
        for other in variants[1:]:
            if type(other.default) is not type(first.default) or other.default != first.default:
                raise TypeError(
                    f"hyperparameter {name}: model {other.models[0]} has default "
                    f"{other.default!r}, model {first.models[0]} {first.default!r}; models "
                    "sharing a name share one flag and learner parameter, so one default")
        descriptions = list(dict.fromkeys(v.description for v in variants))
        description = descriptions[0] if len(descriptions) == 1 else "; ".join(
            f"{v.models[0]}: {v.description}" for v in variants)
        minima = [v.minimum for v in variants if v.minimum is not None]
        maxima = [v.maximum for v in variants if v.maximum is not None]
        shared.append(ResolvedHyperparameter(
            name=name,
            default=first.default,
            description=description,
            models=tuple(m for v in variants for m in v.models),
            minimum=min(minima) if len(minima) == len(variants) else None,
            maximum=max(maxima) if len(maxima) == len(variants) else None,
            choices=tuple(dict.fromkeys(c for v in variants for c in v.choices)),
            automatic=tuple(pair for v in variants for pair in v.automatic),
        ))
    return tuple(shared)


def shared_channels() -> tuple[Channel, ...]:
    """Every channel of any registered type, once by name (one flag and one learner
    parameter each); TypeError when two types give one name different default topics."""
    channels: dict[str, Channel] = {}
    for model_type in _MODEL_TYPES.values():
        for channel in model_type.channels:
            known = channels.setdefault(channel.name, channel)
            if known.default_topic != channel.default_topic:
                raise TypeError(f"channel {channel.name}: default topics "
                                f"{known.default_topic!r} and {channel.default_topic!r} differ")
    return tuple(channels.values())


def validate_hyperparameters(model: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """Check ``given`` hyperparameters for a fit of ``model`` and return every
    hyperparameter of ``model`` resolved (:meth:`ModelType.resolve`).

    Names no registered type exposes are refused; values for the other types' names are
    checked against their shared range (as the learner's parameters are) and not used.
    """
    model_type = get(model)
    shared = {h.name: h for h in shared_hyperparameters()}
    for name, value in given.items():
        if name not in shared:
            raise ValueError(f"hyperparameters: no model type takes {name!r} (known: "
                             f"{', '.join(shared) or 'none'})")
        reason = shared[name].problem(value)
        if reason:
            raise ValueError(reason)
    return model_type.resolve(given)


# ------------------------------------------------------------------------------- fitters

def _fit_dmp(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, dict[str, Any]]:
    """DMP; ``n_weights`` = 0 picks the number of basis functions by the DTW elbow."""
    details: dict[str, Any] = {}
    if hyperparameters["n_weights"] == AUTO:
        from lfd_ros.models.selection import select_n_weights

        selected = select_n_weights(demonstrations).n_weights
        hyperparameters = {**hyperparameters, "n_weights": selected}
        details["n_weights_selected"] = selected
    model, _ = fit_with_constructor(model_type, hyperparameters, demonstrations, random_state)
    return model, details


#: ``k_selection`` (SEDS, GMR): how ``n_components`` = 0 chooses K.
K_SELECTIONS: tuple[str, ...] = ("reproduction", "bic")

#: ``bic_choice(model_type, hyperparameters, demonstrations, random_state)`` → the model
#: fitted at the K of the lowest BIC, its details (``n_components_selected_by``) and the
#: BIC of every K tried.
BicChoice = Callable[
    ["ModelType", dict[str, Any], DemonstrationSet, "int | None"],
    tuple[MotionModel, str, dict[int, float]],
]


def _rounded(scores: Mapping[int, float]) -> dict[int, float]:
    """Scores for a fit summary: 4 significant digits."""
    return {int(k): float(f"{v:.4g}") for k, v in scores.items()}


def fit_choosing_k(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
    bic_choice: BicChoice,
    screening: Callable[[Any], Any] | None = None,
) -> tuple[MotionModel, dict[str, Any]]:
    """Fit a mixture dynamical system; ``n_components`` = 0 chooses K by ``k_selection``:

    * ``"reproduction"``:
      :func:`~lfd_ros.models.reproduction_selection.select_by_reproduction` over
      :data:`~lfd_ros.models.reproduction_selection.DEFAULT_CANDIDATES` (1 … 8), the
      model type's own fit at each K (``n_components`` = k, every other hyperparameter as
      given; ``screening(model)``, if given, makes the held-out fits cheaper): the
      smallest K whose held-out reproduction (mean DTW distance of demonstrations left out
      of the fit, 3 folds) is within 5 % of the best; then one fit on all demonstrations at
      that K;
    * ``"bic"``: ``bic_choice`` (the lowest BIC of the type's EM mixture).

    Details: ``n_components_selected`` (K), ``n_components_selected_by`` (the criterion
    and rule) and ``n_components_scores`` (K → score; for reproduction the mean DTW
    distance in state units, candidates whose fit failed left out). A given K (≥ 1) is
    fitted as it is, with no details.
    """
    if hyperparameters["n_components"] != AUTO:
        return fit_with_constructor(model_type, hyperparameters, demonstrations, random_state)
    if hyperparameters["k_selection"] == "bic":
        model, rule, scores = bic_choice(model_type, hyperparameters, demonstrations,
                                         random_state)
    else:
        from lfd_ros.models.reproduction_selection import (
            DEFAULT_CANDIDATES,
            select_by_reproduction,
        )

        def build(k: int) -> Any:
            return model_type.new_model({**hyperparameters, "n_components": k}, random_state)

        def screened(k: int) -> Any:
            return screening(build(k)) if screening is not None else build(k)

        model, selection = select_by_reproduction(demonstrations, DEFAULT_CANDIDATES, build,
                                                  screening_factory=screened)
        rule, scores = selection.describe(), selection.scores
    return model, {"n_components_selected": int(model.n_components_),  # type: ignore[attr-defined]
                   "n_components_selected_by": rule,
                   "n_components_scores": _rounded(scores)}


def _seds_by_bic(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, str, dict[int, float]]:
    """SEDS at the K of the lowest BIC of the EM mixture of ``[x; ẋ]`` over
    :data:`~lfd_ros.models.seds.AUTO_CANDIDATES` (``select_n_components(criterion=
    "gmm_bic")``: EM per candidate, one SEDS fit from the chosen mixture)."""
    from lfd_ros.models.seds import AUTO_CANDIDATES, select_n_components

    arguments = model_type.constructor_arguments(hyperparameters)
    arguments.pop("n_components")
    model, scores = select_n_components(demonstrations, candidates=AUTO_CANDIDATES,
                                        criterion="gmm_bic", random_state=random_state,
                                        **arguments)
    return model, _bic_rule(AUTO_CANDIDATES), scores


def _gmr_by_bic(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, str, dict[int, float]]:
    """GMR at the K of the lowest BIC ``−2 log L + p ln N`` of its EM mixture of
    ``[x − x*; ẋ]`` on all preprocessed samples, over
    :data:`~lfd_ros.models.seds.AUTO_CANDIDATES` (one EM fit per candidate; one that fails
    is skipped). Only the chosen fit's warnings (EM convergence, velocities) are passed on."""
    import warnings

    import numpy as np

    from lfd_ros.models.dynamical_system import prepare_ds_data
    from lfd_ros.models.seds import AUTO_CANDIDATES

    scores: dict[int, float] = {}
    best: tuple[float, MotionModel, list[warnings.WarningMessage]] | None = None
    joint = None
    for k in AUTO_CANDIDATES:
        model = model_type.new_model({**hyperparameters, "n_components": k}, random_state)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                model.fit(demonstrations)  # type: ignore[attr-defined]
            except ValueError:  # more components than samples, a singular mixture
                continue
            if joint is None:
                data = prepare_ds_data(demonstrations, shift_to_target=model.shift_to_target,  # type: ignore[attr-defined]
                                       trim_speed=model.trim_speed)  # type: ignore[attr-defined]
                joint = np.hstack(data.stacked())
        scores[k] = float(model.gmm_.bic(joint))  # type: ignore[attr-defined]
        if best is None or scores[k] < best[0]:
            best = (scores[k], model, list(caught))
    if best is None:
        raise ValueError(f"gmr: no K in {list(AUTO_CANDIDATES)} could be fitted")
    for caught_warning in best[2]:
        warnings.warn(caught_warning.message, caught_warning.category, stacklevel=3)
    return best[1], _bic_rule(AUTO_CANDIDATES), scores


def _bic_rule(candidates: tuple[int, ...]) -> str:
    return (f"BIC of the EM mixture of [x − x*; ẋ], the lowest over K = {candidates[0]} … "
            f"{candidates[-1]}")


def _fit_seds(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, dict[str, Any]]:
    """SEDS; ``n_components`` = 0 chooses K by ``k_selection`` (:func:`fit_choosing_k`,
    the held-out fits by :func:`~lfd_ros.models.seds.screening_model`: L-BFGS-B to tol 1e-6,
    at most 300 iterations). Details: those of the choice, the stability certificate's
    largest eigenvalue and whether it is < 0."""
    import numpy as np

    from lfd_ros.models.seds import screening_model

    model, details = fit_choosing_k(model_type, hyperparameters, demonstrations,
                                    random_state, _seds_by_bic, screening_model)
    certificate = getattr(model, "certificate_", None)
    if certificate is not None:
        details["certificate_max_eigenvalue"] = float(np.max(certificate))
        details["certified"] = bool(np.max(certificate) < 0)
    return model, details


def _fit_gmr(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, dict[str, Any]]:
    """GMR; ``n_components`` = 0 chooses K by ``k_selection`` (:func:`fit_choosing_k`)."""
    return fit_choosing_k(model_type, hyperparameters, demonstrations, random_state,
                          _gmr_by_bic)


def _fit_assistance(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, dict[str, Any]]:
    """The tele-cooperative assistance from the slave state with its reference and force
    channels. Details: the learned stiffness range and whether any gain was unidentifiable."""
    import numpy as np

    names, times, reference, slave, force = _assistance_data(demonstrations)
    model = model_type.new_model(hyperparameters, random_state)
    model.fit(times, reference, slave, force, names=names)  # type: ignore[attr-defined]
    stiffness = model.stiffness_nodes_  # type: ignore[attr-defined]
    details = {"stiffness_range": [round(float(np.min(stiffness)), 4),
                                   round(float(np.max(stiffness)), 4)],
               "unidentified": bool(model.unidentified_stiffness_.any()  # type: ignore[attr-defined]
                                    or model.unidentified_damping_.any())}  # type: ignore[attr-defined]
    return model, details


def _assistance_data(demonstrations: DemonstrationSet) -> tuple[Any, ...]:
    """(names, times, reference, slave, force) lists of demonstrations with channels."""
    from lfd_ros.data.channels import split_channels

    times, reference, slave, force = [], [], [], []
    names: tuple[str, ...] = ()
    for demo in demonstrations:
        names, state, channels = split_channels(demo, ("reference", "force"))
        times.append(demo.times)
        slave.append(state)
        reference.append(channels["reference"])
        force.append(channels["force"])
    return names, times, reference, slave, force


def _evaluate_assistance(model: MotionModel, demonstrations: DemonstrationSet) -> float:
    """The learned reference's mean DTW distance to the demonstrated references."""
    _, times, reference, _, _ = _assistance_data(demonstrations)
    error: float = model.reference_error(times, reference)  # type: ignore[attr-defined]
    return error


def _fit_jtds(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, dict[str, Any]]:
    """JT-DS on the robot the hyperparameters name. Details: K (and whether it was chosen),
    the certificate and the training joint-velocity RMSE."""
    model = model_type.new_model(hyperparameters, random_state)
    model.fit(demonstrations)  # type: ignore[attr-defined]
    details: dict[str, Any] = {
        "robot": f"{model.robot_label} ({model.chain_.base_link} → {model.chain_.tip_link})",  # type: ignore[attr-defined]
        "certified": bool(model.min_eigenvalue_ >= model.epsilon * (1 - 1e-9)),  # type: ignore[attr-defined]
        "certificate_min_eigenvalue": float(model.min_eigenvalue_),  # type: ignore[attr-defined]
        "training_velocity_rmse": round(float(model.training_rmse_), 6),  # type: ignore[attr-defined]
        "target": [round(float(v), 4) for v in model.target_],  # type: ignore[attr-defined]
    }
    if hyperparameters["n_components"] == AUTO:
        details["n_components_selected"] = model.n_components_  # type: ignore[attr-defined]
    return model, details


_DMP_BASES = Hyperparameter(
    "n_weights", "basis functions per dimension", minimum=1, maximum=100_000)
_PHASE_STOP_GAIN = Hyperparameter(
    "phase_stop_gain", "phase stopping gain α_e while the robot lags, 1/unit² (0 = off)",
    argument="alpha_phase_stop", default=100.0, minimum=0.0, maximum=1e12)
_GAUSSIANS = Hyperparameter("n_components", "Gaussians K", minimum=1, maximum=100)
_K_SELECTION = Hyperparameter(
    "k_selection", "how n_components 0 chooses K (the DTW of held-out demonstrations' "
    "reproductions, or the BIC of the EM mixture)",
    default="reproduction", choices=K_SELECTIONS, fitter_only=True)
#: How 0 chooses K for the types with ``k_selection``.
_BY_K_SELECTION = "by k_selection (held-out reproduction, or BIC)"

register(ModelType(
    name="dmp",
    class_path="lfd_ros.models.dmp:DMP",
    description="discrete DMP of any number of dimensions",
    hyperparameters=(
        dataclasses.replace(_DMP_BASES, automatic="DTW elbow"),
        _PHASE_STOP_GAIN,
    ),
    fitter=_fit_dmp,
    aliases=("DMP",),
))
register(ModelType(
    name="cartesian_dmp",
    class_path="lfd_ros.models.cartesian_dmp:CartesianDMP",
    description="DMP of a pose: position and unit quaternion",
    hyperparameters=(_DMP_BASES, _PHASE_STOP_GAIN),
    aliases=("CartesianDMP",),
))
register(ModelType(
    name="seds",
    class_path="lfd_ros.models.seds:SEDS",
    description="stable dynamical system x' = f(x) (SEDS)",
    hyperparameters=(
        dataclasses.replace(_GAUSSIANS, automatic=_BY_K_SELECTION),
        _K_SELECTION,
        Hyperparameter("objective", "fit objective"),
    ),
    fitter=_fit_seds,
    common_target=True,
))
register(ModelType(
    name="gmr",
    class_path="lfd_ros.models.gmr:GMRDynamics",
    description="unconstrained GMM/GMR dynamical system x' = f(x)",
    hyperparameters=(dataclasses.replace(_GAUSSIANS, automatic=_BY_K_SELECTION),
                     _K_SELECTION),
    fitter=_fit_gmr,
    common_target=True,
))
register(ModelType(
    name="jtds",
    class_path="lfd_ros.models.jtds:JTDS",
    description="joint-space DS to a task-space target (JT-DS) on a robot's kinematics",
    hyperparameters=(
        dataclasses.replace(_GAUSSIANS, automatic="held-out reproduction, 3-fold over "
                            "demonstrations"),
        Hyperparameter("robot", "bundled robot (panda, iiwa14), a URDF file, or "
                       "robot_description (the learner: the URDF on its "
                       "robot_description_topic)"),
        Hyperparameter("base_link", "URDF link the chain starts at (\"\" = the bundled "
                       "robot's base)"),
        Hyperparameter("tip_link", "URDF link whose point reaches the target (\"\" = the "
                       "bundled robot's flange)"),
        Hyperparameter("embedding", "joint-space embedding of the mixture"),
        Hyperparameter("embedding_variance", "variance fraction the embedding keeps",
                       argument="variance", minimum=1e-6, maximum=1.0),
        Hyperparameter("embedding_dimension", "embedding coordinates kept (0 = as many as "
                       "embedding_variance needs)", minimum=0, maximum=300),
        Hyperparameter("kernel_width", "kernel PCA width, rad (0 = median distance)",
                       minimum=0.0, maximum=1e6),
        Hyperparameter("synergy_epsilon", "smallest eigenvalue of every synergy matrix "
                       "(the stability certificate)", argument="epsilon", minimum=1e-12,
                       maximum=1e6),
        Hyperparameter("goal_tolerance", "a run is done within this distance of its "
                       "task-space target, m", argument="tolerance", minimum=1e-9,
                       maximum=10.0),
    ),
    fitter=_fit_jtds,
))
register(ModelType(
    name="assistance",
    class_path="lfd_ros.models.assistance:AssistanceModel",
    description="tele-cooperative assistance: reference, stiffness and damping over the phase",
    hyperparameters=(
        _GAUSSIANS,
        Hyperparameter("n_phase_nodes", "phase nodes of the stiffness and damping",
                       minimum=2, maximum=10_000),
        Hyperparameter("phase_bandwidth", "width of each phase node's window, in phase",
                       minimum=1e-6, maximum=10.0),
    ),
    fitter=_fit_assistance,
    channels=(
        Channel("reference", "/teleop_mapping/reference",
                "the reference the slave was pulled to (the mapped master)"),
        Channel("force", "/teleop_mapping/slave_force",
                "the coupling force on the slave, in the state's order"),
    ),
    preprocessing=(("normalize_time", False), ("trim_threshold", None)),
    evaluate=_evaluate_assistance,
))


def _fit_lpvds(
    model_type: ModelType,
    hyperparameters: dict[str, Any],
    demonstrations: DemonstrationSet,
    random_state: int | None,
) -> tuple[MotionModel, dict[str, Any]]:
    """LPV-DS. Details: the mixture's K (found by the sampler, or chosen), P's condition
    number and the certificate."""
    import numpy as np

    details: dict[str, Any] = {}
    automatic = hyperparameters["n_components"] == AUTO
    if automatic and hyperparameters["mixture"] == "em":
        from lfd_ros.models.reproduction_selection import select_by_reproduction

        def build(k: int) -> MotionModel:
            return model_type.new_model({**hyperparameters, "n_components": k},
                                        random_state)

        model, selection = select_by_reproduction(demonstrations, LPVDS_CANDIDATES, build)
        details.update(n_components_selected=int(model.n_components_),  # type: ignore[attr-defined]
                       n_components_selected_by=selection.describe(),
                       n_components_scores=_rounded(selection.scores))
    else:
        if automatic:  # the sampler finds K; the class's default is not used
            hyperparameters = {**hyperparameters, "n_components": 1}
        model, _ = fit_with_constructor(model_type, hyperparameters, demonstrations,
                                        random_state)
        if hyperparameters["mixture"] == "pc_gmm":
            details["n_components_found"] = model.n_components_  # type: ignore[attr-defined]
    certificate = model.certificate_  # type: ignore[attr-defined]
    details["certificate_max_eigenvalue"] = float(np.max(certificate))
    details["certified"] = bool(np.max(certificate) < 0)
    details["lyapunov_condition"] = round(float(np.linalg.cond(
        model.lyapunov_matrix_)), 3)  # type: ignore[attr-defined]
    return model, details


#: Candidate K of LPV-DS's automatic choice with the ``em`` mixture.
LPVDS_CANDIDATES = tuple(range(2, 17, 2))

register(ModelType(
    name="lpvds",
    class_path="lfd_ros.models.lpvds:LPVDS",
    description="stable LPV dynamical system x' = Σ γ_k(x) A_k (x − x*) (LPV-DS)",
    hyperparameters=(
        dataclasses.replace(
            _GAUSSIANS, automatic="pc_gmm: the sampler's K; em: held-out reproduction"),
        Hyperparameter("mixture", "position mixture (pc_gmm finds K itself and ignores "
                       "n_components)"),
        Hyperparameter("lyapunov", "Lyapunov function of the stability constraint (p_qlf: "
                       "xᵀPx with P learned; qlf: ‖x‖²)"),
    ),
    fitter=_fit_lpvds,
    common_target=True,
))
