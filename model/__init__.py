"""The protocol model: the single source of protocol truth.

Pure data and pure functions; no I/O, no global state, no randomness.

>>> from mrtm.model import Model, Params, get_profile, Tick
>>> m = Model(Params(n_robots=2, n_treasures=1), get_profile("authors"))
>>> m.step(m.init_state(), Tick()).clock
1
"""

from .connectivity import connectivity_graph, graph_links, imposed_graph, neighbours
from .errors import (
    ActionNotEnabled,
    ConfigError,
    InvalidScheduleError,
    MrtmError,
    RuleError,
    UnknownNameError,
)
from .iteration import (
    Env,
    Environment,
    environment_choices,
    iteration_steps,
    link_choices,
    subsets,
)
from .ops import PY, Ops, PyOps
from .receipt import (
    CHARGER_TASKS,
    COLLECTION,
    NO_PLACE,
    NO_TIME,
    TRAVEL_TASKS,
    Receipt,
    Schedule,
    TaskType,
    charger,
    idle_receipt,
    initial_schedule,
    movement_target,
    place_name,
    treasure,
)
from .resolve import resolve_rule
from .rule_parts import expired_receipt
from .rules import (
    EXPIRY_RULES,
    MERGE_RULES,
    PROFILES,
    ExpiryRule,
    MergeRule,
    Profile,
    beaten_claim,
    get_profile,
    join_receipt,
    newer,
    profile_names,
)
from .serial import (
    DecodeError,
    action_from_dict,
    action_to_dict,
    receipt_from_dict,
    receipt_to_dict,
    state_digest,
    state_from_dict,
    state_to_dict,
)
from .system import (
    ACTION_TYPES,
    Act,
    Action,
    Arrive,
    Drain,
    Exchange,
    Expire,
    Heartbeat,
    LinkDown,
    LinkUp,
    Model,
    Params,
    RobotState,
    SetLinks,
    Silence,
    State,
    Tick,
    normalize_links,
)

__all__ = [
    "Env",
    "Environment",
    "environment_choices",
    "iteration_steps",
    "link_choices",
    "subsets",
    "ACTION_TYPES",
    "CHARGER_TASKS",
    "COLLECTION",
    "EXPIRY_RULES",
    "MERGE_RULES",
    "NO_PLACE",
    "NO_TIME",
    "PROFILES",
    "PY",
    "TRAVEL_TASKS",
    "Act",
    "Action",
    "ActionNotEnabled",
    "RuleError",
    "Arrive",
    "ConfigError",
    "Drain",
    "Exchange",
    "Expire",
    "ExpiryRule",
    "Heartbeat",
    "InvalidScheduleError",
    "LinkDown",
    "LinkUp",
    "MergeRule",
    "Model",
    "MrtmError",
    "Ops",
    "Params",
    "Profile",
    "PyOps",
    "Receipt",
    "RobotState",
    "Schedule",
    "SetLinks",
    "Silence",
    "State",
    "TaskType",
    "Tick",
    "UnknownNameError",
    "beaten_claim",
    "charger",
    "connectivity_graph",
    "expired_receipt",
    "get_profile",
    "graph_links",
    "idle_receipt",
    "imposed_graph",
    "initial_schedule",
    "join_receipt",
    "movement_target",
    "neighbours",
    "newer",
    "normalize_links",
    "place_name",
    "profile_names",
    "treasure",
]
__all__ += ["resolve_rule"]

__all__ += [  # serial
    "DecodeError",
    "action_from_dict",
    "action_to_dict",
    "receipt_from_dict",
    "receipt_to_dict",
    "state_digest",
    "state_from_dict",
    "state_to_dict",
]
