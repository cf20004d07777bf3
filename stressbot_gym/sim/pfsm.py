"""Executable Physical Finite-State Machine (PFSM) model of group selection (paper Sec. II-B, III-A).

The paper's robots respond to a *temporal sequence* of a few voltage levels
rather than to a level directly.  Each robot carries one PFSM module per group
it belongs to; broadcasting the code of group ``g`` makes exactly the modules of
``g`` accept, which raises the steering arm of their robots (they drive) while
every other robot keeps its arm lowered (it pivots).  This module makes that
mechanism executable: it compiles an activation sequence ``(group, u)`` into a
waveform of symbols, runs every robot's modules on it, and moves the robots.
With no faults injected the result is bit-for-bit the abstract dynamics of
:func:`stressbot_gym.sim.dynamics.rollout`.

The paper fixes only the principle (a few levels, one module per group,
``k = ceil(log2 m)`` bits to select one of ``m`` groups, selected group drives,
others turn).  Everything below is a modelling choice of this implementation.

Alphabet
    Four voltage levels, :class:`Level`: ``RESET`` (V0, idle / synchronise),
    ``BIT0`` (VL, low: bit 0), ``BIT1`` (VH, high: bit 1) and ``DRIVE`` (VD,
    the actuation level that powers the scratch-drive actuator, USDA).  They
    are ordinal labels; real voltages would be chosen well apart from the
    arm's pull-down and release thresholds, as in GCSR control.

Encoding of one step ``(g, u)``
    ``RESET``, then ``k = ceil(log2 m)`` bit symbols spelling the 0-based group
    index ``g`` in binary, most significant bit first (G1 is code 0), then a
    *drive phase* of ``ceil(u / q)`` ``DRIVE`` pulses.  Every symbol lasts one
    clock period ``q`` (the drive quantum, :data:`DRIVE_QUANTUM` ``= 2**-10``)
    except the last pulse of a drive phase, which carries the fractional
    remainder ``u - floor(u / q) * q`` as an analog duration.  Durations are in
    length units at unit drive speed (``Delta T = 1`` in eq. 2), so the drive
    time of a phase *is* its ``u``.  ``q`` must be a power of two: then
    ``floor(u / q) * q`` and the remainder are exact floating-point numbers and
    the pulses sum back to ``u`` bit for bit, which is what lets a decoded
    waveform reproduce the abstract dynamics exactly.  ``u = 0`` is a valid
    step with an empty drive phase: arms are set, nothing moves.  With
    ``m = 1`` there are no bits and ``RESET`` alone selects the only group.

A module (:class:`PFSMModule`), one per group ``g``
    ``k + 2`` states: ``s_0 .. s_{k-1}`` ("synchronised, ``i`` bits of my code
    matched so far"), ``ACCEPT`` (``= s_k``) and ``WAIT`` (idle / rejected,
    the power-on state).  Transitions: ``RESET`` goes to ``s_0`` from every
    state (the reset); from ``s_i`` the bit matching bit ``i`` of the code goes
    to ``s_{i+1}``, the other bit to ``WAIT``; a bit in ``ACCEPT`` or ``WAIT``
    goes to ``WAIT``; ``DRIVE`` keeps ``ACCEPT`` and sends every other state to
    ``WAIT``.  The module accepts exactly the word ``RESET code(g) DRIVE*``.

A robot
    Carries the modules of the groups it belongs to (Table I columns).  All of
    them read the same symbol stream, since they sense the same substrate
    voltage at the same time.  The steering arm is a Moore output: raised iff
    one of the robot's modules is in ``ACCEPT`` (an OR of module outputs),
    lowered otherwise.  During ``DRIVE`` pulses the USDA of *every* robot is
    powered: a raised-arm robot moves straight, a lowered-arm one pivots about
    its arm at ``1 / r_j`` rad per length unit.  During ``RESET`` and bit
    symbols no robot moves: those levels are assumed below the USDA's
    actuation threshold (or the bits are short enough for the motion to be
    negligible).  A drive phase is integrated in closed form (a straight
    segment or a pivot), which is exact for eq. (1) and independent of how the
    phase is split into pulses; it is the eq. (2) step with the realised
    ``u``, i.e. :func:`dynamics.actuation` on the decoded arm states.

Reset and independence of steps
    ``RESET`` returns every module to ``s_0`` whatever its state, so each
    selection is decoded independently of history; :meth:`SwarmPFSM.decode`
    therefore runs all steps and all robots at once (``k + 1`` vectorised
    transitions in total).  Between waveforms the robots keep their state,
    which is harmless because a waveform must begin with ``RESET``.

Bad input
    Symbols outside the alphabet and non-finite or non-positive durations are
    refused when the :class:`Waveform` is built; grammar errors (no leading
    ``RESET``, fewer than ``k`` bits before a drive phase or before the end, a
    bit inside a drive phase, a code ``>= m``) are refused by
    :func:`parse_waveform` before any robot is stepped, so a malformed
    waveform never moves robots.  A waveform that ends right after ``k`` bits
    is a well-formed ``u = 0`` step: neither robots nor this parser can tell it
    from one cut before its drive phase.

Misreads
    A fault is modelled at the symbol level: ``misread[t, j]`` is an XOR mask
    on the ``k`` bits robot ``j`` perceives in selection ``t`` (bit ``i``,
    MSB first, has value ``2**(k-1-i)``).  A perceived code ``>= m`` (possible
    only after a misread) is accepted by no module.  :func:`inversion_masks`
    gives, per broadcast group and robot, the fewest misread bits that invert
    the robot's decision; :mod:`stressbot_gym.sim.uncertainty` uses it.

Size accounting (:func:`robot_pfsm_size`)
    Per robot: modules (groups it belongs to), states of its separate modules
    (``modules * (k + 2)``, the paper's "combined modules"), and the states of
    the minimal single automaton accepting the same codes (modules merged,
    shared prefixes and suffixes; never-sent codes counted as rejected).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property

import numpy as np
import numpy.typing as npt

from stressbot_gym.sim import dynamics
from stressbot_gym.sim.groups import validate_groups
from stressbot_gym.types import BoolArray, FloatArray, GroupMatrix, IntArray

__all__ = [
    "DRIVE_QUANTUM",
    "MAX_DRIVE_PULSES",
    "Behaviour",
    "Level",
    "PFSMModule",
    "PFSMSize",
    "Selections",
    "SwarmPFSM",
    "Waveform",
    "WaveformCost",
    "bits_per_selection",
    "compile_waveform",
    "decode",
    "group_code",
    "inversion_masks",
    "parse_waveform",
    "robot_pfsm_size",
    "simulate_waveform",
    "waveform_cost",
]


class Level(IntEnum):
    """The alphabet: voltage levels of the global control signal."""

    RESET = 0
    """V0: idle / synchronise; every module returns to its first state."""
    BIT0 = 1
    """VL: a 0 bit of a group code."""
    BIT1 = 2
    """VH: a 1 bit of a group code."""
    DRIVE = 3
    """VD: an actuation pulse; raised-arm robots drive, the others pivot."""


N_LEVELS = len(Level)

DRIVE_QUANTUM: float = 2.0**-10
"""Default clock period ``q`` (about 1e-3 length units): every symbol lasts ``q``
except the fractional last pulse of a drive phase.  A power of two, so that
pulses sum back to ``u`` exactly."""

MAX_DRIVE_PULSES: int = 2**26
"""Refuse to compile waveforms with more drive pulses than this (memory guard)."""

_LEVEL_NAMES = ", ".join(f"{lv.value}={lv.name}" for lv in Level)


def bits_per_selection(n_groups: int) -> int:
    """``k = ceil(log2 m)``: bit symbols needed to select one of ``m`` groups (0 for ``m = 1``)."""
    if int(n_groups) != n_groups or n_groups < 1:
        raise ValueError(f"n_groups must be a positive integer, got {n_groups!r}")
    return (int(n_groups) - 1).bit_length()


def group_code(group: int, n_groups: int) -> tuple[int, ...]:
    """The ``k`` bits (MSB first) that select 0-based ``group`` among ``n_groups``.

    >>> group_code(2, 3)
    (1, 0)
    """
    k = bits_per_selection(n_groups)
    if int(group) != group or not 0 <= group < n_groups:
        raise ValueError(f"group must be an integer in [0, {n_groups}), got {group!r}")
    return tuple((int(group) >> (k - 1 - i)) & 1 for i in range(k))


def _check_quantum(drive_quantum: float) -> float:
    q = float(drive_quantum)
    if not (math.isfinite(q) and 2.0**-40 <= q <= 2.0**10 and math.frexp(q)[0] == 0.5):
        raise ValueError(
            f"drive_quantum must be a power of two in [2**-40, 2**10] (so that pulses sum back to u "
            f"exactly), got {drive_quantum!r}"
        )
    return q


@dataclass(frozen=True, eq=False)
class Waveform:
    """A control-signal waveform: one level and one duration per symbol.

    ``levels`` holds :class:`Level` values (``uint8``), ``durations`` the
    length of each symbol in length units at unit drive speed.  Construction
    checks the alphabet and the durations (finite, ``> 0``) and stores
    read-only copies; the grammar is checked by :func:`parse_waveform`.
    Waveforms concatenate with ``+``.
    """

    levels: npt.NDArray[np.uint8]
    durations: FloatArray

    def __post_init__(self) -> None:
        raw = np.asarray(self.levels)
        durations = np.array(self.durations, dtype=np.float64)
        if raw.ndim != 1 or durations.shape != raw.shape:
            raise ValueError(
                f"levels and durations must be 1-D of equal length, got shapes {raw.shape} and "
                f"{durations.shape}"
            )
        if raw.size and raw.dtype.kind not in "iub":
            as_float = raw.astype(np.float64)
            bad = ~np.isfinite(as_float) | (as_float != np.round(as_float))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"symbol {raw[i]!r} at index {i} is not in the alphabet {{{_LEVEL_NAMES}}}")
        ints = raw.astype(np.int64) if raw.size else np.zeros(0, np.int64)
        outside = (ints < 0) | (ints >= N_LEVELS)
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            raise ValueError(f"symbol {raw[i]!r} at index {i} is not in the alphabet {{{_LEVEL_NAMES}}}")
        bad_d = ~np.isfinite(durations) | (durations <= 0)
        if bad_d.any():
            i = int(np.flatnonzero(bad_d)[0])
            raise ValueError(f"symbol durations must be finite and > 0, got {durations[i]!r} at index {i}")
        levels = ints.astype(np.uint8)
        levels.flags.writeable = False
        durations.flags.writeable = False
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "durations", durations)

    def __len__(self) -> int:
        return int(self.levels.size)

    def __add__(self, other: Waveform) -> Waveform:
        if not isinstance(other, Waveform):
            return NotImplemented
        return Waveform(
            np.concatenate((self.levels, other.levels)), np.concatenate((self.durations, other.durations))
        )

    def count(self, level: Level | int) -> int:
        """Number of symbols at ``level``."""
        return int(np.count_nonzero(self.levels == int(level)))

    @property
    def duration(self) -> float:
        """Total duration of the waveform (all symbols)."""
        return float(self.durations.sum())

    @property
    def drive_time(self) -> float:
        """Total duration of the ``DRIVE`` pulses, i.e. the sum of the realised ``u``."""
        return float(self.durations[self.levels == Level.DRIVE].sum())

    def to_records(self) -> np.ndarray:
        """The waveform as a compact numpy structured array with fields ``level`` and ``duration``."""
        out = np.empty(len(self), dtype=[("level", np.uint8), ("duration", np.float64)])
        out["level"], out["duration"] = self.levels, self.durations
        return out

    @classmethod
    def from_records(cls, records: np.ndarray) -> Waveform:
        """Inverse of :meth:`to_records`."""
        return cls(records["level"], records["duration"])


def _check_plan(
    sequence: Sequence[int] | np.ndarray, u: Sequence[float] | np.ndarray, n_groups: int
) -> tuple[IntArray, FloatArray]:
    seq = np.asarray(sequence)
    uu = np.asarray(u, dtype=np.float64)
    if seq.ndim != 1 or seq.shape != uu.shape:
        raise ValueError(f"sequence and u must be 1-D of equal length, got shapes {seq.shape} and {uu.shape}")
    if seq.size and (seq.dtype.kind not in "iu" and not np.all(seq == np.round(seq))):
        raise ValueError("sequence must hold integer group indices")
    seq = seq.astype(np.int64)
    if seq.size and (seq.min() < 0 or seq.max() >= n_groups):
        raise ValueError(f"group indices must lie in [0, {n_groups}), got {seq.min()}..{seq.max()}")
    if not np.all(np.isfinite(uu)) or np.any(uu < 0):
        raise ValueError("u must be finite and >= 0 (MicroStressBots cannot reverse)")
    return seq, uu


def compile_waveform(
    sequence: Sequence[int] | np.ndarray,
    u: Sequence[float] | np.ndarray,
    n_groups: int,
    *,
    drive_quantum: float = DRIVE_QUANTUM,
) -> Waveform:
    """Compile an activation sequence into the waveform the signal generator would emit.

    Step ``t`` becomes ``RESET``, the ``k`` bits of ``sequence[t]`` (MSB first)
    and ``ceil(u[t] / q)`` ``DRIVE`` pulses whose durations sum to ``u[t]``
    exactly (see the module docstring).  ``sequence`` holds 0-based group
    indices in ``[0, n_groups)``, ``u`` finite values ``>= 0``.

    >>> w = compile_waveform([2], [0.25], 3, drive_quantum=0.125)
    >>> [Level(x).name for x in w.levels]
    ['RESET', 'BIT1', 'BIT0', 'DRIVE', 'DRIVE']
    """
    k = bits_per_selection(n_groups)
    q = _check_quantum(drive_quantum)
    seq, uu = _check_plan(sequence, u, n_groups)
    # u / q and n_full * q are exact because q is a power of two; the remainder is then exact too.
    n_full = np.floor(uu / q).astype(np.int64)
    rem = uu - n_full * q
    n_pulses = n_full + (rem > 0)
    if n_pulses.sum() > MAX_DRIVE_PULSES:
        raise ValueError(
            f"the waveform would have {int(n_pulses.sum())} drive pulses (> {MAX_DRIVE_PULSES}); "
            "use a larger drive_quantum"
        )
    step_len = 1 + k + n_pulses
    starts = (np.cumsum(step_len) - step_len).astype(np.int64)
    total = int(step_len.sum())
    levels = np.full(total, Level.DRIVE, dtype=np.uint8)
    durations = np.full(total, q)
    levels[starts] = Level.RESET
    if k:
        shifts = np.arange(k - 1, -1, -1)
        bits = (seq[:, None] >> shifts) & 1
        levels[starts[:, None] + 1 + np.arange(k)] = Level.BIT0 + bits
    frac = rem > 0
    durations[(starts + k + n_pulses)[frac]] = rem[frac]
    return Waveform(levels, durations)


@dataclass(frozen=True, eq=False)
class Selections:
    """A parsed waveform: per selection its start index, broadcast bits, code and drive time."""

    starts: IntArray
    """``(T,)`` index of each selection's ``RESET`` symbol."""
    bits: npt.NDArray[np.int64]
    """``(T, k)`` broadcast bits, MSB first."""
    codes: IntArray
    """``(T,)`` 0-based group index each selection broadcasts."""
    u: FloatArray
    """``(T,)`` realised drive time (sum of the phase's pulse durations)."""
    n_pulses: IntArray
    """``(T,)`` number of ``DRIVE`` pulses in each drive phase."""


def parse_waveform(waveform: Waveform, n_groups: int) -> Selections:
    """Check the grammar ``(RESET bit^k DRIVE*)*`` for ``n_groups`` groups and split into selections.

    Raises ``ValueError`` naming the first offending selection and symbol: no
    leading ``RESET``, a selection cut before its ``k`` bits (by a ``DRIVE``,
    a ``RESET`` or the end), a bit inside a drive phase, or a code that
    selects no group.  An empty waveform has no selections.
    """
    k = bits_per_selection(n_groups)
    if not isinstance(waveform, Waveform):
        raise TypeError(f"expected a Waveform, got {type(waveform).__name__}")
    lv = waveform.levels.astype(np.int64)
    n_sym = lv.size
    if n_sym and lv[0] != Level.RESET:
        raise ValueError(
            f"a waveform must begin with a RESET symbol (selections are RESET + {k} bits + DRIVE pulses), "
            f"got {Level(lv[0]).name} at index 0"
        )
    is_reset = lv == Level.RESET
    starts = np.flatnonzero(is_reset).astype(np.int64)
    n_sel = starts.size
    step_id = np.cumsum(is_reset) - 1
    pos = np.arange(n_sym) - starts[step_id] if n_sym else np.zeros(0, np.int64)
    is_bit = (lv == Level.BIT0) | (lv == Level.BIT1)
    in_bits = (pos >= 1) & (pos <= k)
    seg_len = np.diff(np.append(starts, n_sym))
    n_bits_found = np.bincount(step_id[in_bits & is_bit], minlength=n_sel) if n_sym else np.zeros(0, np.int64)
    # A selection is cut if its first k symbols after RESET are not all bits.
    cut = n_bits_found < k
    if cut.any():
        s = int(np.flatnonzero(cut)[0])
        got = 0
        while starts[s] + 1 + got < n_sym and got < k and is_bit[starts[s] + 1 + got]:
            got += 1
        after = int(starts[s]) + 1 + got
        what = "the end of the waveform" if after >= n_sym else f"{Level(lv[after]).name} at index {after}"
        raise ValueError(
            f"selection {s} (RESET at index {starts[s]}) is cut mid-selection: {got} of the {k} bit "
            f"symbols needed to select one of {n_groups} groups, then {what}"
        )
    stray = (pos > k) & (lv != Level.DRIVE)
    if stray.any():
        i = int(np.flatnonzero(stray)[0])
        raise ValueError(
            f"selection {int(step_id[i])} has a {Level(lv[i]).name} symbol at index {i} inside its drive "
            f"phase; a selection has exactly {k} bits"
        )
    bits = np.zeros((n_sel, k), dtype=np.int64)
    if k and n_sel:
        bits = (lv[starts[:, None] + 1 + np.arange(k)] == Level.BIT1).astype(np.int64)
    codes = (bits << np.arange(k - 1, -1, -1)).sum(axis=1).astype(np.int64)
    if codes.size and codes.max() >= n_groups:
        s = int(np.flatnonzero(codes >= n_groups)[0])
        raise ValueError(
            f"selection {s} (RESET at index {starts[s]}) broadcasts code {int(codes[s])}, but the swarm "
            f"has only {n_groups} groups"
        )
    drive = lv == Level.DRIVE
    # bincount adds in symbol order; with a power-of-two quantum every partial sum is exact.
    u = np.bincount(step_id[drive], weights=waveform.durations[drive], minlength=n_sel).astype(np.float64)
    n_pulses = np.maximum(seg_len - 1 - k, 0).astype(np.int64)
    return Selections(starts=starts, bits=bits, codes=codes, u=u, n_pulses=n_pulses)


@dataclass(frozen=True)
class PFSMModule:
    """The PFSM module of one group: an automaton accepting ``RESET code(group) DRIVE*``.

    States are numbered ``0 .. k-1`` (``s_i``: ``i`` bits matched), ``k``
    (:attr:`accept`) and ``k + 1`` (:attr:`wait`, the power-on state).
    :attr:`table` is the transition table ``delta[state, level]``.
    """

    group: int
    n_groups: int
    code: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "code", group_code(self.group, self.n_groups))

    @property
    def k(self) -> int:
        """Bits per selection."""
        return len(self.code)

    @property
    def n_states(self) -> int:
        """``k + 2``."""
        return self.k + 2

    @property
    def accept(self) -> int:
        """The accepting state (arm raised)."""
        return self.k

    @property
    def wait(self) -> int:
        """The idle / rejecting state, also the power-on state."""
        return self.k + 1

    @property
    def state_names(self) -> tuple[str, ...]:
        """Human-readable state names, index = state number."""
        return (*(f"s{i}" for i in range(self.k)), "ACCEPT", "WAIT")

    @cached_property
    def table(self) -> npt.NDArray[np.int8]:
        """``(k + 2, 4)`` transition table, read-only."""
        acc = self.accept
        # Every entry not set below is WAIT: a wrong bit, an extra bit, or DRIVE before the code is complete.
        t = np.full((self.n_states, N_LEVELS), self.wait, dtype=np.int8)
        t[:, Level.RESET] = 0
        for i, bit in enumerate(self.code):
            t[i, Level.BIT0 + bit] = i + 1
        t[acc, Level.DRIVE] = acc
        t.flags.writeable = False
        return t

    def transition(self, state: int, level: Level | int) -> int:
        """``delta(state, level)``."""
        return int(self.table[state, level])

    def run(self, levels: Sequence[int] | np.ndarray, state: int | None = None) -> int:
        """Feed ``levels`` one symbol at a time from ``state`` (default: power-on ``WAIT``); final state."""
        s = self.wait if state is None else int(state)
        for lv in levels:
            s = int(self.table[s, int(lv)])
        return s

    def accepts(self, levels: Sequence[int] | np.ndarray) -> bool:
        """Whether the module ends in ``ACCEPT`` (arm raised) after ``levels`` from power-on."""
        return self.run(levels) == self.accept


@dataclass(frozen=True, eq=False)
class Behaviour:
    """What a swarm did with a waveform, one row per selection."""

    codes: IntArray
    """``(T,)`` group index broadcast by each selection."""
    u: FloatArray
    """``(T,)`` realised drive time of each selection."""
    drives: BoolArray
    """``(T, n)`` robot ``j``'s arm is raised (it drives) during selection ``t``; otherwise it turns."""


class SwarmPFSM:
    """Every robot's PFSM modules, run vectorised over robots and selections.

    ``groups`` is the ``(m, n)`` allocation: robot ``j`` carries the module of
    group ``g`` iff ``groups[g, j] == 1``.  Modules of the same group are
    identical on every robot (same fabrication), so one table per group
    serves the whole swarm.
    """

    def __init__(self, groups: GroupMatrix) -> None:
        self.groups: GroupMatrix = validate_groups(groups)
        self.n_groups, self.n_robots = (int(s) for s in self.groups.shape)
        self.k = bits_per_selection(self.n_groups)
        self.modules = tuple(PFSMModule(g, self.n_groups) for g in range(self.n_groups))
        self.tables: npt.NDArray[np.int8] = np.stack([mod.table for mod in self.modules])
        self.accept = self.k
        self.wait = self.k + 1

    def decode(self, waveform: Waveform, misread: np.ndarray | None = None) -> Behaviour:
        """Feed ``waveform`` to every robot's modules; which robots drive in each selection.

        ``misread`` (optional, ``(T, n)`` integers in ``[0, 2**k)``) flips bits
        of what each robot perceives (see the module docstring).  The waveform
        is validated first; a ``ValueError`` leaves nothing decoded.
        """
        sel = parse_waveform(waveform, self.n_groups)
        n_sel, n, k = sel.codes.size, self.n_robots, self.k
        perceived = np.broadcast_to(sel.bits[:, None, :], (n_sel, n, k))
        if misread is not None:
            mask = np.asarray(misread)
            if mask.shape != (n_sel, n) or (mask.size and mask.dtype.kind not in "iu"):
                raise ValueError(f"misread must be an integer array of shape {(n_sel, n)}, got {mask.shape}")
            if mask.size and (mask.min() < 0 or mask.max() >= 2**k):
                raise ValueError(f"misread masks must lie in [0, 2**{k}), got {mask.min()}..{mask.max()}")
            perceived = perceived ^ ((mask.astype(np.int64)[..., None] >> np.arange(k - 1, -1, -1)) & 1)
        g_idx = np.arange(self.n_groups)[None, :, None]
        # RESET sends every state to s_0, so each selection starts from s_0 regardless of history.
        states = np.full((n_sel, self.n_groups, n), self.tables[0, self.wait, Level.RESET], dtype=np.int64)
        for i in range(k):
            states = self.tables[g_idx, states, (Level.BIT0 + perceived[:, :, i])[:, None, :]]
        # DRIVE is idempotent on every state, so a whole drive phase is one transition.
        has_drive = (sel.n_pulses > 0)[:, None, None]
        states = np.where(has_drive, self.tables[g_idx, states, Level.DRIVE], states)
        accepted = (states == self.accept) & self.groups.astype(bool)[None]
        return Behaviour(codes=sel.codes, u=sel.u, drives=accepted.any(axis=1))


def decode(waveform: Waveform, groups: GroupMatrix, misread: np.ndarray | None = None) -> Behaviour:
    """Feed ``waveform`` to the PFSMs of a swarm with allocation ``groups``; see :meth:`SwarmPFSM.decode`."""
    return SwarmPFSM(groups).decode(waveform, misread)


def simulate_waveform(
    waveform: Waveform,
    groups: GroupMatrix,
    positions: FloatArray,
    headings: FloatArray,
    turning_radius: float | FloatArray,
    *,
    misread: np.ndarray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Move a swarm with a waveform: decode it, then integrate each drive phase.

    Returns ``(P, H)`` shaped like :func:`dynamics.rollout`: ``(T+1, n, 2)``
    and ``(T+1, n)``, row 0 the start.  Robots move only during drive
    phases; each phase is :func:`dynamics.actuation` on the decoded arm states
    with the realised drive time, so without misreads the result equals
    ``dynamics.rollout`` on the compiled plan bit for bit.  The waveform is
    fully validated before any robot moves.
    """
    behaviour = decode(waveform, groups, misread)
    pos = np.asarray(positions, dtype=np.float64)
    head = np.asarray(headings, dtype=np.float64)
    n = behaviour.drives.shape[1]
    if pos.shape != (n, 2) or head.shape != (n,):
        raise ValueError(f"positions must be ({n}, 2) and headings ({n},), got {pos.shape} and {head.shape}")
    r = dynamics.as_radii(turning_radius, n)
    n_sel = behaviour.u.size
    P = np.empty((n_sel + 1, n, 2))
    H = np.empty((n_sel + 1, n))
    P[0], H[0] = pos, head
    for t in range(n_sel):
        drive, dtheta = dynamics.actuation(behaviour.drives[t], float(behaviour.u[t]), r)
        P[t + 1], H[t + 1] = dynamics.apply(P[t], H[t], drive, dtheta)
    return P, H


def inversion_masks(groups: GroupMatrix) -> IntArray:
    """``(m, n)`` fewest-bit misread masks that invert each robot's decision for each broadcast group.

    Entry ``[g, j]`` is the XOR mask on the ``k`` perceived bits with the
    fewest set bits (ties: the smallest mask) for which robot ``j`` drives
    when ``g`` is broadcast iff it should not.  ``-1`` where no mask exists
    (a robot in no group or, when ``m`` is a power of two, in every group).
    """
    g = validate_groups(groups).astype(bool)
    m, n = g.shape
    k = bits_per_selection(m)
    n_codes = 2**k
    accepts = np.zeros((n_codes, n), dtype=bool)
    accepts[:m] = g  # codes >= m are accepted by no module
    masks = np.arange(n_codes)
    popcount = np.array([bin(x).count("1") for x in masks])
    out = np.empty((m, n), dtype=np.int64)
    for sent in range(m):
        perceived = sent ^ masks
        inverts = accepts[perceived] != g[sent][None, :]  # (n_codes, n)
        cost = np.where(inverts, (popcount * n_codes + masks)[:, None], np.iinfo(np.int64).max)
        best = cost.argmin(axis=0)
        out[sent] = np.where(inverts[best, np.arange(n)], masks[best], -1)
    return out


@dataclass(frozen=True, eq=False)
class PFSMSize:
    """Per-robot PFSM hardware of an allocation (see :func:`robot_pfsm_size`)."""

    bits: int
    """``k``: bit symbols per selection."""
    modules: IntArray
    """``(n,)`` modules per robot (groups it belongs to)."""
    states: IntArray
    """``(n,)`` states of the robot's separate modules, ``modules * (k + 2)``."""
    minimal_states: IntArray
    """``(n,)`` states of the minimal single automaton with the same behaviour."""


def _minimal_dfa_states(codes: set[int], k: int) -> int:
    # Merged automaton: WAIT plus one state per distinct non-empty residual code set at each depth.
    total = 1
    for depth in range(k + 1):
        residuals = {}
        for c in codes:
            prefix, suffix = c >> (k - depth), c & ((1 << (k - depth)) - 1)
            residuals.setdefault(prefix, set()).add(suffix)
        total += len({frozenset(s) for s in residuals.values()})
    return total


def robot_pfsm_size(groups: GroupMatrix) -> PFSMSize:
    """Modules and states each robot must carry for ``groups``.

    For individual addressing pass the identity allocation (``np.eye(n)``):
    one module of ``ceil(log2 n) + 2`` states per robot.
    """
    g = validate_groups(groups)
    m, n = g.shape
    k = bits_per_selection(m)
    modules = g.sum(axis=0).astype(np.int64)
    codes = [set(np.flatnonzero(g[:, j]).tolist()) for j in range(n)]
    minimal = np.array([_minimal_dfa_states(c, k) if c else 1 for c in codes], dtype=np.int64)
    return PFSMSize(bits=k, modules=modules, states=modules * (k + 2), minimal_states=minimal)


@dataclass(frozen=True)
class WaveformCost:
    """Length of the waveform of a plan (see :func:`waveform_cost`)."""

    selections: int
    """Number of selections (steps)."""
    symbols_per_selection: int
    """``1 + k``: the ``RESET`` and the bits, excluding the drive phase."""
    selection_symbols: int
    """``selections * (1 + k)``."""
    drive_symbols: int
    """``DRIVE`` pulses, ``sum(ceil(u / q))``."""
    drive_time: float
    """``sum(u)``: time the robots are actuated (length units at unit speed)."""
    duration: float
    """Total waveform duration, ``selection_symbols * q + drive_time``."""

    @property
    def symbols(self) -> int:
        """All symbols of the waveform."""
        return self.selection_symbols + self.drive_symbols


def waveform_cost(
    sequence: Sequence[int] | np.ndarray,
    u: Sequence[float] | np.ndarray,
    n_groups: int,
    *,
    drive_quantum: float = DRIVE_QUANTUM,
) -> WaveformCost:
    """Length of ``compile_waveform(sequence, u, n_groups)`` without building it (any plan size)."""
    k = bits_per_selection(n_groups)
    q = _check_quantum(drive_quantum)
    seq, uu = _check_plan(sequence, u, n_groups)
    n_full = np.floor(uu / q).astype(np.int64)
    drive_symbols = int((n_full + (uu - n_full * q > 0)).sum())
    drive_time = float(uu.sum())
    return WaveformCost(
        selections=int(seq.size),
        symbols_per_selection=1 + k,
        selection_symbols=int(seq.size) * (1 + k),
        drive_symbols=drive_symbols,
        drive_time=drive_time,
        duration=int(seq.size) * (1 + k) * q + drive_time,
    )
