"""The simulator interface: what a dataset build and ``mech2ep simulate`` ask of a simulator.

A :class:`Simulator` turns a :class:`~mech2ep.data.scenario.Scenario` (or a user's YAML file
and flags) into its own typed configuration, builds the heart or mesh that configuration
runs on, and prepares a :class:`SimulationRun`: the reference arrays and frame count a store
needs before the first frame, its provenance (store attributes, :mod:`mech2ep.data.schema`),
and the run itself, which hands every saved frame to a :data:`FrameRecorder` (the store
writer). :func:`~mech2ep.data.simulation.simulate_to_store` and the dataset build
(:mod:`mech2ep.data.build`) speak only this interface.

Simulators are found by name (:func:`get_simulator`; the names of
:data:`mech2ep.registry.SIMULATORS`, :data:`~mech2ep.registry.DEFAULT_SIMULATOR` the default):
``"sph"`` (:mod:`mech2ep.sim`) and ``"fem"`` (:mod:`mech2ep.fem`); each is imported on
first use, so naming one does not import the others. :func:`register_simulator` adds one (a
plug-in, a test's fake).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Collection, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from numpy.typing import NDArray

from mech2ep.errors import Mech2epError
from mech2ep.registry import DEFAULT_SIMULATOR, SIMULATORS, choices

if TYPE_CHECKING:
    from mech2ep.data.scenario import Scenario

__all__ = [
    "FrameRecorder",
    "SimulationRun",
    "Simulator",
    "get_simulator",
    "register_simulator",
    "simulator_for",
    "simulator_names",
    "unregister_simulator",
]


#: Receives every saved frame of a run: ``record(index, time, voltage, positions)`` with its
#: index (from 0), time (ms), voltage (N,) normalised to [0, 1], and deformed positions (N, 3)
#: mm or None without mechanics. A restarted run starts again at index 0.
FrameRecorder = Callable[[int, float, NDArray[Any], NDArray[Any] | None], None]


class SimulationRun(Protocol):
    """One simulation set up to run: what its store needs before the first frame, and the run.

    ``reference`` holds the store's reference arrays (``positions`` (N, 3) mm, ``fiber`` and
    ``sheet`` (N, 3), ``scar`` (N,) bool, ``region`` (N,) u8); ``n_frames`` saved frames come,
    each with positions if ``with_positions``, over ``duration`` ms.
    """

    @property
    def reference(self) -> Mapping[str, NDArray[Any]]: ...

    @property
    def n_frames(self) -> int: ...

    @property
    def with_positions(self) -> bool: ...

    @property
    def duration(self) -> float: ...

    def provenance(self) -> dict[str, Any]:
        """Store attributes known before the run: at least ``particles`` and ``dp_mm`` (mm),
        then whatever the simulator records (:data:`mech2ep.data.schema.ATTRIBUTES`)."""
        ...

    def run(self, record: FrameRecorder) -> dict[str, Any]:
        """Run to the end, every saved frame to ``record``; store attributes known after
        (``restarts``, ``steps``, ...). Raises on a failed run (no frames are then kept)."""
        ...


class Simulator(Protocol):
    """A forward model that writes simulation stores (SPH, FEM).

    ``Config`` is the simulator's own configuration: a typed, JSON-serialisable object
    (:meth:`dump` / :meth:`load` carry it to a worker and into the store).
    """

    @property
    def name(self) -> str:
        """Its registry name (``"sph"``), recorded in every store it writes."""
        ...

    def configure(self, scenario: Scenario, *, device: str | None = None) -> Any:
        """Its configuration of a drawn scenario (``device``: where it runs; None: the
        scenario's settings' or ``auto``). A scenario it cannot run is a one-line
        :class:`Mech2epError` naming the dotted key."""
        ...

    def from_sources(
        self,
        path: Path | None,
        overrides: Mapping[str, Any],
        flags: Mapping[str, str] | None = None,
    ) -> Any:
        """Its configuration of one run from a YAML file of its own (optional) and dotted-key
        overrides (``mech2ep simulate``'s flags, named as in
        :data:`~mech2ep.data.scenario.DOTTED`); errors name the flag where one was typed."""
        ...

    def load(self, data: Mapping[str, Any]) -> Any:
        """A configuration from its JSON (:meth:`dump`), as a worker or a reader gets it."""
        ...

    def dump(self, config: Any) -> dict[str, Any]:
        """A configuration as JSON (the store's ``config``; manifest rows flatten it)."""
        ...

    def describe(self, config: Any) -> Scenario:
        """The scenario a configuration runs (the store's ``scenario``: what was simulated,
        in the simulator-neutral terms readers use)."""
        ...

    def check_device(self, device: str) -> None:
        """Refuse in one line a ``device`` this machine cannot run (before local work)."""
        ...

    def check(self, configs: Mapping[int, Mapping[str, Any]], fixed: Collection[str] = ()) -> None:
        """Before a build starts: refuse in one line what would fail in every task (an
        unreadable heart file, a speed that cannot be reached). ``configs``: by index, as
        JSON (:meth:`dump`); ``fixed``: the spec's fixed keys, for the message."""
        ...

    def body(self, config: Any) -> Any:
        """The heart or mesh the configuration runs on (built, or read from a file)."""
        ...

    def prepare(self, body: Any, config: Any) -> SimulationRun:
        """Set the run up (solvers built, nothing run yet)."""
        ...


#: name → (the simulator's class, its configuration's class), as "module:Class" each.
_IMPLEMENTATIONS: dict[str, tuple[str | Callable[[], Simulator], str]] = {
    "sph": ("mech2ep.sim.simulator:SPHSimulator", "mech2ep.sim.config:SimulationConfig"),
    "fem": ("mech2ep.fem.simulator:FEMSimulator", "mech2ep.fem.config:FEMConfig"),
}
_LOADED: dict[str, Simulator] = {}


def simulator_names() -> tuple[str, ...]:
    """The names :func:`get_simulator` knows, the default first."""
    return tuple(_IMPLEMENTATIONS)


def get_simulator(name: str | Simulator | None = None, what: str = "simulator") -> Simulator:
    """The simulator of that name (None: the registry's default), imported on first use;
    a simulator passed in is returned as it is. An unknown name is a one-line error that
    calls it ``what`` (a flag, e.g. ``--simulator``)."""
    if name is None:
        name = DEFAULT_SIMULATOR
    if not isinstance(name, str):
        return name
    if name not in _LOADED:
        if name not in _IMPLEMENTATIONS:
            raise Mech2epError(f"{what} {name!r}: choose {choices(simulator_names())}")
        factory = _IMPLEMENTATIONS[name][0]
        _LOADED[name] = _resolve(factory)() if isinstance(factory, str) else factory()
    return _LOADED[name]


def simulator_for(config: Any) -> Simulator:
    """The simulator whose configuration ``config`` is (by its class or a base class)."""
    classes = {f"{c.__module__}:{c.__qualname__}" for c in type(config).__mro__}
    for name, (_, config_class) in _IMPLEMENTATIONS.items():
        if config_class in classes:
            return get_simulator(name)
    raise Mech2epError(f"no simulator takes a configuration of type {type(config).__name__}")


def register_simulator(
    name: str, factory: str | Callable[[], Simulator], config_class: str | type
) -> None:
    """Make a simulator known by ``name``: ``factory`` builds it ("module:Class" or a
    callable), ``config_class`` is its configuration's class (or "module:Class")."""
    if not isinstance(config_class, str):
        config_class = f"{config_class.__module__}:{config_class.__qualname__}"
    _IMPLEMENTATIONS[name] = (factory, config_class)
    _LOADED.pop(name, None)


def unregister_simulator(name: str) -> None:
    """Forget a simulator added by :func:`register_simulator` (the shipped ones stay)."""
    if name not in SIMULATORS:
        _IMPLEMENTATIONS.pop(name, None)
        _LOADED.pop(name, None)


def _resolve(path: str) -> Any:
    module, _, attribute = path.partition(":")
    return getattr(importlib.import_module(module), attribute)
