"""Rules by name: a built-in profile, a user's ``module:attr``, or the object itself.

Every command that takes ``--rule`` (or a profile name) resolves it here, so a rule
spec means the same thing to ``mrtm check``, ``simulate``, ``reproduce`` and
``compare``.  A user's module is imported as ``python -m`` would find it: the
current folder comes first on the import path.
"""

from __future__ import annotations

import importlib
import os
import re
import sys

from .errors import ConfigError, UnknownNameError
from .rules import EXPIRY_RULES, MergeRule, Profile, get_profile

#: Files of the users' rule modules imported so far: an exception raised in one of
#: them is the rule's fault, and the command line says so (not "a bug in mrtm").
USER_FILES: set[str] = set()

_SPEC = re.compile(r"^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*:[A-Za-z_]\w*$")


def resolve_rule(target: str | Profile | MergeRule) -> Profile:
    """The profile a name, a ``module:attr`` spec or a rule object stands for.

    A :class:`MergeRule` alone runs with the ``sound`` expiry rule.

    Raises
    ------
    ConfigError
        An empty or malformed spec, a module that fails to import (its own error
        line is quoted), or an attribute that is not a rule.
    UnknownNameError
        An unknown built-in name, or an attribute the module does not have
        (``available=[...]`` lists the rules it does hold).

    Examples
    --------
    >>> resolve_rule("sound").name
    'sound'
    >>> resolve_rule("mrtm.properties.examples:sound_copy").expiry.name
    'sound'
    >>> resolve_rule("")
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: empty rule name: give a profile name or module:attr
    >>> resolve_rule("./mine.py:rule")
    Traceback (most recent call last):
    ...
    mrtm.model.errors.ConfigError: bad rule spec './mine.py:rule': expected module:attr with a dotted module name (mine:rule for ./mine.py)
    """
    if isinstance(target, Profile):
        return target
    if isinstance(target, MergeRule):
        return Profile(target.name, EXPIRY_RULES["sound"], target, target.doc)
    if not isinstance(target, str):
        raise ConfigError(f"a rule is a name, module:attr or a rule object, got {target!r}")
    if not target.strip():
        raise ConfigError("empty rule name: give a profile name or module:attr")
    if ":" not in target:
        return get_profile(target)
    if not _SPEC.match(target):
        hint = ""
        path = target.rpartition(":")[0]
        if path.endswith(".py"):
            stem = os.path.splitext(os.path.basename(path))[0]
            hint = f" ({stem}:{target.rpartition(':')[2]} for {path})"
        raise ConfigError(
            f"bad rule spec {target!r}: expected module:attr with a dotted module name{hint}"
        )
    mod_name, _, attr = target.partition(":")
    module = _import(mod_name)
    if not hasattr(module, attr):
        names = [k for k, v in vars(module).items() if isinstance(v, Profile | MergeRule)]
        raise UnknownNameError(f"rule in {mod_name}", attr, names)
    obj = getattr(module, attr)
    if not isinstance(obj, Profile | MergeRule):
        raise ConfigError(
            f"{target} is a {type(obj).__name__}; a rule must be a mrtm.model.Profile or MergeRule"
        )
    return resolve_rule(obj)


def _import(name: str) -> object:
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)
    try:
        module = importlib.import_module(name)
    except ImportError as exc:
        raise ConfigError(f"cannot import rule module {name!r}: {exc}") from None
    except Exception as exc:  # the user's module raised while importing: quote its error
        where = ""
        tb = exc.__traceback__
        while tb is not None:
            if tb.tb_frame.f_code.co_filename.endswith(f"{name.rpartition('.')[2]}.py"):
                where = f" (line {tb.tb_lineno})"
            tb = tb.tb_next
        if isinstance(exc, SyntaxError):
            where = f" (line {exc.lineno})"
        raise ConfigError(
            f"rule module {name!r} failed to import{where}: {type(exc).__name__}: {exc}"
        ) from None
    path = getattr(module, "__file__", None)
    if path:
        USER_FILES.add(os.path.abspath(path))
    return module
