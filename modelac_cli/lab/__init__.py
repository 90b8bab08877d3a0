"""The lab: learner variants that were tried and not adopted, kept reproducible apart from the product.

Each variant is a module here that owns its settings (a frozen dataclass whose fields, with a
docstring under each, become fields of `TrainConfig` and options of `modelac lab train`), its checks,
the learner keywords it adds, and its tests (tests/lab/). `modelac train` shows none of their options;
`modelac lab train` takes all of them, `modelac lab list` names the variants with the notebook entry
that measured each, and a `--config` file may set their fields as any other. A variant that wins moves
out of here into the product.

A variant is registered by `register(Variant(...))` at the import of its module; `VARIANTS` imports
them all, in the order their options are listed. This package imports only the standard library and
`modelac_cli.checks` / `modelac_cli.errors`, so `--help` stays light.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

NOTEBOOK = "docs/lab/notebook.md"
"""The lab notebook: every variant's rows, in the order they were measured."""


def _nothing(config) -> None:
    return None


def _no_keywords(config) -> dict:
    return {}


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
    learner_keywords: Callable[[object], dict] = _no_keywords
    """make_learner's keywords it adds for an actor-critic TrainConfig."""
    stored_keywords: Callable[[dict], dict] = _no_keywords
    """The extension keywords a stored learner ran with, from its own state-dict entries (for
    `from_state_dict`; a variant whose settings are plain learner scalars needs none)."""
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
            importlib.import_module(f"{__name__}.{module.name}")
    if set(_REGISTRY) != set(ORDER):
        raise ValueError(f"lab variants {sorted(_REGISTRY)} are not those of ORDER {sorted(ORDER)}")
    return tuple(_REGISTRY[name] for name in ORDER)


def stored_extensions(d) -> dict:
    """Every variant's extension keywords for a learner's state dict `d` (core's `extensions`)."""
    keywords = {}
    for variant in variants():
        keywords.update(variant.stored_keywords(d))
    return keywords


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
