"""The executable PFSM model: automata, waveform grammar, exact agreement with eq. (2)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from stressbot_gym.sim import dynamics, pfsm
from stressbot_gym.sim.groups import group_matrix
from stressbot_gym.sim.pfsm import Level, Waveform

R, B0, B1, D = Level.RESET, Level.BIT0, Level.BIT1, Level.DRIVE
MS = range(2, 9)


def wave(levels: list[int], durations: list[float] | None = None) -> Waveform:
    return Waveform(np.array(levels), np.ones(len(levels)) if durations is None else np.array(durations))


def bits_of(code: int, k: int) -> list[int]:
    return [B0 + ((code >> (k - 1 - i)) & 1) for i in range(k)]


# --- encoding and single modules -------------------------------------------------------------


@pytest.mark.parametrize(("m", "k"), [(1, 0), (2, 1), (3, 2), (4, 2), (5, 3), (8, 3), (9, 4), (126, 7)])
def test_bits_per_selection_is_ceil_log2(m: int, k: int) -> None:
    assert pfsm.bits_per_selection(m) == k
    assert len(pfsm.group_code(m - 1, m)) == k


def test_compiled_symbols_by_hand() -> None:
    w = pfsm.compile_waveform([2, 0], [0.25, 0.3], 3, drive_quantum=0.125)
    assert w.levels.tolist() == [R, B1, B0, D, D, R, B0, B0, D, D, D]
    # the fractional last pulse carries the remainder 0.3 - 2 * 0.125
    np.testing.assert_array_equal(w.durations[-3:], [0.125, 0.125, 0.3 - 0.25])
    assert w.durations[:3].tolist() == [0.125] * 3


@pytest.mark.parametrize("m", MS)
def test_module_accepts_exactly_its_code(m: int) -> None:
    k = pfsm.bits_per_selection(m)
    for g in range(m):
        mod = pfsm.PFSMModule(g, m)
        assert mod.n_states == k + 2
        for code in range(2**k):
            word = [R, *bits_of(code, k), D]
            assert mod.accepts(word) == (code == g)
        good = [R, *bits_of(g, k)]
        assert mod.accepts(good)  # u = 0 selection: arm raised, nothing moves
        assert not mod.accepts([*good, B0, D])  # one bit too many
        assert not mod.accepts([R, *bits_of(g, k)[:-1], D])  # cut before the last bit
        assert not mod.accepts([*bits_of(g, k), D])  # no sync since power-on
        assert mod.accepts([D, B1, B0, *good, D, D])  # RESET is a reset: earlier garbage is forgotten


@pytest.mark.parametrize("m", MS)
def test_transition_table_reset_and_drive_idempotent(m: int) -> None:
    for g in range(m):
        t = pfsm.PFSMModule(g, m).table
        assert (t[:, R] == 0).all()
        assert np.array_equal(t[t[:, D], D], t[:, D])  # a drive phase of any length is one transition
        assert not t.flags.writeable


# --- decoding ------------------------------------------------------------------------------


@pytest.mark.parametrize("m", MS)
def test_decoded_behaviour_equals_group_matrix(m: int) -> None:
    for n in sorted({1, 2**m - 2, max(1, 2 ** (m - 1) - 1)}):
        groups = group_matrix(n, m)
        seq = np.arange(m)
        w = pfsm.compile_waveform(seq, np.linspace(0.0, 3.5, m), m)
        b = pfsm.decode(w, groups)
        assert np.array_equal(b.drives, groups.astype(bool))
        assert np.array_equal(b.codes, seq)
        # each group selected alone gives its row
        for g in range(m):
            one = pfsm.decode(pfsm.compile_waveform([g], [1.0], m), groups)
            assert np.array_equal(one.drives[0], groups[g].astype(bool))


def test_decode_misread_flips_the_perceived_bits() -> None:
    groups = group_matrix(6)  # m = 3, k = 2
    w = pfsm.compile_waveform([0], [1.0], 3)
    misread = np.zeros((1, 6), dtype=np.int64)
    misread[0, 0] = 0b10  # robot R1 (group G3 = code 2) perceives code 2
    misread[0, 3] = 0b11  # robot R4 (group G1) perceives code 3, which no module accepts
    b = pfsm.decode(w, groups, misread)
    expected = groups[0].astype(bool)
    expected[0], expected[3] = True, False
    assert np.array_equal(b.drives[0], expected)
    with pytest.raises(ValueError, match=r"\[0, 2\*\*2\)"):
        pfsm.decode(w, groups, misread + 4)
    with pytest.raises(ValueError, match="shape"):
        pfsm.decode(w, groups, misread[:, :3])


@pytest.mark.parametrize("m", MS)
def test_inversion_masks_invert_with_fewest_bits(m: int) -> None:
    groups = group_matrix(2**m - 2, m)
    masks = pfsm.inversion_masks(groups)
    assert (masks >= 0).all()  # Table I: every robot can be inverted
    k = pfsm.bits_per_selection(m)
    for g in range(m):
        b = pfsm.decode(pfsm.compile_waveform([g], [1.0], m), groups, masks[g][None])
        assert np.array_equal(b.drives[0], ~groups[g].astype(bool))
    if m <= 4:  # brute force: no mask with fewer bits inverts
        acc = np.zeros((2**k, groups.shape[1]), bool)
        acc[:m] = groups.astype(bool)
        for g, j in itertools.product(range(m), range(groups.shape[1])):
            fewest = min(bin(x).count("1") for x in range(2**k) if acc[g ^ x, j] != acc[g, j])
            assert bin(int(masks[g, j])).count("1") == fewest


def test_inversion_impossible_for_degenerate_robots() -> None:
    groups = np.array([[0, 1, 1], [0, 1, 0]])  # robot 0 in no group, robot 1 in every group (m = 2)
    masks = pfsm.inversion_masks(groups)
    assert (masks[:, 0] == -1).all() and (masks[:, 1] == -1).all() and (masks[:, 2] >= 0).all()


# --- exact agreement with the abstract dynamics ----------------------------------------------


@pytest.mark.parametrize("m", MS)
def test_waveform_motion_equals_rollout_bit_for_bit(m: int) -> None:
    rng = np.random.default_rng(100 + m)
    n = min(2**m - 2, 40)
    groups = group_matrix(n, m)
    for quantum in (pfsm.DRIVE_QUANTUM, 2.0**-3, 4.0):
        seq = rng.integers(0, m, 4 * n)
        u = rng.uniform(0.0, 3.5, seq.size)
        u[::9] = 0.0
        u[1::11] = 3.5
        u[2::13] = quantum * rng.integers(1, 4)  # exact multiples: no fractional pulse
        pos, head = rng.uniform(0, 20, (n, 2)), rng.uniform(0, 2 * np.pi, n)
        r = rng.uniform(0.03, 0.07, n)
        w = pfsm.compile_waveform(seq, u, m, drive_quantum=quantum)
        P, H = pfsm.simulate_waveform(w, groups, pos, head, r)
        P0, H0 = dynamics.rollout(pos, head, groups, seq, u, r)
        assert np.array_equal(P, P0) and np.array_equal(H, H0)


def test_realised_u_is_bit_exact() -> None:
    rng = np.random.default_rng(7)
    q = pfsm.DRIVE_QUANTUM
    u = np.concatenate(
        (
            rng.uniform(0, 3.5, 2000),
            rng.uniform(0, 1e-3, 200),
            [
                0.0,
                5e-324,
                1e-300,
                q,
                np.nextafter(q, 0),
                np.nextafter(q, 1),
                3.5,
                np.nextafter(3.5, 0),
                1 / 3,
            ],
            [np.pi, 1000.0 + 1 / 7],
        )
    )
    sel = pfsm.parse_waveform(pfsm.compile_waveform(np.zeros(u.size, int), u, 2), 2)
    assert np.array_equal(sel.u, u)
    assert np.array_equal(sel.n_pulses, np.ceil(u / q).astype(int))


def test_waveform_cost_matches_compiled_waveform() -> None:
    rng = np.random.default_rng(3)
    for m in MS:
        seq = rng.integers(0, m, 30)
        u = rng.uniform(0, 3.5, 30)
        u[0] = 0.0
        w = pfsm.compile_waveform(seq, u, m)
        c = pfsm.waveform_cost(seq, u, m)
        assert c.symbols == len(w)
        assert c.drive_symbols == w.count(D)
        assert c.selection_symbols == w.count(R) + w.count(B0) + w.count(B1) == 30 * c.symbols_per_selection
        assert c.drive_time == pytest.approx(w.drive_time, rel=1e-15)
        assert c.duration == pytest.approx(w.duration, rel=1e-12)


def test_concatenation_and_records_round_trip() -> None:
    seq, u = [1, 0, 2], [0.5, 0.0, 1.25]
    whole = pfsm.compile_waveform(seq, u, 3)
    parts = [pfsm.compile_waveform([g], [x], 3) for g, x in zip(seq, u, strict=True)]
    joined = parts[0] + parts[1] + parts[2]
    assert np.array_equal(joined.levels, whole.levels) and np.array_equal(joined.durations, whole.durations)
    back = Waveform.from_records(whole.to_records())
    assert np.array_equal(back.levels, whole.levels) and np.array_equal(back.durations, whole.durations)
    assert not whole.levels.flags.writeable
    empty = pfsm.compile_waveform([], [], 3)
    assert len(empty) == 0 and pfsm.decode(empty, group_matrix(6)).drives.shape == (0, 6)


def test_robot_pfsm_size_table_one_and_individual() -> None:
    size = pfsm.robot_pfsm_size(group_matrix(6))
    assert size.bits == 2
    assert size.modules.tolist() == [1, 1, 2, 1, 2, 2]
    assert size.states.tolist() == [4, 4, 8, 4, 8, 8]
    # R5 = {G1, G3} = codes {00, 10}: the merged automaton only checks the second bit
    assert size.minimal_states.tolist() == [4, 4, 5, 4, 4, 4]
    ind = pfsm.robot_pfsm_size(np.eye(14, dtype=np.int8))
    assert ind.bits == 4 and (ind.modules == 1).all() and (ind.states == 6).all()
    assert (ind.minimal_states == 6).all()


# --- bad input -----------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [4, 255, -1, 1.5, float("nan")])
def test_symbol_outside_alphabet_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="not in the alphabet"):
        Waveform(
            np.array([R, B0, bad, D], dtype=np.float64 if isinstance(bad, float) else np.int64), np.ones(4)
        )


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_durations_are_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="durations"):
        Waveform(np.array([R, B0, D]), np.array([1.0, 1.0, bad]))


@pytest.mark.parametrize(
    ("levels", "match"),
    [
        ([B0, B1, D], "begin with a RESET"),
        ([D, R, B0, B1, D], "begin with a RESET"),
        ([R, B0, D, D], r"cut mid-selection: 1 of the 2 bit symbols.*DRIVE at index 2"),
        ([R, D], r"0 of the 2 bit symbols"),
        ([R, B0, B1, D, R, B1], r"selection 1 .* 1 of the 2 .*the end of the waveform"),
        ([R], r"0 of the 2 .*end"),
        ([R, R, B0, B1, D], r"selection 0 .*RESET at index 1"),
        ([R, B0, B1, B1, D], r"BIT1 symbol at index 3 inside its drive phase"),
        ([R, B0, B1, D, B0, D], r"BIT0 symbol at index 4 inside its drive phase"),
        ([R, B1, B1, D], r"broadcasts code 3, but the swarm has only 3 groups"),
    ],
)
def test_malformed_waveform_raises_and_never_moves_robots(levels: list[int], match: str) -> None:
    groups = group_matrix(6)  # m = 3, k = 2
    pos, head = np.arange(12.0).reshape(6, 2), np.zeros(6)
    pos0, head0 = pos.copy(), head.copy()
    w = wave(levels)
    with pytest.raises(ValueError, match=match):
        pfsm.decode(w, groups)
    with pytest.raises(ValueError, match=match):
        pfsm.simulate_waveform(w, groups, pos, head, 0.05)
    assert np.array_equal(pos, pos0) and np.array_equal(head, head0)


def test_malformed_tail_rejects_whole_waveform() -> None:
    good = pfsm.compile_waveform([0, 1, 2], [1.0, 2.0, 3.0], 3)
    cut = Waveform(good.levels[:-1].copy(), good.durations[:-1].copy()) + wave([R, B1])
    with pytest.raises(ValueError, match="selection 3"):
        pfsm.simulate_waveform(cut, group_matrix(6), np.zeros((6, 2)), np.zeros(6), 0.05)


def test_selection_cut_before_drive_phase_is_a_zero_step() -> None:
    # Documented limit: RESET + k bits then the end is a well-formed u = 0 step.
    b = pfsm.decode(wave([R, B0, B1]), group_matrix(6))
    assert b.u.tolist() == [0.0] and np.array_equal(b.drives[0], group_matrix(6)[1].astype(bool))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sequence": [3], "u": [1.0]}, r"\[0, 3\)"),
        ({"sequence": [-1], "u": [1.0]}, r"\[0, 3\)"),
        ({"sequence": [0], "u": [-0.1]}, ">= 0"),
        ({"sequence": [0], "u": [float("nan")]}, "finite"),
        ({"sequence": [0, 1], "u": [1.0]}, "equal length"),
        ({"sequence": [0.5], "u": [1.0]}, "integer"),
        ({"sequence": [0], "u": [1.0], "drive_quantum": 1e-3}, "power of two"),
        ({"sequence": [0], "u": [1.0], "drive_quantum": 0.0}, "power of two"),
        ({"sequence": [0], "u": [1e6], "drive_quantum": 2.0**-10}, "drive pulses"),
    ],
)
def test_compile_rejects_bad_plans(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        pfsm.compile_waveform(n_groups=3, **kwargs)


def test_single_group_needs_no_bits() -> None:
    groups = np.ones((1, 3), dtype=np.int8)
    w = pfsm.compile_waveform([0, 0], [1.0, 0.0], 1)
    assert w.levels.tolist()[:2] == [R, D] and w.levels[-1] == R
    b = pfsm.decode(w, groups)
    assert b.drives.all() and b.u.tolist() == [1.0, 0.0]
