"""One table of what vinepaper compares, and how tables, figures, the command line and the pipeline name it.

Every agent (a learned controller, by its ``algo`` name, or ``"<algo>@<profile>"`` for one trained under another
profile and shown beside the profile's own) and every planner has one :class:`Term`: its label, its colour in
figures, its family, whether it is in the paper's comparison, and whether the pipeline trains it by default. The
order of :data:`TERMS` is the order of every table and legend. Plain data, importing nothing else of vinepaper (nor
torch), so that :mod:`vinepaper.analysis`, the command line and the pipeline read it cheaply.

vinepaper's own agents are one :class:`Term` here and one ``AgentSpec`` in :mod:`vinepaper.agents.registry` (a test
checks the two name the same agents); an agent of one's own is one call,
:func:`vinepaper.experiments.registration.register_agent`, which adds both (:func:`register`). A new planner is one
:class:`Term` and one entry of :mod:`vinepaper.planners`'s registry; a new agent-free controller one :class:`Term` and
one registration in :mod:`vinepaper.experiments.controllers`.
"""

from __future__ import annotations

from dataclasses import dataclass

FAMILIES = ("agent", "planner", "controller")


@dataclass(frozen=True)
class Term:
    """How one method is named and drawn.

    :param name: the algorithm's name (``"sac"``), ``"<algo>@<profile>"``, or the planner's name.
    :param label: its name in tables, legends and the site.
    :param family: ``"agent"`` (learned), ``"planner"`` (classical, a path) or ``"controller"`` (classical, agent-free,
        following weighted A*'s path on the benchmark: :mod:`vinepaper.experiments.controllers`).
    :param paper: in the paper's comparison (else beyond the paper: an ablation, a variant, an addition).
    :param colour: its matplotlib colour, or None for the default cycle.
    :param pipeline: the pipeline trains and evaluates it by default (where the profile has a budget for it).
    """

    name: str
    label: str
    family: str
    paper: bool
    colour: str | None = None
    pipeline: bool = False

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"{self.name}: family must be one of {FAMILIES}, got {self.family!r}")


TERMS: tuple[Term, ...] = (
    # the paper's three agents (its colours: SAC blue, TD3 orange, PPO green) and vinepaper's TD3 variant
    Term("sac", "SAC", "agent", True, "C0", pipeline=True),
    Term("td3", "TD3 (paper settings)", "agent", True, "C1", pipeline=True),
    Term("td3_bc", "TD3 (demonstrations + BC)", "agent", False, "C4", pipeline=True),
    Term("ppo", "PPO", "agent", True, "C2", pipeline=True),
    # ablations
    Term("sac_nomem", "SAC (memory removed)", "agent", False, "C9"),
    Term("sac_ff", "SAC (feed-forward)", "agent", False),
    Term("td3_ff", "TD3 (feed-forward)", "agent", False),
    Term("recurrent_ppo", "PPO (LSTM)", "agent", False, "C6"),
    # path-conditioned agents on weighted A*'s path (beyond the paper)
    Term("sac_residual", "W-A* + tracker + SAC residual", "agent", False, "C3"),
    Term("sac_path", "W-A* + SAC on the path", "agent", False, "navy"),
    # agents of another profile shown beside a profile's own
    Term("ppo@paper", "PPO (paper protocol)", "agent", True, "C8"),
    Term("sac@quick-safespeed", "SAC (look-ahead safe speed)", "agent", False, "C5"),
    # the classical planners
    Term("weighted_astar", "W-A*", "planner", True),
    Term("astar", "A*", "planner", True),
    Term("chomp", "CHOMP", "planner", True),
    Term("stomp", "STOMP", "planner", True),
    Term("straight_line", "straight", "planner", True),
    # the agent-free controllers of the benchmark (weighted A*'s path followed)
    Term("tracker", "W-A* + tracker", "controller", False, "k"),
    Term("mppi", "W-A* + MPPI", "controller", False, "C7"),
)
BY_NAME = {t.name: t for t in TERMS}
_OWN = frozenset(BY_NAME)
if len(BY_NAME) != len(TERMS):  # pragma: no cover - a duplicate is a typo in the table above
    raise RuntimeError("vinepaper.vocabulary: a name appears twice in TERMS")

def _agent_lists(terms) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(ALGOS, PIPELINE_ALGOS)`` of ``terms``: the agents under their own profile, and those the pipeline trains."""
    agents = [t for t in terms if t.family == "agent" and "@" not in t.name]
    return tuple(t.name for t in agents), tuple(t.name for t in terms if t.family == "agent" and t.pipeline)


#: The agents trained under their own profile (``algo`` names), in table order; and (:data:`PIPELINE_ALGOS`) those
#: the pipeline trains by default, in table order (those a profile has budgets for).
ALGOS, PIPELINE_ALGOS = _agent_lists(TERMS)
#: The paper's own agents (its Table 1's columns, the claims' subjects), in table order.
PAPER_AGENTS = tuple(t.name for t in TERMS if t.family == "agent" and t.paper and "@" not in t.name)
#: vinepaper's own agent-free controllers of the benchmark, in table order (registered by
#: :mod:`vinepaper.experiments.controllers`).
CONTROLLERS = tuple(t.name for t in TERMS if t.family == "controller")


def register(t: Term) -> None:
    """Add ``t`` (a name not yet in :data:`TERMS`) to the table, after the others: every table, legend and list that
    reads the vocabulary when it is drawn, and :data:`ALGOS` (and :data:`PIPELINE_ALGOS` where ``t.pipeline``) for
    an agent, then name it. (vinepaper's own terms are the table above; this is for one's own agents.)"""
    global TERMS, ALGOS, PIPELINE_ALGOS
    if not isinstance(t, Term):
        raise TypeError(f"register a vinepaper.vocabulary.Term, got {type(t).__name__}")
    if t.name in BY_NAME:
        raise ValueError(f"{t.name!r} is already in the vocabulary (as {BY_NAME[t.name].label!r}): choose a new name")
    TERMS = (*TERMS, t)
    BY_NAME[t.name] = t
    ALGOS, PIPELINE_ALGOS = _agent_lists(TERMS)


def unregister(name: str) -> None:
    """Remove a term :func:`register` added (a test's, say); vinepaper's own stay."""
    global TERMS, ALGOS, PIPELINE_ALGOS
    if name in _OWN:
        raise ValueError(f"{name!r} is one of vinepaper's own terms and stays")
    TERMS = tuple(t for t in TERMS if t.name != name)
    BY_NAME.pop(name, None)
    ALGOS, PIPELINE_ALGOS = _agent_lists(TERMS)


def agent_colours() -> dict[str, str]:
    """Every agent with a fixed colour -> its colour (a registered one's included)."""
    return {t.name: t.colour for t in TERMS if t.family == "agent" and t.colour is not None}


def term(name: str) -> Term | None:
    """The :class:`Term` of ``name``, or None."""
    return BY_NAME.get(name)


def label(name: str) -> str:
    """What tables and figures call ``name``: its :class:`Term`'s label, else the name in capitals."""
    t = BY_NAME.get(name)
    return t.label if t is not None else name.upper()


def colour(name: str) -> str | None:
    """The figure colour of ``name``, or None (the default cycle)."""
    t = BY_NAME.get(name)
    return t.colour if t is not None else None


def colours() -> dict[str, str]:
    """Every name with a fixed colour -> its colour."""
    return {t.name: t.colour for t in TERMS if t.colour is not None}


#: The profiles whose agents train on the general pool (not the paper's protocol): notebooks 07 and 08 show them
#: beside the notebook's own, and the paper-protocol claims leave them out.
POOL_PROFILES = ("general", "beyond")


#: The environment variable naming modules of one's own that register agents, planners or controllers
#: (comma-separated; :func:`load_plugins`), so that every process of a run knows them.
PLUGINS_ENV = "VINEPAPER_PLUGINS"


def load_plugins(names: str | None = None) -> list[str]:
    """Import each module named in ``names`` (default: :data:`PLUGINS_ENV`'s value), comma-separated; each
    registers what it adds when imported (:func:`vinepaper.experiments.registration.register_agent`,
    :func:`vinepaper.planners.register_planner`, :func:`vinepaper.experiments.controllers.register_controller`).
    ``import vinepaper`` runs it, so the command line, the pipeline's steps and the notebooks it runs, each a
    process of its own, know them. Returns the modules imported."""
    import importlib
    import os

    raw = os.environ.get(PLUGINS_ENV, "") if names is None else names
    loaded = []
    for module in (m.strip() for m in raw.split(",")):
        if not module:
            continue
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            raise ImportError(f"{PLUGINS_ENV} names {module!r}, which cannot be imported ({exc}): fix the name, or "
                              f"put its folder on PYTHONPATH") from exc
        loaded.append(module)
    return loaded
