"""The one base of every configuration model, and the one way YAML becomes a model.

Every typed configuration (simulation, dataset spec, training) derives from :class:`Strict`:
unknown keys are errors and a validated configuration is frozen. :func:`parse_yaml` reads a
YAML mapping safely from text, :func:`read_yaml` from a file, and :func:`validate` turns a
mapping into a model with a one-line :class:`~mech2ep.errors.Mech2epError` that names the
configuration key by its YAML path (``electrophysiology.d_iso``), or the command-line flag
where the user typed one. :func:`canonical_name` is the one spelling of model and protocol names.
:func:`with_overrides` applies dotted keys (``"mechanics.k_t"``) to a nested mapping and
:func:`flatten` turns a nested mapping into them.
"""

from __future__ import annotations

from collections.abc import Mapping
from contextvars import ContextVar
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from mech2ep.errors import Mech2epError

Model = TypeVar("Model", bound=BaseModel)


class Strict(BaseModel):
    """A configuration model: unknown keys are errors; instances are immutable.

    Built by keywords (``EPConfig(model="MS")``), a bad value is a one-line
    :class:`~mech2ep.errors.Mech2epError` naming the model and the key.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    def __init__(self, **data: Any) -> None:
        if _DEPTH.get():  # inside another model's validation: it reports the whole path
            super().__init__(**data)
            return
        token = _DEPTH.set(1)
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise Mech2epError(f"{type(self).__name__}: {problem(exc)}") from None
        finally:
            _DEPTH.reset(token)


def canonical_name(value: Any) -> Any:
    """A model or protocol name as the configurations store it ("s1-s2" → "S1S2", "bocf" →
    "BOCF"); anything but a string passes unchanged, for the field's own validation to judge."""
    return value.upper().replace("-", "") if isinstance(value, str) else value


#: Non-zero while a configuration is being validated (nested models keep pydantic's errors,
#: so that the outermost names the key by its full path).
_DEPTH: ContextVar[int] = ContextVar("mech2ep_config_depth", default=0)


def parse_yaml(text: str, source: str) -> dict[str, Any]:
    """A YAML mapping from text (safe loader; empty text is an empty mapping).

    ``source`` names the text in errors (a file or URL).
    """
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise Mech2epError(f"{source}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        kind = type(data).__name__
        raise Mech2epError(f"{source}: must be a mapping of keys to values, not a {kind}")
    _check_keys(data, source, "")
    return data


def _check_keys(data: Any, source: str, where: str) -> None:
    """Every mapping key in the document is a string (YAML also allows ``1:``, ``null:`` or a
    bare ``?``, which no configuration key can be)."""
    if isinstance(data, dict):
        for key, value in data.items():
            if not isinstance(key, str):
                under = f" under {where}" if where else ""
                raise Mech2epError(f"{source}: key {key!r}{under} is not a name")
            _check_keys(value, source, f"{where}.{key}" if where else key)
    elif isinstance(data, list):
        for k, item in enumerate(data):
            _check_keys(item, source, f"{where}[{k}]")


def read_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML mapping from a file, with one-line errors naming the file."""
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise Mech2epError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise Mech2epError(f"{path}: a directory, not a YAML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise Mech2epError(f"{path}: cannot be read ({exc})") from None
    return parse_yaml(text, str(path))


def problem(exc: ValidationError, flags: Mapping[str, str] | None = None) -> str:
    """``key: message`` for the first error of a validation: the key as its dotted YAML path,
    or as the flag the user typed (``flags`` maps dotted keys to flags, e.g. ``--d-iso``)."""
    first = exc.errors()[0]
    key = ".".join(str(p) for p in first["loc"]) or "configuration"
    named = (flags or {}).get(key, key)
    message = str(first["msg"]).removeprefix("Value error, ")
    value = first.get("input")
    if first["type"] not in ("missing", "extra_forbidden") and _short(value):
        return f"{named} = {value!r}: {message}"
    return f"{named}: {message}"


def _short(value: Any) -> bool:
    return isinstance(value, int | float | str | bool) and len(repr(value)) <= 40


def validate(
    cls: type[Model],
    data: Mapping[str, Any],
    source: str | None = None,
    flags: Mapping[str, str] | None = None,
) -> Model:
    """``cls`` from a mapping; a bad key is a one-line error ``source: key: problem``."""
    _check_keys(dict(data), source or cls.__name__, "")
    token = _DEPTH.set(1)
    try:
        return cls.model_validate(dict(data))
    except ValidationError as exc:
        prefix = f"{source}: " if source else ""
        raise Mech2epError(prefix + problem(exc, flags)) from None
    finally:
        _DEPTH.reset(token)


def with_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``data`` with dotted-key overrides (``{"mechanics.k_t": 90}``) applied."""
    result: dict[str, Any] = _copy(data)
    for key, value in overrides.items():
        where = result
        *parents, last = key.split(".")
        for part in parents:
            inner = where.setdefault(part, {})
            if not isinstance(inner, dict):
                raise Mech2epError(f"{part}: must be a mapping to set {key}")
            where = inner
        where[last] = value
    return result


def _copy(data: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _copy(v) if isinstance(v, Mapping) else v for k, v in data.items()}


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested mapping as dotted keys (``{"mechanics.k_t": 100, ...}``), the inverse of
    :func:`with_overrides` on an empty mapping."""
    flat: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat
