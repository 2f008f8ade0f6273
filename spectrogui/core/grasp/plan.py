"""A dataset plan: which classes to grasp, how often, in which order, and how far along it is.

A :class:`Plan` is classes x repeats (the paper: 5 repeats, the object rotated 20 degrees
between repeats), in ``order`` "by_class" (all repeats of one class, then the next) or
"interleaved" (one of each class, then the second of each, ...), each class with an object
instance id. It is read from TOML (``resources/example_plan.toml`` documents the format) and
checked against the taxonomy: every problem is a :class:`PlanError` naming the file and key.

Progress lives in the session file itself: :func:`attach_plan` stores the plan in the meta key
``"plan"``, trials carry their ``plan_index``, and skips are stored in ``"plan_skips"``. So
after a crash or a restart :func:`next_entry` (or :meth:`Plan.next_trial`) is the first entry
without a completed trial that was not skipped: failed, aborted and interrupted entries are
offered again (retry) unless skipped with a reason (:func:`skip_entry`).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

from spectrogui.core.toml_file import read_toml

__all__ = [
    "PLAN_FORMAT",
    "PlanError",
    "PlanEntry",
    "Plan",
    "Recalibration",
    "load_plan",
    "attach_plan",
    "stored_plan",
    "entry_status",
    "next_entry",
    "skip_entry",
    "skips",
    "ORDERS",
]

#: The ``format`` key a plan file carries.
PLAN_FORMAT = "spectrogui-plan"
#: Accepted values of ``order``.
ORDERS = ("by_class", "interleaved")
_META_PLAN = "plan"
_META_SKIPS = "plan_skips"


class PlanError(ValueError):
    """A plan that cannot be used; ``str(err)`` is ``"<source>: <problem>"``."""

    def __init__(self, source: str, problem: str) -> None:
        self.source = source
        self.problem = problem
        super().__init__(f"{source}: {problem}")


@dataclass(frozen=True)
class PlanEntry:
    """One planned trial: ``index`` in the plan (0-based, stored as the trial's
    ``plan_index``), class ``label`` ("kiwi/real"), ``object_id``, ``repeat`` (0-based) and
    ``rotation_deg`` of the object (degrees, ``repeat * rotation_step_deg``)."""

    index: int
    label: str
    object_id: str | None
    repeat: int
    rotation_deg: float

    def describe(self, taxonomy=None) -> str:
        """``"kiwi (real), rotated 20°"`` (display name from ``taxonomy`` if given)."""
        name = taxonomy.display_name(self.label) if taxonomy is not None else self.label
        return f"{name}, rotated {self.rotation_deg:g}°"


@dataclass(frozen=True)
class Recalibration:
    """How often a plan wants its dark/white references re-taken between trials:
    every ``every`` trials (``unit`` "trials") or minutes (``unit`` "min")."""

    every: float
    unit: str  # "trials" | "min"

    def __str__(self) -> str:
        unit = "trial" if self.unit == "trials" and self.every == 1 else self.unit
        return f"{self.every:g} {unit}"

    def due(self, trials_since: int, seconds_since: float) -> bool:
        """True when ``trials_since`` trials ran or ``seconds_since`` seconds passed since
        the references were taken (whichever this policy counts)."""
        if self.unit == "trials":
            return trials_since >= self.every
        return seconds_since >= self.every * 60.0

    @classmethod
    def parse(cls, value: Any, source: str) -> Recalibration:
        """``5`` or ``"5 trials"`` (trials), ``"30 min"`` (minutes); PlanError otherwise."""
        problem = (
            f'recalibrate_every must be a number of trials (5, "5 trials") or of minutes '
            f'("30 min"), not {value!r}.'
        )
        if isinstance(value, bool):
            raise PlanError(source, problem)
        if isinstance(value, int):
            number, unit = float(value), "trials"
        elif isinstance(value, str) and len(value.split()) == 2:
            text, word = value.split()
            unit = {"trial": "trials", "trials": "trials", "min": "min", "minutes": "min"}.get(
                word.lower(), ""
            )
            try:
                number = float(text)
            except ValueError:
                raise PlanError(source, problem) from None
            if not unit:
                raise PlanError(source, problem)
        else:
            raise PlanError(source, problem)
        if not (number > 0 and number < 1e6) or (unit == "trials" and not number.is_integer()):
            raise PlanError(source, problem)
        return cls(number, unit)


@dataclass(frozen=True)
class Plan:
    """``classes``: class ids in plan order; ``object_ids``: ``{class id: instance id}``;
    ``repeats`` per class; ``rotation_step_deg`` between repeats (degrees); ``order``
    "by_class" or "interleaved"; ``name`` for people; ``recalibrate_every``: re-take the
    references between trials this often (None: only when they are missing or stale)."""

    classes: tuple[str, ...]
    repeats: int = 5
    rotation_step_deg: float = 20.0
    order: str = "by_class"
    object_ids: tuple[tuple[str, str], ...] = ()
    name: str = ""
    recalibrate_every: Recalibration | None = None

    @property
    def entries(self) -> list[PlanEntry]:
        """Every planned trial, in order."""
        ids = dict(self.object_ids)
        if self.order == "by_class":
            pairs = [(c, r) for c in self.classes for r in range(self.repeats)]
        else:
            pairs = [(c, r) for r in range(self.repeats) for c in self.classes]
        return [
            PlanEntry(i, c, ids.get(c), r, float(r * self.rotation_step_deg))
            for i, (c, r) in enumerate(pairs)
        ]

    def __len__(self) -> int:
        return len(self.classes) * self.repeats

    def to_dict(self) -> dict[str, Any]:
        """The plan as TOML-like data (what :func:`attach_plan` stores in the session)."""
        ids = dict(self.object_ids)
        classes = [{"id": c, **({"object_id": ids[c]} if c in ids else {})} for c in self.classes]
        out: dict[str, Any] = {
            "format": PLAN_FORMAT,
            "version": 1,
            "name": self.name,
            "repeats": self.repeats,
            "rotation_step_deg": self.rotation_step_deg,
            "order": self.order,
            "classes": classes,
        }
        if self.recalibrate_every is not None:  # absent otherwise: older sessions compare equal
            out["recalibrate_every"] = str(self.recalibrate_every)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<plan>", taxonomy=None) -> Plan:
        """Parse and check plan data; ``taxonomy`` (default: the shipped one) must hold
        every class id. Raises :class:`PlanError` naming the key."""
        if taxonomy is None:
            from spectrogui.core.taxonomy.classes import default_taxonomy

            taxonomy = default_taxonomy()
        if not isinstance(data, dict):
            raise PlanError(source, "is not a table of settings.")
        fmt = data.get("format", PLAN_FORMAT)
        if fmt != PLAN_FORMAT:
            raise PlanError(source, f"format must be {PLAN_FORMAT!r}, not {fmt!r}.")
        version = data.get("version", 1)
        if isinstance(version, bool) or not isinstance(version, int) or version < 1:
            raise PlanError(source, f"version must be a whole number from 1, not {version!r}.")
        if version > 1:
            raise PlanError(
                source,
                f"is a version {version} plan; this SpectroGUI reads version 1 plans: "
                "update SpectroGUI.",
            )
        known = {
            "format",
            "version",
            "name",
            "repeats",
            "rotation_step_deg",
            "order",
            "classes",
            "recalibrate_every",
        }
        for key in data:
            if key not in known:
                raise PlanError(source, f"unknown key {key!r} (known: {', '.join(sorted(known))}).")
        repeats = data.get("repeats", 5)
        if isinstance(repeats, bool) or not isinstance(repeats, int) or not 1 <= repeats <= 1000:
            raise PlanError(
                source, f"repeats must be a whole number from 1 to 1000, not {repeats!r}."
            )
        step = data.get("rotation_step_deg", 20.0)
        if isinstance(step, bool) or not isinstance(step, (int, float)) or not -360 <= step <= 360:
            raise PlanError(
                source,
                f"rotation_step_deg must be a number of degrees from -360 to 360, not {step!r}.",
            )
        order = data.get("order", "by_class")
        if order not in ORDERS:
            raise PlanError(
                source, f"order must be {' or '.join(map(repr, ORDERS))}, not {order!r}."
            )
        name = data.get("name", "")
        if not isinstance(name, str):
            raise PlanError(source, f"name must be text, not {name!r}.")
        raw = data.get("classes")
        if not isinstance(raw, list) or not raw:
            raise PlanError(
                source, "classes must be a non-empty list of class ids or [[classes]] tables."
            )
        classes: list[str] = []
        object_ids: list[tuple[str, str]] = []
        for i, item in enumerate(raw):
            where = f"classes[{i}]"
            if isinstance(item, str):
                cid, oid = item, None
            elif isinstance(item, dict):
                extra = set(item) - {"id", "object_id"}
                if extra:
                    raise PlanError(
                        source, f"{where}: unknown key {sorted(extra)[0]!r} (known: id, object_id)."
                    )
                cid, oid = item.get("id"), item.get("object_id")
                if oid is not None and (not isinstance(oid, str) or not oid.strip()):
                    raise PlanError(
                        source, f"{where}.object_id must be non-empty text, not {oid!r}."
                    )
            else:
                raise PlanError(source, f"{where} must be a class id or a table, not {item!r}.")
            if not isinstance(cid, str) or cid not in taxonomy:
                hint = ""
                if isinstance(cid, str):
                    near = [c.id for c in taxonomy.search(cid.split("/")[0])][:3]
                    hint = f" (did you mean {', '.join(near)}?)" if near else ""
                raise PlanError(
                    source,
                    f"{where}.id {cid!r} is not a class of the taxonomy"
                    f"{hint}; class ids look like 'kiwi/real'.",
                )
            if cid in classes:
                raise PlanError(source, f"{where}.id {cid!r} is listed twice.")
            classes.append(cid)
            if oid is not None:
                object_ids.append((cid, oid.strip()))
        recal = data.get("recalibrate_every")
        recalibration = None if recal is None else Recalibration.parse(recal, source)
        return cls(
            tuple(classes),
            int(repeats),
            float(step),
            order,
            tuple(object_ids),
            name,
            recalibration,
        )

    # -- progress in a session ---------------------------------------------------------------
    def next_trial(self, session) -> PlanEntry | None:
        """The first entry of this plan without a completed trial in ``session`` and not
        skipped (None when the plan is done)."""
        return next_entry(session, self)

    def status(self, session) -> dict[int, str]:
        """``{entry index: status}`` in ``session``, see :func:`entry_status`."""
        return entry_status(session, self)


def load_plan(path: str | os.PathLike, taxonomy=None) -> Plan:
    """Read a plan TOML file; :class:`PlanError` for a missing, unreadable or invalid one."""
    data = read_toml(path, PlanError, "plan")
    source = str(path)
    return Plan.from_dict(data, source, taxonomy)


def stored_plan(session, taxonomy=None) -> Plan | None:
    """The plan stored in ``session`` (None if there is none)."""
    data = session.meta.get(_META_PLAN)
    if data is None:
        return None
    return Plan.from_dict(data, f"{session.path} (stored plan)", taxonomy)


def attach_plan(session, plan: Plan) -> Plan:
    """Store ``plan`` in ``session`` (committed) unless it is already there; returns it.

    Raises :class:`PlanError` if the session holds a different plan (one session, one plan).
    """
    current = session.meta.get(_META_PLAN)
    if current is not None:
        if current != plan.to_dict():
            raise PlanError(
                str(session.path),
                "already holds a different plan; continue it "
                "with the same plan file or use a new session.",
            )
        return plan
    session.set_meta(_META_PLAN, plan.to_dict())
    session.commit()
    return plan


def skips(session) -> dict[int, str]:
    """``{entry index: reason}`` of the skipped entries."""
    return {int(s["index"]): str(s.get("reason", "")) for s in session.meta.get(_META_SKIPS, [])}


def skip_entry(session, index: int, reason: str) -> None:
    """Skip plan entry ``index`` with ``reason`` (required), committed at once."""
    if not str(reason).strip():
        raise ValueError("a skip needs a reason")
    items = [s for s in session.meta.get(_META_SKIPS, []) if int(s["index"]) != int(index)]
    items.append({"index": int(index), "reason": str(reason).strip(), "at": time.time()})
    session.set_meta(_META_SKIPS, items)
    session.commit()


def entry_status(session, plan: Plan) -> dict[int, str]:
    """``{entry index: status}``: "completed" if a trial of it completed, else "skipped",
    else the status of its latest trial ("failed", "aborted", "interrupted"), else
    "pending"."""
    latest: dict[int, str] = {}
    done: set[int] = set()
    for t in session.trials():
        if t.plan_index is None:
            continue
        latest[t.plan_index] = t.status
        if t.status == "completed":
            done.add(t.plan_index)
    skipped = skips(session)
    out = {}
    for e in plan.entries:
        if e.index in done:
            out[e.index] = "completed"
        elif e.index in skipped:
            out[e.index] = "skipped"
        else:
            out[e.index] = latest.get(e.index, "pending")
    return out


def next_entry(session, plan: Plan) -> PlanEntry | None:
    """The first entry neither completed nor skipped (None: the plan is done)."""
    status = entry_status(session, plan)
    for e in plan.entries:
        if status[e.index] not in ("completed", "skipped"):
            return e
    return None
