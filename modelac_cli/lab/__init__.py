"""The lab: learner variants that were tried and not adopted, kept reproducible apart from the product.

Each variant is a module here that owns its settings (a frozen dataclass whose fields, with a
docstring under each, become fields of `TrainConfig` and options of `modelac lab train`), its checks,
what it does to the learner, and its tests (tests/lab/). `modelac train` shows none of their options;
`modelac lab train` takes all of them, `modelac lab list` names the variants with the notebook entry
that measured each, and a `--config` file may set their fields as any other. A variant that wins moves
out of here into the product.

How a variant changes the learner, without the core naming it:
- an extension (`Variant.extension(config)`): an object the core learner (core/learners.py) calls
  at named points of its step: the step's discount and the critic's, the action choice, whether a
  step is learned from, the TD error's reward, the critic's reward offset, the scale and the TD
  error the actor steps on, after the actor's step, after modelac's update, the actor's
  construction, growth, and its entries of the learner's state dict (the hooks are listed in
  core/learners.py's docstring). Every learner gets its own copy (`fresh()`).
- a composite (`Variant.composite(config)`): a learner made of several plain ones (a population,
  draws); core's make_learner calls it with the function that makes one plain learner of the run.
- the learner's states (`Variant.pose_states(config)`): whether they carry the pose commanded last.
A stored learner comes back through `stored_extension(d)` and `stored_composite(d)`, which read the
variant's own entries of the state dict (runs stored before the lab use the same names), so old
runs resume and replay. `extensions`, `composite`, `stored_extensions` and `stored_composite` below
collect them over every variant for the pipeline.

A variant is registered by `register(Variant(...))` at the import of its module; `VARIANTS` imports
them all, in the order their options are listed. This package and its variant modules import only
the standard library and `modelac_cli.checks` / `modelac_cli.errors`, so `--help` stays light; the
heavy parts (numpy, core) live in `modelac_cli.lab.learners`, imported only when a learner is made.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

NOTEBOOK = "docs/lab/notebook.md"
"""The lab notebook: every variant's rows, in the order they were measured."""
METHODS = ("modelac", "ac")
"""The methods a variant changes the learner of, unless it says otherwise (Variant.methods)."""


def _nothing(config) -> None:
    return None


def _no(config) -> bool:
    return False


@dataclass(frozen=True)
class Variant:
    """One lab variant: what it is called, the settings it owns and what they do to a run."""

    name: str
    """Its name in `modelac lab list` (and the module's name, with - for _)."""
    settings: type
    """Its frozen dataclass of settings, every field off at its default."""
    summary: str
    """One line: what it does and what it measured."""
    notebook: str
    """The notebook entry that measured it (a heading of NOTEBOOK)."""
    active: Callable[[object], bool]
    """Whether a TrainConfig runs with it (a setting away from off)."""
    check: Callable[[object], None] = _nothing
    """Raises InputError with one line for settings it cannot run with (after the value checks)."""
    extension: Callable[[object], object] = _nothing
    """The learner extension a TrainConfig of one of `methods` runs with, or None (core/learners.py)."""
    stored_extension: Callable[[dict], object] = _nothing
    """The extension a stored learner ran with, from its own state-dict entries, or None."""
    composite: Callable[[object], object] = _nothing
    """For a TrainConfig of one of `methods`: None, or composite(member) -> the learner made of
    several that member(**overrides) makes (core's make_learner)."""
    stored_composite: Callable[[dict], object] = _nothing
    """For a stored learner's state dict: None, or rebuild(d, member) -> that learner (core's
    learner_from_state_dict)."""
    methods: tuple = METHODS
    """The methods whose learner it changes (others run without it)."""
    pose_states: Callable[[object], bool] = _no
    """Whether the learner's states carry the pose commanded last (a table per previous pose)."""
    with_prev_pose_bias: bool = True
    """Whether the previous-pose bias actor runs with it (else the bias is off when it is active,
    and refused when asked for)."""
    choices: dict = field(default_factory=dict)
    """Its settings that take one of fixed values: field name -> the values."""
    later: dict = field(default_factory=dict)
    """Its settings a stored run from before it existed ran with (for resume and replay)."""
    demo: dict = field(default_factory=dict)
    """Settings that turn it on for a few steps (tests/lab runs each)."""


_REGISTRY: dict[str, Variant] = {}


def scalar_extension(key: str, make: Callable[[float], object]) -> dict:
    """A Variant's `extension` and `stored_extension` where one number turns the variant on (0:
    off) and is its extension's argument, kept in the learner's state dict under the same `key`
    (a field of the variant's settings): `make(value)`, or None while the value is 0."""

    def extension(config):
        value = getattr(config, key)
        return make(value) if value else None

    def stored(d):
        value = float(d.get(key, 0.0))
        return make(value) if value else None

    return {"extension": extension, "stored_extension": stored}


def register(variant: Variant) -> Variant:
    if variant.name in _REGISTRY:
        raise ValueError(f"lab variant {variant.name!r} registered twice")
    _REGISTRY[variant.name] = variant
    return variant


ORDER = ("gamma-per-s", "td-scale", "prob-floor", "count-bonus", "rate-baseline", "prev-pose", "entropy",
         "model-actor", "flip-trials", "population", "draws")
"""The variants in the order of their options (and of the settings the previous-pose bias names)."""


def variants() -> tuple[Variant, ...]:
    """Every lab variant, in ORDER (importing the package's modules once: each registers itself)."""
    if len(_REGISTRY) < len(ORDER):
        import importlib
        import pkgutil

        for module in pkgutil.iter_modules(__path__):
            if not module.ispkg:
                importlib.import_module(f"{__name__}.{module.name}")
    if set(_REGISTRY) != set(ORDER):
        raise ValueError(f"lab variants {sorted(_REGISTRY)} are not those of ORDER {sorted(ORDER)}")
    return tuple(_REGISTRY[name] for name in ORDER)


def text(x) -> str:
    """A string from a state-dict value (str, bytes, or a 0-d array as a file may give back)."""
    x = x.item() if hasattr(x, "item") else x
    return x.decode() if isinstance(x, bytes) else str(x)


def extensions(config) -> list:
    """The learner extensions a TrainConfig runs with, in ORDER (core's `extensions=`)."""
    found = (v.extension(config) for v in variants() if config.method in v.methods)
    return [e for e in found if e is not None]


def composite(config):
    """The composite learner a TrainConfig runs with (core's `composite=`), or None."""
    found = [c for c in (v.composite(config) for v in variants() if config.method in v.methods) if c is not None]
    if len(found) > 1:
        raise ValueError("two lab variants each make a learner of several")
    return found[0] if found else None


def stored_extensions(d) -> list:
    """The extensions a learner's state dict `d` ran with (core's learner_from_state_dict `extensions`)."""
    found = (v.stored_extension(d) for v in variants())
    return [e for e in found if e is not None]


def stored_composite(d):
    """None for a plain learner's state dict, else its rebuild(d, member) (core's `composite`)."""
    for variant in variants():
        rebuild = variant.stored_composite(d)
        if rebuild is not None:
            return rebuild
    return None


def pose_states(config) -> bool:
    """Whether a lab variant gives the learner's states the pose commanded last."""
    return any(v.pose_states(config) for v in variants())


def refuse_idle(config, settings: type, names: tuple[str, ...], needed: str) -> None:
    """Refuse, with one line, a setting among `names` (fields of `settings`) asked for (away from
    its default) in a config where it does nothing without `needed`."""
    from dataclasses import fields

    from modelac_cli.errors import InputError

    defaults = {f.name: f.default for f in fields(settings)}
    for name in names:
        if getattr(config, name) != defaults[name]:
            raise InputError(f"--{name.replace('_', '-')} does nothing without {needed}")


def lab_fields() -> dict[str, Variant]:
    """Field name -> the variant that owns it."""
    from dataclasses import fields

    return {f.name: v for v in variants() for f in fields(v.settings)}
