"""calib.fleet_history and calib.fleet_drift: reading the results store, baselines, analysis.

Stores are built with sqlite3 after the fleet schema (tests/calib/drift_fixture.py).
"""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pytest

from calib.drift import Z95
from calib.fleet_drift import analyse, bound_check, drift_document
from calib.fleet_history import ParamsError, iso_date, robot_ids, robot_series, set_baseline
from calib.fleet_store import NotInStoreError, StoreError, open_store
from tests.calib.drift_fixture import PARAMS, make_store, row


def _steady(robot_id, n=8, level=1.004, seed=0, **kw):
    rng = np.random.default_rng(seed)
    return [row(robot_id, 7 * d, level + 2e-4 * rng.standard_normal(), **kw) for d in range(n)]


def test_rows_in_date_order_undated_last_and_only_converged_dated_ones_used(tmp_path):
    rows = _steady("r1", n=4)
    rows.reverse()  # inserted newest first: the order comes from the dates
    rows.append(row("r1", 1, None, verdict="failed", reason="corrupt"))
    rows.append(row("r1", 2, 1.01, verdict="not_converged", reason="too short"))
    rows.append(row("r1", 3, 1.004, log="/logs/undated.csv", start_ns=None))
    db = make_store(tmp_path / "calib.db", rows)
    with open_store(db, "read") as conn:
        series = robot_series(conn, "r1")
    dates = [r.start_ns for r in series.rows]
    assert dates[-1] is None
    assert dates[:-1] == sorted(dates[:-1])
    assert [r.verdict for r in series.rows[:3]] == ["converged", "failed", "not_converged"]
    assert len(series.usable) == 4
    assert all(r.verdict == "converged" and r.start_ns is not None for r in series.usable)
    assert series.rows[1].ratio != series.rows[1].ratio  # NULL ratio is NaN


def test_sigma_comes_from_the_interval(tmp_path):
    db = make_store(tmp_path / "calib.db", [row("r1", 0, 1.004, sigma=3e-4)])
    with open_store(db, "read") as conn:
        (only,) = robot_series(conn, "r1").rows
    assert only.sigma == pytest.approx(3e-4)
    assert only.date == "2026-03-02T08:00:00Z"
    assert iso_date(None) is None


def test_method_auto_first_else_the_latest_written(tmp_path):
    rows = [
        *_steady("r1", method="lsq", finished_ns=5),
        *_steady("r1", method="auto", finished_ns=1),
        *_steady("r2", method="mrac", finished_ns=1),
        *_steady("r2", method="lsq", finished_ns=9),
    ]
    db = make_store(tmp_path / "calib.db", rows)
    with open_store(db, "read") as conn:
        assert robot_series(conn, "r1").method == "auto"
        assert robot_series(conn, "r2").method == "lsq"
        assert robot_series(conn, "r2", method="mrac").method == "mrac"
        assert robot_series(conn, "r2").methods == ("lsq", "mrac")
        with pytest.raises(NotInStoreError, match=r"no calibrations of method 'auto'.*lsq, mrac"):
            robot_series(conn, "r2", method="auto")
        with pytest.raises(NotInStoreError, match="no calibrations of robot 'r3'"):
            robot_series(conn, "r3")
        assert robot_ids(conn) == ("r1", "r2")


def test_parameters_latest_by_default_or_as_asked(tmp_path):
    other = json.dumps({"gamma": 0.5, "law": "pi"}, sort_keys=True)
    rows = [*_steady("r1", n=3, finished_ns=1), *_steady("r1", n=5, params=other, finished_ns=2)]
    db = make_store(tmp_path / "calib.db", rows)
    with open_store(db, "read") as conn:
        latest = robot_series(conn, "r1")
        assert (latest.params, len(latest.rows)) == (other, 5)
        # the parameters are compared as JSON, not as text
        asked = robot_series(conn, "r1", params='{"law":null,"gamma":null}')
        assert (asked.params, len(asked.rows)) == (PARAMS, 3)
        with pytest.raises(ParamsError, match="not JSON"):
            robot_series(conn, "r1", params="{law")
        with pytest.raises(NotInStoreError, match="no auto calibrations with"):
            robot_series(conn, "r1", params='{"law": "i"}')


def test_a_log_calibrated_with_two_robot_files_counts_once(tmp_path):
    old = row("r1", 0, 1.001, robot_sha256="a" * 64, finished_ns=1)
    new = row("r1", 0, 1.002, robot_sha256="b" * 64, finished_ns=2)
    db = make_store(tmp_path / "calib.db", [new, old])
    with open_store(db, "read") as conn:
        (only,) = robot_series(conn, "r1").rows
    assert only.ratio == 1.002


def test_a_missing_or_foreign_store_is_refused(tmp_path):
    with (
        pytest.raises(StoreError, match="no results store"),
        open_store(tmp_path / "x.db", "read"),
    ):
        pass
    assert not (tmp_path / "x.db").exists()  # reading never creates a store
    garbage = tmp_path / "garbage.db"
    garbage.write_bytes(b"not a database at all" * 100)
    with pytest.raises(StoreError, match="not a results store"), open_store(garbage, "read"):
        pass
    future = make_store(tmp_path / "v2.db", [], version=2)
    with pytest.raises(StoreError, match="user_version 2"), open_store(future, "read"):
        pass
    empty = tmp_path / "empty.db"
    with sqlite3.connect(empty) as conn:
        conn.execute("PRAGMA user_version = 1")
        conn.execute("CREATE TABLE other (x)")
    conn.close()
    with pytest.raises(StoreError, match="tables: other"), open_store(empty, "read"):
        pass


def test_reading_leaves_the_store_as_it_was(tmp_path):
    db = make_store(tmp_path / "calib.db", _steady("r1"))
    before = db.read_bytes()
    with open_store(db, "read") as conn:
        robot_series(conn, "r1")
        with pytest.raises(sqlite3.OperationalError, match="readonly"):
            conn.execute("DELETE FROM results")
    assert db.read_bytes() == before


def test_set_baseline_latest_or_by_sha_prefix(tmp_path):
    rows = [*_steady("r1", n=4), row("r1", 40, None, verdict="failed", reason="corrupt")]
    db = make_store(tmp_path / "calib.db", rows)
    with open_store(db, "write") as conn:
        series = robot_series(conn, "r1")
        latest = set_baseline(conn, series, None, now_ns=123)
        assert latest == series.usable[-1]  # the failed row is later but not usable
        second = series.usable[1]
        assert set_baseline(conn, series, second.log_sha256[:10].upper(), now_ns=456) == second
        with pytest.raises(NotInStoreError, match="at least 8"):
            set_baseline(conn, series, second.log_sha256[:4], now_ns=1)
        with pytest.raises(NotInStoreError, match="no auto calibrations of a log"):
            set_baseline(conn, series, "0" * 64, now_ns=1)
        failed = series.rows[-1]
        with pytest.raises(NotInStoreError, match="is failed: a baseline must be a converged"):
            set_baseline(conn, series, failed.log_sha256, now_ns=1)
    with sqlite3.connect(db) as check:
        stored = check.execute("SELECT robot_id, log_sha256, set_ns FROM baselines").fetchall()
    check.close()
    assert stored == [("r1", second.log_sha256, 456)]
    with open_store(db, "read") as conn:
        assert robot_series(conn, "r1").baseline_sha256 == second.log_sha256


def test_set_baseline_creates_the_baselines_table_when_missing(tmp_path):
    db = make_store(tmp_path / "calib.db", _steady("r1"))
    with sqlite3.connect(db) as conn:
        conn.execute("DROP TABLE baselines")
    conn.close()
    with open_store(db, "write") as conn:
        series = robot_series(conn, "r1")
        assert series.baseline_sha256 is None
        set_baseline(conn, series, None, now_ns=1)
        assert robot_series(conn, "r1").baseline_sha256 == series.usable[-1].log_sha256


# --- analyse: the series from the baseline on --------------------------------------------


def test_the_bound_is_the_difference_beyond_its_interval():
    # 2.5e-3 apart, sigmas 1e-4 each: 2.5e-3 - 1.96 * 1.414e-4 = 2.2228e-3 > 2e-3.
    check = bound_check(1.0, 1e-4, 1.0025, 1e-4, 0.002)
    assert check.difference == pytest.approx(2.5e-3)
    assert check.difference_sigma == pytest.approx(math.sqrt(2) * 1e-4)
    assert check.excess == pytest.approx(2.5e-3 - Z95 * math.sqrt(2) * 1e-4)
    assert check.beyond
    assert bound_check(1.0025, 1e-4, 1.0, 1e-4, 0.002).beyond  # either direction
    # 2.2e-3 apart: 2.2e-3 - 2.77e-4 = 1.92e-3, within the bound despite |d| > bound.
    assert not bound_check(1.0, 1e-4, 1.0022, 1e-4, 0.002).beyond


def _analysed(tmp_path, rows, robot_id="r1", bound=0.002, baseline=None):
    db = make_store(tmp_path / "calib.db", rows)
    if baseline is not None:
        with open_store(db, "write") as conn:
            set_baseline(conn, robot_series(conn, robot_id), baseline, now_ns=1)
    with open_store(db, "read") as conn:
        return analyse(robot_series(conn, robot_id), bound)


def test_the_first_converged_row_is_the_baseline_and_the_last_the_latest(tmp_path):
    rows = [row("r1", -1, None, verdict="failed", reason="x"), *_steady("r1", n=6)]
    rows.append(row("r1", 60, 1.009, verdict="not_converged", reason="too short"))
    d = _analysed(tmp_path, rows)
    assert d.baseline_source == "first"
    assert d.baseline == d.series.usable[0]
    assert d.latest == d.series.usable[-1]
    assert d.bound is not None
    expected = d.latest.ratio - d.baseline.ratio
    assert d.bound.difference == pytest.approx(expected)
    assert d.bound.excess == pytest.approx(abs(expected) - Z95 * np.sqrt(2) * 2e-4)
    assert not d.beyond


def test_a_wheel_change_then_a_baseline_set_after_it(tmp_path):
    rows = [*_steady("r1", n=5), *[row("r1", 35 + 7 * d, 1.0095) for d in range(4)]]
    before = _analysed(tmp_path, rows)
    assert before.beyond  # 5.5e-3 from the first calibration
    assert before.change.kind == "shift"
    assert before.change_row == before.series.usable[5]
    (tmp_path / "calib.db").unlink()
    after = _analysed(tmp_path, rows, baseline=rows[5]["log_sha256"][:12])
    assert after.baseline_source == "set"
    assert after.baseline == after.series.usable[5]
    assert after.analysed == after.series.usable[5:]
    assert not after.beyond
    assert after.change.kind == "none"


def test_a_baseline_outside_the_series_is_noted_and_the_first_used(tmp_path):
    # the baseline names a log the robot's auto series does not hold (only an lsq row)
    lsq = row("r1", 3, 1.004, method="lsq", log="/logs/lsq-only.csv")
    db = make_store(tmp_path / "calib.db", [*_steady("r1", n=4), lsq])
    with sqlite3.connect(db) as conn:
        conn.execute("INSERT INTO baselines VALUES ('r1', ?, 1)", (lsq["log_sha256"],))
    conn.close()
    with open_store(db, "read") as conn:
        d = analyse(robot_series(conn, "r1"), 0.002)
    assert d.baseline_source == "first"
    assert "not among its converged auto calibrations" in d.notes[0]


def test_an_outlier_is_neither_baseline_nor_latest(tmp_path):
    rows = _steady("r1", n=10)
    for r in (rows[0], rows[-1]):
        for key in ("ratio", "ratio_low", "ratio_high"):
            r[key] += 8e-3  # 40 sigma off
    d = _analysed(tmp_path, rows)
    assert {r.log_path for r in d.outliers} == {rows[0]["log_path"], rows[-1]["log_path"]}
    assert d.baseline == d.series.usable[1]
    assert d.latest == d.series.usable[-2]
    assert not d.beyond
    doc = drift_document(d)
    assert [o["log_sha256"] for o in doc["change"]["outliers"]] == [
        rows[0]["log_sha256"],
        rows[-1]["log_sha256"],
    ]


def test_a_robot_without_a_converged_row(tmp_path):
    d = _analysed(tmp_path, [row("r1", 0, None, verdict="failed", reason="corrupt")])
    assert (d.baseline, d.latest, d.bound, d.baseline_source) == (None, None, None, "none")
    assert d.change.kind == "none"
    doc = drift_document(d)
    assert doc["beyond_bound"] is False
    assert doc["excess"] is None


def test_a_batch_writing_meanwhile_is_read_as_committed(tmp_path):
    # The writer holds an open transaction with a new row (WAL journal): readers see the
    # committed rows only, and are not blocked.
    db = make_store(tmp_path / "calib.db", _steady("r1", n=4))
    writer = sqlite3.connect(db, isolation_level=None)
    try:
        writer.execute("BEGIN IMMEDIATE")
        new = row("r1", 100, 1.01)
        writer.execute(
            f"INSERT INTO results ({', '.join(new)}) VALUES ({', '.join('?' for _ in new)})",
            tuple(new.values()),
        )
        with open_store(db, "read") as conn:
            assert len(robot_series(conn, "r1").rows) == 4
        writer.execute("COMMIT")
        with open_store(db, "read") as conn:
            assert len(robot_series(conn, "r1").rows) == 5
    finally:
        writer.close()
