"""CSV logs: round trip, schema errors naming file/row/column, wraparound."""

from __future__ import annotations

import hashlib
import warnings

import numpy as np
import pytest

from formats import csv_fast
from formats.csv_log import read_csv_log, unwrap_counts, write_csv_log
from formats.errors import DamagedLogWarning, LogFormatError, UnknownColumnWarning
from formats.robot import Robot
from formats.run import RunLog, SonarChannel

HEADER = "t,ticks_left,ticks_right,sonar_front,sonar_rear\n"


def _write(tmp_path, text, name="log.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_round_trip_keeps_every_value(tmp_path):
    n = 50
    time_ns = np.arange(n, dtype=np.int64) * 10_000_000
    rng = np.random.default_rng(3)
    run = RunLog(
        time_ns=time_ns,
        ticks=np.cumsum(rng.integers(15, 25, (n, 2)), axis=0),
        sonar_front=SonarChannel(time_ns[::7], rng.uniform(0.5, 2.0, 8)),
        sonar_rear=SonarChannel(time_ns[3::7], np.r_[rng.uniform(0.5, 2.0, 6), np.inf]),
        commands=rng.normal(2000, 10, (n, 2)),
        gains=np.column_stack([np.ones(n), rng.uniform(0.99, 1.01, n)]),
        truth=rng.normal(size=(n, 3)),
    )
    path = tmp_path / "run.csv"
    write_csv_log(path, run)
    back = read_csv_log(path)
    np.testing.assert_array_equal(back.time_ns, run.time_ns)
    np.testing.assert_array_equal(back.ticks, run.ticks)
    for name in ("commands", "gains", "truth"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    for a, b in ((back.sonar_front, run.sonar_front), (back.sonar_rear, run.sonar_rear)):
        np.testing.assert_array_equal(a.time_ns, b.time_ns)
        np.testing.assert_array_equal(a.range_m, b.range_m)
    assert back.metadata.sha256 is not None
    assert len(back.metadata.sha256) == 64


def test_minimal_log_with_empty_sonar_cells(tmp_path):
    path = _write(tmp_path, HEADER + "0.0,0,0,1.5,\n0.01,20,21,,1.52\n0.02,40,42,inf,\n")
    run = read_csv_log(path)
    np.testing.assert_array_equal(run.ticks, [[0, 0], [20, 21], [40, 42]])
    np.testing.assert_array_equal(run.sonar_front.time_ns, [0, 20_000_000])
    np.testing.assert_array_equal(run.sonar_front.range_m, [1.5, np.inf])
    np.testing.assert_array_equal(run.sonar_rear.range_m, [1.52])
    assert run.commands is None
    assert run.gains is None


def test_unknown_columns_warn_and_are_ignored(tmp_path):
    path = _write(tmp_path, "t,ticks_left,ticks_right,battery\n0,0,0,12.1\n0.01,1,1,12.0\n")
    with pytest.warns(UnknownColumnWarning, match="battery"):
        run = read_csv_log(path)
    assert run.ticks.shape == (2, 2)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("t,ticks_left\n0,0\n", "missing required column(s) ticks_right"),
        (
            HEADER + "0,0,0,,\n0.01,abc,1,,\n",
            "row 3, column 'ticks_left': 'abc' is not a whole count",
        ),
        (
            HEADER + "0,0,0,,\n0.01,1,1,near,\n",
            "row 3, column 'sonar_front': 'near' is not a number",
        ),
        (
            HEADER + "0,0,0,,\n0.02,1,1,,\n0.01,2,2,,\n",
            "row 4, column 't': time must strictly increase",
        ),
        (HEADER + "0,0,0,,\n0.01,1,1,nan,\n", "row 3, column 'sonar_front': NaN is not allowed"),
        (HEADER + "0,0,0,,\nnan,1,1,,\n", "row 3, column 't': NaN is not allowed"),
        (HEADER + "0,0,0,-1,\n", "row 2, column 'sonar_front': negative range"),
        ("t,ticks_left,ticks_right,cmd_left\n0,0,0,1\n", "cmd_right missing"),
        ("t,ticks_left,ticks_right,c_left,c_right\n0,0,0,1,0\n", "row 2, column 'c_right'"),
        ("t,ticks_left,ticks_right\n", "no data rows"),
    ],
)
def test_invalid_cells_name_file_row_and_column(tmp_path, text, expected):
    path = _write(tmp_path, text)
    with pytest.raises(LogFormatError) as info:
        read_csv_log(path)
    assert str(path) in str(info.value)
    assert expected in str(info.value)


def test_unreadable_file(tmp_path):
    with pytest.raises(LogFormatError, match="cannot read"):
        read_csv_log(tmp_path / "missing.csv")


def test_wraparound_is_unwrapped_with_encoder_bits(tmp_path):
    truth = np.column_stack([np.arange(0, 200_000, 997), 60_000 - np.arange(0, 200_000, 997)])
    raw = np.mod(truth, 1 << 16)
    rows = "".join(f"{i * 0.01},{a},{b}\n" for i, (a, b) in enumerate(raw))
    path = _write(tmp_path, "t,ticks_left,ticks_right\n" + rows)
    run = read_csv_log(path, Robot(encoder_bits=16))
    np.testing.assert_array_equal(run.ticks - run.ticks[0], truth - truth[0])
    wrapped = read_csv_log(path)  # without encoder_bits nothing is unwrapped
    np.testing.assert_array_equal(wrapped.ticks, raw)


def test_unwrap_signed_counter_steps_across_the_sign_boundary():
    truth = np.array([[32760, -5], [32770, -20000], [32900, -32800]])
    raw = (truth + (1 << 15)) % (1 << 16) - (1 << 15)  # a signed 16-bit counter
    assert raw[1, 0] < 0  # it wrapped
    np.testing.assert_array_equal(unwrap_counts(raw, 16) - raw[0], truth - truth[0])


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("t,ticks_left,ticks_right\r\n0,0,0\r\n0.01,1,2\r\n", [[0, 0], [1, 2]]),  # CRLF
        ("\ufefft,ticks_left,ticks_right\n0,0,0\n0.01,1,2\n", [[0, 0], [1, 2]]),  # BOM
        ('"t","ticks_left","ticks_right"\n"0","0","0"\n"1e-2","1","2"\n', [[0, 0], [1, 2]]),
        ("t,ticks_left,ticks_right\n0,0,0\n0.01,20.0,2e1\n\n\n", [[0, 0], [20, 20]]),
        ("t,ticks_left,ticks_right\n0,0,0,\n0.01,1,2,\n", [[0, 0], [1, 2]]),  # trailing commas
    ],
)
def test_valid_variants_parse(tmp_path, text, expected):
    run = read_csv_log(_write(tmp_path, text))
    np.testing.assert_array_equal(run.ticks, expected)
    np.testing.assert_array_equal(run.time_ns, [0, 10_000_000])


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("t,ticks_left,ticks_right\n0,0,0\n\n0.02,1,2\n", "row 3, column 't': empty cell"),
        (
            "t,ticks_left,ticks_right\n0,0,0\n0.01,9223372036854775808,2\n",
            "row 3, column 'ticks_left': '9223372036854775808' is out of range",
        ),
        (
            "t,ticks_left,ticks_right\n0,0,0\n0.01,2.5,2\n",
            "row 3, column 'ticks_left': '2.5' is not a whole count",
        ),
        (
            "t,ticks_left,ticks_right\n0,0,0\n1e12,1,2\n",
            "row 3, column 't': 1000000000000.0 s is out of range",
        ),
        (
            "t,ticks_left,ticks_right\n0,0,0\n1e-10,1,2\n",
            "row 3, column 't': time repeats at nanosecond",
        ),
        ("t,ticks_left,ticks_left\n0,0,0\n", "row 1 (header): column 'ticks_left' appears twice"),
        ("t, t,ticks_left,ticks_right\n0,0,0,0\n", "row 1 (header): column 't' appears twice"),
        (
            "t,ticks_left,ticks_right\n0,0,0\n0.01,1,2,3,4\n",
            "row 3: 5 cells but the header names 3",
        ),
    ],
)
def test_more_invalid_inputs(tmp_path, text, expected):
    path = _write(tmp_path, text)
    with pytest.raises(LogFormatError) as info:
        read_csv_log(path)
    assert expected in str(info.value)
    assert "\n" not in str(info.value)


# --- stray quotes and logs cut mid-row ----------------------------------------------------

ROWS = [f"{i * 0.01!r},{i * 20},{i * 21}" for i in range(6)]


def _csv(rows, end="\n"):
    return "t,ticks_left,ticks_right\n" + "\n".join(rows) + end


@pytest.mark.parametrize("big", [False, True])
def test_a_stray_quote_names_file_and_row(tmp_path, big):
    rows = [f"{i * 0.01!r},{i},{i}" for i in range(20_000 if big else 6)]
    rows[3] = '0.03,"3,3'  # row 5 of the file (the header is row 1)
    path = _write(tmp_path, _csv(rows))
    with pytest.raises(LogFormatError) as info:
        read_csv_log(path)
    message = str(info.value)
    assert message.startswith(f"{path}: row 5: ")
    assert "quote" in message
    assert "\n" not in message


def test_a_quote_in_the_header_that_never_closes(tmp_path):
    path = _write(tmp_path, 't,"ticks_left,ticks_right\n0,0,0\n')
    with pytest.raises(LogFormatError, match=r"row 1 \(header\): a quote"):
        read_csv_log(path)


def test_quoted_cells_that_close_are_fine(tmp_path):
    path = _write(tmp_path, _csv(['"0.0",0,0', '0.01,"20",21']))
    np.testing.assert_array_equal(read_csv_log(path).ticks, [[0, 0], [20, 21]])


@pytest.mark.parametrize("partial", ["0.06,120", "0.06", "0.0"])
def test_a_row_cut_short_at_the_end_is_dropped_with_a_warning(tmp_path, partial):
    path = _write(tmp_path, _csv([*ROWS, partial], end=""))
    with pytest.warns(
        DamagedLogWarning,
        match=r"row 8: the last row is cut short.*dropped that row and kept the 6 complete rows",
    ):
        run = read_csv_log(path)
    np.testing.assert_array_equal(
        run.ticks, np.column_stack([np.arange(6) * 20, np.arange(6) * 21])
    )
    assert run.metadata.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    with pytest.raises(LogFormatError, match=r"row 8: the last row is cut short") as info:
        read_csv_log(path, strict=True)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("last", ["0.06,120,126", "0.06,120,12"])
def test_a_last_row_without_a_line_end_may_be_cut_in_its_last_cell_so_is_dropped(tmp_path, last):
    """``126`` cut to ``12`` still has every cell: only the missing line end tells."""
    path = _write(tmp_path, _csv([*ROWS, last], end=""))
    with pytest.warns(
        DamagedLogWarning,
        match=r"row 8: the last row has no line end, so its last cell may be cut short: the "
        r"log is truncated; dropped that row and kept the 6 complete rows before it",
    ):
        run = read_csv_log(path)
    np.testing.assert_array_equal(
        run.ticks, np.column_stack([np.arange(6) * 20, np.arange(6) * 21])
    )
    with pytest.raises(LogFormatError, match=r"row 8: the last row has no line end") as info:
        read_csv_log(path, strict=True)
    assert str(path) in str(info.value)


def test_a_complete_last_row_with_a_line_end_is_kept(tmp_path, recwarn):
    path = _write(tmp_path, _csv(ROWS))
    assert read_csv_log(path, strict=True).ticks.shape == (6, 2)
    assert not recwarn.list


def test_a_short_row_with_a_line_end_is_still_an_error(tmp_path):
    path = _write(tmp_path, _csv([*ROWS, "0.06,120"]))
    with pytest.raises(LogFormatError, match="row 8, column 'ticks_right'"):
        read_csv_log(path)


def test_a_huge_cell_on_one_line(tmp_path):
    path = _write(tmp_path, _csv([*ROWS[:2], "0.02,1," + "9" * 200_000, *ROWS[3:]]))
    with pytest.raises(LogFormatError, match="row 4: unreadable row") as info:
        read_csv_log(path)
    assert "quote" not in str(info.value)


# --- the typed fast read of a clean log against the full reader ----------------------------


def _outcome(path, **kwargs):
    """(arrays and metadata, warnings) of a read, or the error's text."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            run = read_csv_log(path, **kwargs)
        except LogFormatError as err:
            return str(err)
    fields = ["time_ns", "ticks", "commands", "gains", "truth"]
    arrays = [getattr(run, f) for f in fields]
    arrays += [a for s in (run.sonar_front, run.sonar_rear) for a in (s.time_ns, s.range_m)]
    shown = [None if a is None else (a.dtype.str, a.shape, a.tobytes()) for a in arrays]
    return shown, run.metadata, [(w.category, str(w.message)) for w in caught]


def _full_reader(monkeypatch, path, **kwargs):
    with monkeypatch.context() as patch:
        patch.setattr(csv_fast, "clean_run", lambda *args: None)
        return _outcome(path, **kwargs)


def _taken(path):
    return csv_fast.clean_run(path.read_bytes(), path, None, "") is not None


def _clean_run(n, rng):
    time_ns = np.arange(n, dtype=np.int64) * 10_000_000
    return RunLog(
        time_ns=time_ns,
        ticks=np.cumsum(rng.integers(-5, 25, (n, 2)), axis=0),
        sonar_front=SonarChannel(time_ns[::7], rng.uniform(0.0, 2.0, len(time_ns[::7]))),
        sonar_rear=SonarChannel(
            time_ns[3::5], np.r_[rng.uniform(0.5, 2.0, len(time_ns[3::5]) - 1), np.inf]
        ),
        commands=rng.normal(2000, 10, (n, 2)),
        gains=np.column_stack([np.ones(n), rng.uniform(0.99, 1.01, n)]),
        truth=rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-12, 12, (n, 3)),
    )


def test_clean_logs_take_the_fast_read_and_read_as_the_full_reader(tmp_path, monkeypatch):
    from pathlib import Path

    samples = sorted((Path(__file__).parents[2] / "sample_logs").glob("*.csv"))
    path = tmp_path / "run.csv"
    write_csv_log(path, _clean_run(100, np.random.default_rng(5)))
    robot = Robot(encoder_bits=16)
    for log in [*samples, path]:
        assert _taken(log), log
        assert _outcome(log) == _full_reader(monkeypatch, log)
        assert _outcome(log, robot=robot) == _full_reader(monkeypatch, log, robot=robot)


CASES = [
    HEADER + "0,0,0,,\n0.01,1,2,0.5,\n",
    HEADER + "0,0,0,,\n0.01,1,2,inf,\n",  # no echo
    HEADER + "0,0,0,,\n0.01,1,2,-inf,\n",
    HEADER + "0,0,0,,\n0.01,1,2,-0.5,\n",
    HEADER + "0,0,0,,\n0.01,1,2,nan,\n",
    HEADER + "0,0,0,,\n0.01,1,2, 0.5,\n",
    HEADER + "0,0,0,,\n0.01,1,2,0.5,,\n",  # a trailing comma
    HEADER + "0,0,0,,\n0.01,1,2,0.5,,,\n",
    HEADER + "0,0,0,,\n0.01,1,2,0.5,,7\n",  # an extra cell
    HEADER + "0,0,0,,\n0.01,1,2\n",  # a short row
    HEADER + "0,0,0,,\n,1,2,,\n",
    HEADER + "0,0,0,,\n0.01,,2,,\n",
    HEADER + "0,0,0,,\n0.01,1.0,2e1,,\n",
    HEADER + "0,0,0,,\n0.01,1.5,2,,\n",
    HEADER + "0,0,0,,\n0.01,9007199254740993,2,,\n",
    HEADER + "0,0,0,,\n0.01,9223372036854775808,2,,\n",
    HEADER + "0,0,0,,\n0.01,1e,2,,\n",
    HEADER + "0,0,0,,\n0.01,-,2,,\n",
    HEADER + "0,0,0,,\n0,1,2,,\n",  # time does not increase
    HEADER + "0,0,0,,\n1e-10,1,2,,\n",
    HEADER + "0,0,0,,\n1e12,1,2,,\n",
    HEADER + "0,0,0,,\ninf,1,2,,\n",
    HEADER + "0,0,0,,\n\n0.02,1,2,,\n",  # a blank row
    HEADER + "0,0,0,,\n0.01,1,2,,\n\n\n",  # trailing blank lines
    HEADER + "0,0,0,,\n0.01,1,2,,",  # no last line end
    HEADER + "0,0,0,,\n0.01,1,2",
    HEADER + '0,0,0,,\n0.01,"1",2,,\n',
    HEADER + '0,0,0,,\n0.01,"1,2,,\n',
    HEADER,
    "t,ticks_left\n0,0\n",
    "t,ticks_left,ticks_right,extra\n0,0,0,1\n0.01,1,2,3\n",
    "t,ticks_left,ticks_right,\n0,0,0,\n0.01,1,2,\n",
    "t,ticks_left,ticks_left\n0,0,0\n",
    "t,ticks_left,ticks_right,cmd_left\n0,0,0,1\n",
    "t,ticks_left,ticks_right,c_left,c_right\n0,0,0,1,0\n",
    "t,ticks_left,ticks_right,c_left,c_right\n0,0,0,1,1\n0.01,1,2,1,\n",
    "t,ticks_left,ticks_right,x,y,theta\n0,0,0,1,2,inf\n",
    "\ufefft,ticks_left,ticks_right\n0,0,0\n0.01,1,2\n",
    "t,ticks_left,ticks_right\r\n0,0,0\r\n0.01,1,2\r\n",
    " t ,ticks_left,ticks_right\n0,0,0\n0.01,1,2\n",
]


@pytest.mark.parametrize("text", CASES)
def test_every_log_reads_as_the_full_reader_reads_it(tmp_path, monkeypatch, text):
    path = _write(tmp_path, text)
    for strict in (False, True):
        assert _outcome(path, strict=strict) == _full_reader(monkeypatch, path, strict=strict)


def test_seeded_damage_to_a_clean_log_reads_as_the_full_reader(tmp_path, monkeypatch):
    rng = np.random.default_rng(11)
    clean = tmp_path / "clean.csv"
    write_csv_log(clean, _clean_run(40, rng))
    raw = clean.read_bytes()
    tokens = [b"", b",", b"\n", b" ", b"nan", b"inf", b"-", b"e", b"1e400", b'"', b"0", b"\r"]
    taken = 0
    for case in range(60):
        data = bytearray(raw)
        for _ in range(int(rng.integers(1, 3))):
            pos = int(rng.integers(raw.index(b"\n"), len(data)))
            cut = int(rng.integers(0, 3))
            data[pos : pos + cut] = tokens[int(rng.integers(len(tokens)))]
        path = tmp_path / f"damaged{case}.csv"
        path.write_bytes(bytes(data))
        taken += _taken(path)
        assert _outcome(path) == _full_reader(monkeypatch, path), bytes(data)
    assert 0 < taken < 60
