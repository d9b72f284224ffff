"""``calib batch`` on small sets: dates, discovery, fleet files, the store, failures, CLI."""

from __future__ import annotations

import hashlib
import json
import math
import os
import sqlite3
from contextlib import closing
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from calib.fleet_dates import EPOCH_FLOOR_NS, date_from_name, log_date, parse_start
from calib.fleet_logs import (
    FleetFileError,
    assign_robots,
    discover_logs,
    is_bag_folder,
    load_fleet,
)
from calib.fleet_run import BatchOptions, run_batch
from calib.fleet_store import (
    COLUMNS,
    StoreError,
    export_parquet,
    insert_row,
    open_store,
    params_json,
    read_rows,
)
from calib.fleet_tasks import calibrate_log, task_payload
from tests.calib.fleet_fixture import store_rows

runner = CliRunner()

START = "2026-03-01T08:30:00Z"
START_NS = int(datetime(2026, 3, 1, 8, 30, tzinfo=UTC).timestamp()) * 10**9


def _rows(db: Path) -> list[dict]:
    return store_rows(db)


def _simulate(path: Path, *args: str) -> Path:
    result = runner.invoke(app, ["simulate", "wall", "--no-adapt", "-q", "-o", str(path), *args])
    assert result.exit_code == 0, result.output
    return path


# --- dates -----------------------------------------------------------------------------


def test_parse_start_is_utc_and_exact():
    assert parse_start(START) == START_NS
    assert parse_start("2026-03-01T08:30:00") == START_NS  # no zone: UTC
    assert parse_start("2026-03-01T10:30:00+02:00") == START_NS
    assert parse_start("2026-03-01T08:30:00.000001Z") == START_NS + 1000
    assert parse_start("1970-01-01") == 0


@pytest.mark.parametrize("text", ["yesterday", "2026-13-01", "1969-12-31T23:59:59Z"])
def test_simulate_refuses_a_bad_start_as_a_usage_error(tmp_path, text):
    result = runner.invoke(
        app,
        ["simulate", "wall", "--distance", "1", "--start", text, "-o", str(tmp_path / "x.csv")],
    )
    assert result.exit_code == ExitCode.USAGE
    assert "--start" in result.output
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("name", "moment"),
    [
        ("wall_2026-03-01.csv", datetime(2026, 3, 1, tzinfo=UTC)),
        ("run-2026-03-01T08:30.mcap", datetime(2026, 3, 1, 8, 30, tzinfo=UTC)),
        ("run 2026-03-01 08:30:15.bag", datetime(2026, 3, 1, 8, 30, 15, tzinfo=UTC)),
        ("rosbag2_2026_03_01-08_30_15", datetime(2026, 3, 1, 8, 30, 15, tzinfo=UTC)),
        ("log_20260301.csv", datetime(2026, 3, 1, tzinfo=UTC)),
        ("log_20260301_083015.csv", datetime(2026, 3, 1, 8, 30, 15, tzinfo=UTC)),
        ("2026.03.01-robot7.csv", datetime(2026, 3, 1, tzinfo=UTC)),
    ],
)
def test_dates_in_file_names(name, moment):
    assert date_from_name(name) == int(moment.timestamp()) * 10**9


@pytest.mark.parametrize(
    "name", ["wall.csv", "wall_00.csv", "run_2026-13-01.csv", "id_123456789.csv", "2026-0301.csv"]
)
def test_names_without_a_date(name):
    assert date_from_name(name) is None


@pytest.mark.parametrize(
    ("fmt", "name"),
    [
        ("csv", "w.csv"),
        ("mcap", "w.mcap"),
        ("ros1", "w.bag"),
        ("ros2-sqlite", "w_sqlite"),
        ("ros2-mcap", "w_mcap"),
    ],
)
def test_simulate_start_dates_every_format_by_its_first_stamp(tmp_path, fmt, name):
    log = _simulate(tmp_path / name, "--distance", "1", "--format", fmt, "--start", START)
    assert log.name == name  # the file name is unchanged
    assert log_date(log) == (START_NS, "stamp")


def test_an_undated_log_falls_back_to_its_name_then_its_file_time(tmp_path):
    plain = _simulate(tmp_path / "wall.bag", "--distance", "1", "--format", "ros1")
    named = tmp_path / "wall_2026-04-02T10:00.bag"
    named.write_bytes(plain.read_bytes())
    # the simulation's clock starts at 0: before 2000, so not a date
    assert log_date(named) == (
        int(datetime(2026, 4, 2, 10, tzinfo=UTC).timestamp()) * 10**9,
        "file_name",
    )
    os.utime(plain, ns=(EPOCH_FLOOR_NS + 5, EPOCH_FLOOR_NS + 7))
    assert log_date(plain) == (EPOCH_FLOOR_NS + 7, "file_time")


def test_a_corrupt_log_is_dated_by_its_file_time(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"\x00\x01garbage")
    assert log_date(bad) == (bad.stat().st_mtime_ns, "file_time")


# --- discovery and fleet files ---------------------------------------------------------


def test_from_dir_takes_each_bag_folder_as_one_log(tmp_path):
    _simulate(tmp_path / "r1" / "a.csv", "--distance", "1")
    _simulate(tmp_path / "r1" / "b_sqlite", "--distance", "1", "--format", "ros2-sqlite")
    _simulate(tmp_path / "r2" / "c.mcap", "--distance", "1", "--format", "mcap")
    _simulate(tmp_path / "r2" / "d.mcap", "--distance", "1", "--format", "mcap")
    split = tmp_path / "r3" / "split"
    split.mkdir(parents=True)
    for k in range(3):  # rosbag2's split storage without metadata.yaml: one bag
        (split / f"split_{k}.mcap").write_bytes(b"\x89MCAP0\r\n")
    (tmp_path / "r1" / "notes.txt").write_text("not a log")
    (tmp_path / "calib.db").write_bytes(b"")
    logs = discover_logs(tmp_path)
    rel = [p.relative_to(tmp_path.resolve()).as_posix() for p in logs]
    assert rel == ["r1/a.csv", "r1/b_sqlite", "r2/c.mcap", "r2/d.mcap", "r3/split"]
    assert is_bag_folder(tmp_path / "r1" / "b_sqlite")
    assert not is_bag_folder(tmp_path / "r2")  # two separate MCAP logs
    only = discover_logs(tmp_path, "r2/*.mcap")
    assert [p.name for p in only] == ["c.mcap", "d.mcap"]
    entries = assign_robots(logs)
    assert [e.robot_id for e in entries] == ["r1", "r1", "r2", "r2", "r3"]
    assert entries[0].robot_file == (tmp_path / "r1" / "a.robot.yaml").resolve()
    assert entries[4].robot_file is None  # nothing beside it: the built-in geometry


def test_fleet_file_gives_robot_ids_and_robot_files(tmp_path):
    a = _simulate(tmp_path / "logs" / "x" / "a.csv", "--distance", "1")
    b = _simulate(tmp_path / "logs" / "y" / "b.csv", "--distance", "1")
    (tmp_path / "shared.robot.yaml").write_text(a.with_name("a.robot.yaml").read_text())
    fleet_file = tmp_path / "fleet.yaml"
    fleet_file.write_text(
        "robots:\n"
        "  R7:\n    robot: shared.robot.yaml\n    logs: logs/x/*.csv\n"
        "  R8:\n    logs: logs/y/*\n"
    )
    fleet = load_fleet(fleet_file)
    entries = assign_robots([], fleet)
    assert [(e.path, e.robot_id) for e in entries] == [(a.resolve(), "R7"), (b.resolve(), "R8")]
    assert entries[0].robot_file == (tmp_path / "shared.robot.yaml").resolve()
    assert entries[1].robot_file == b.with_name("b.robot.yaml").resolve()  # discovered
    other = _simulate(tmp_path / "loose" / "c.csv", "--distance", "1")
    mixed = assign_robots([other, a], fleet)
    assert [e.robot_id for e in mixed] == ["loose", "R7"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("robots: [1, 2]\n", "one key 'robots'"),
        ("robots:\n  R1: {logs: '*.csv', robt: x.yaml}\n", "unknown key(s) robt"),
        ("robots:\n  R1: {robot: missing.yaml, logs: '*.csv'}\n", "no such file"),
        ("robots:\n  R1: {logs: '/abs/*.csv'}\n", "relative"),
        ("robots:\n  R1: {logs: 'a/*'}\n  R2: {logs: 'a/*.csv'}\n", "of robot 'R1' and of 'R2'"),
        ("robots: {R1: {logs: [\n", "cannot read"),
    ],
)
def test_bad_fleet_files_are_refused(tmp_path, text, message):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.csv").write_text("t,ticks_left,ticks_right\n")
    path = tmp_path / "fleet.yaml"
    path.write_text(text)
    with pytest.raises(FleetFileError, match=message.replace("(", r"\(").replace(")", r"\)")):
        assign_robots([], load_fleet(path))


# --- the store -------------------------------------------------------------------------


def test_store_schema_is_the_shared_one(tmp_path):
    db = tmp_path / "calib.db"
    with open_store(db):
        pass
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA user_version").fetchone()[0] == 1
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    info = conn.execute("PRAGMA table_info(results)").fetchall()
    assert tuple(r[1] for r in info) == COLUMNS
    assert [r[1] for r in sorted(info, key=lambda r: r[5]) if r[5]] == [
        "log_sha256",
        "robot_sha256",
        "method",
        "params",
    ]
    not_null = {r[1] for r in info if r[3]}
    nullable = {
        "start_ns",
        "c_left",
        "c_right",
        "ratio",
        "ratio_low",
        "ratio_high",
        "sigma_over_crlb",
    }
    assert not_null == set(COLUMNS) - nullable
    baselines = [r[1] for r in conn.execute("PRAGMA table_info(baselines)")]
    assert baselines == ["robot_id", "log_sha256", "set_ns"]
    assert conn.execute("PRAGMA index_info(results_robot)").fetchall()[0][2] == "robot_id"
    conn.close()


def test_store_refuses_a_newer_schema_and_a_non_store(tmp_path):
    newer = tmp_path / "newer.db"
    with closing(sqlite3.connect(newer)) as conn:
        conn.execute("PRAGMA user_version = 2")
    with pytest.raises(StoreError, match="newer"), open_store(newer):
        pass
    text = tmp_path / "text.db"
    text.write_text("hello, this is not a database at all\n" * 100)
    with pytest.raises(StoreError, match="not a results store"), open_store(text):
        pass


def _row(**over):
    row = dict.fromkeys(COLUMNS, "x")
    row.update(start_ns=1, c_left=1.0, c_right=1.0, ratio=1.0, ratio_low=0.9, ratio_high=1.1)
    row.update(sigma_over_crlb=None, duration_s=0.5, finished_ns=2)
    row.update(over)
    return row


def test_a_partial_row_writes_nothing(tmp_path):
    with open_store(tmp_path / "calib.db") as conn:
        _partial_rows(conn)


def _partial_rows(conn):
    incomplete = _row()
    del incomplete["reason"]
    with pytest.raises(StoreError, match="without reason"):
        insert_row(conn, incomplete)
    with pytest.raises(StoreError, match="NOT NULL"):
        insert_row(conn, _row(verdict=None))
    assert read_rows(conn) == []
    insert_row(conn, _row())
    insert_row(conn, _row(ratio=2.0))  # same key: replaced, not added
    assert [r["ratio"] for r in read_rows(conn)] == [2.0]


def test_params_are_canonical():
    assert params_json(None, None) == '{"gamma":null,"law":null}'
    assert params_json("pi", 0.5) == '{"gamma":0.5,"law":"pi"}'


def test_export_gives_the_table_back_to_pandas(tmp_path):
    out = tmp_path / "results.parquet"
    with open_store(tmp_path / "calib.db") as conn:
        insert_row(conn, _row(log_sha256="a", start_ns=None, c_left=None))
        insert_row(conn, _row(log_sha256="b", start_ns=1_772_353_800_000_000_123))
        assert export_parquet(conn, out) == 2
    frame = pd.read_parquet(out)
    assert list(frame.columns) == list(COLUMNS)
    assert frame["log_sha256"].tolist() == ["a", "b"]
    assert frame["start_ns"].isna().tolist() == [True, False]
    # int64 in the file: exact with pandas' nullable integers (plain pandas makes NaN floats)
    exact = pd.read_parquet(out, dtype_backend="numpy_nullable")
    assert int(exact["start_ns"].iloc[1]) == 1_772_353_800_000_000_123
    assert frame["c_left"].isna().tolist() == [True, False]


# --- the task and a small batch --------------------------------------------------------


@pytest.fixture(scope="module")
def small_set(tmp_path_factory) -> Path:
    """Two good 4 m runs, a short run, garbage bytes, a NaN cell, an implausible robot."""
    folder = tmp_path_factory.mktemp("small")
    good = [
        _simulate(
            folder / "r1" / f"w{k}.csv",
            "--distance",
            "4",
            "--seed",
            str(k),
            "--start",
            f"2026-03-0{k + 1}",
        )
        for k in range(2)
    ]
    _simulate(folder / "r2" / "short.csv", "--distance", "1.5", "--start", START)
    (folder / "r2" / "garbage.csv").write_bytes(b"\x00\x01\x02 not a log")
    lines = good[0].read_text().splitlines()
    cells = lines[5].split(",")
    cells[3] = "nan"
    (folder / "r2" / "nan.csv").write_text(
        "\n".join([*lines[:5], ",".join(cells), *lines[6:]]) + "\n"
    )
    implausible = folder / "r3" / "w.csv"
    implausible.parent.mkdir()
    implausible.write_bytes(good[0].read_bytes())
    robot = good[0].with_name("w0.robot.yaml").read_text()
    implausible.with_name("w.robot.yaml").write_text(
        robot.replace("encoder_counts_per_rev: 2000", "encoder_counts_per_rev: 100")
    )
    return folder


EXPECTED = {
    "r1/w0.csv": ("converged", ""),
    "r1/w1.csv": ("converged", ""),
    "r2/short.csv": ("not_converged", "too short"),
    "r2/garbage.csv": ("failed", "not a log: binary data"),
    "r2/nan.csv": ("failed", "NaN is not allowed"),
    "r3/w.csv": ("refused", "more than 5 m/s"),
}


def test_failures_are_recorded_with_their_reason_and_the_rest_finishes(small_set, tmp_path):
    db = tmp_path / "calib.db"
    summary = run_batch(assign_robots(discover_logs(small_set)), db, BatchOptions(workers=2))
    assert summary.computed == 6
    assert dict(summary.verdicts) == {
        "converged": 2,
        "not_converged": 1,
        "failed": 2,
        "refused": 1,
    }
    rows = {Path(r["log_path"]).relative_to(small_set.resolve()).as_posix(): r for r in _rows(db)}
    assert set(rows) == set(EXPECTED)
    for name, (verdict, reason) in EXPECTED.items():
        row = rows[name]
        assert row["verdict"] == verdict, (name, row)
        assert reason in row["reason"], (name, row["reason"])
        assert "\n" not in row["reason"]
        assert row["robot_id"] == name.split("/")[0]
        assert row["tool_version"]
        assert row["duration_s"] > 0
    assert rows["r2/garbage.csv"]["c_left"] is None
    assert rows["r2/garbage.csv"]["ratio"] is None
    assert (
        rows["r1/w0.csv"]["start_ns"] == int(datetime(2026, 3, 1, tzinfo=UTC).timestamp()) * 10**9
    )
    assert rows["r2/garbage.csv"]["date_source"] == "file_time"
    for name in ("r1/w0.csv", "r1/w1.csv"):
        row = rows[name]
        assert row["ratio_low"] < row["ratio"] < row["ratio_high"]
        # calib simulate's default truth 1.004, within two half-widths (about 4 sigma)
        assert abs(row["ratio"] - 1.004) < row["ratio_high"] - row["ratio_low"]
        path = small_set / name
        assert row["log_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
        robot = path.with_name(f"{path.stem}.robot.yaml")
        assert row["robot_sha256"] == hashlib.sha256(robot.read_bytes()).hexdigest()
        assert row["method"] == "auto"
        assert row["params"] == '{"gamma":null,"law":null}'
    again = run_batch(assign_robots(discover_logs(small_set)), db, BatchOptions(workers=1))
    assert (again.computed, again.skipped) == (0, 6)  # idempotent, failed rows included
    retry = run_batch(
        assign_robots(discover_logs(small_set, "r2/*a*.csv")),
        db,
        BatchOptions(workers=1, retry_failed=True),
    )
    assert (retry.computed, dict(retry.verdicts)) == (2, {"failed": 2})


def test_an_unexpected_error_is_a_failed_row_with_its_type(small_set, monkeypatch):
    import calib.fleet_tasks as tasks

    def boom(job):
        raise ZeroDivisionError("division by zero in the estimator")

    monkeypatch.setattr(tasks, "run_estimate", boom)
    (entry,) = assign_robots([small_set / "r1" / "w0.csv"])
    result = calibrate_log(task_payload(entry))
    assert result["verdict"] == "failed"
    assert (
        result["reason"] == "internal error: ZeroDivisionError: division by zero in the estimator"
    )
    assert result["start_ns"] == int(datetime(2026, 3, 1, tzinfo=UTC).timestamp()) * 10**9


def test_a_different_method_or_law_is_another_key(small_set, tmp_path):
    db = tmp_path / "calib.db"
    logs = assign_robots([small_set / "r1" / "w0.csv"])
    first = run_batch(logs, db, BatchOptions(workers=1))
    pi = run_batch(logs, db, BatchOptions(workers=1, law="pi"))
    lsq = run_batch(logs, db, BatchOptions(workers=1, method="lsq"))
    assert (first.computed, pi.computed, lsq.computed) == (1, 1, 1)
    rows = _rows(db)
    assert sorted((r["method"], r["params"]) for r in rows) == [
        ("auto", '{"gamma":null,"law":"pi"}'),
        ("auto", '{"gamma":null,"law":null}'),
        ("lsq", '{"gamma":null,"law":null}'),
    ]


# --- the command line ------------------------------------------------------------------


def test_cli_batch_text_json_and_export(small_set, tmp_path):
    db, out = tmp_path / "s.db", tmp_path / "r.parquet"
    args = [
        "batch",
        "--from-dir",
        str(small_set),
        "--pattern",
        "r1/*.csv",
        "--db",
        str(db),
        "--workers",
        "1",
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "2 logs: 2 calibrated (2 converged), 0 skipped" in result.stdout
    assert "[" not in result.stderr  # no progress bar when stderr is not a terminal
    result = runner.invoke(app, [*args, "--json", "--export", str(out)])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert (doc["logs"], doc["computed"], doc["skipped"], doc["exported"]) == (2, 0, 2, 2)
    assert len(pd.read_parquet(out)) == 2
    only = runner.invoke(app, ["batch", "--db", str(db), "--export", str(tmp_path / "o.parquet")])
    assert only.exit_code == 0, only.output
    assert "exported 2 rows" in only.stdout


def test_cli_batch_stores_beside_the_logs_by_default(small_set, tmp_path):
    log = tmp_path / "robotA" / "w.csv"
    log.parent.mkdir()
    log.write_bytes((small_set / "r1" / "w0.csv").read_bytes())
    result = runner.invoke(app, ["batch", str(log), "--workers", "1", "--method", "mrac"])
    assert result.exit_code == 0, result.output
    (row,) = _rows(log.parent / "calib.db")
    assert (row["robot_id"], row["robot_sha256"], row["method"]) == ("robotA", "", "mrac")


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["batch"], ExitCode.USAGE, "give LOGS"),
        (["batch", "--pattern", "*.csv", "x.csv"], ExitCode.USAGE, "needs --from-dir"),
        (["batch", "--dask", "nowhere", "x.csv"], ExitCode.USAGE, "scheduler address"),
        (
            ["batch", "--method", "lsq", "--gamma", "1", "x.csv"],
            ExitCode.USAGE,
            "not with --method lsq",
        ),
        (["batch", "--gamma", "-1", "x.csv"], ExitCode.USAGE, "must be > 0"),
        (["batch", "--workers", "0", "x.csv"], ExitCode.USAGE, "--workers"),
        (["batch", "--method", "all", "x.csv"], ExitCode.USAGE, "--method"),
    ],
)
def test_cli_batch_usage_errors(args, code, message):
    result = runner.invoke(app, args)
    assert result.exit_code == code, result.output
    assert message in result.output
    assert "Traceback" not in result.output


def test_cli_batch_store_and_fleet_file_errors_exit_3(small_set, tmp_path):
    bad_db = tmp_path / "bad.db"
    bad_db.write_text("not a database\n" * 200)
    log = str(small_set / "r1" / "w0.csv")
    result = runner.invoke(app, ["batch", log, "--db", str(bad_db)])
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    assert "not a results store" in result.output
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text("robots: 3\n")
    result = runner.invoke(app, ["batch", "--robots", str(fleet), "--db", str(tmp_path / "x.db")])
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    assert "one key 'robots'" in result.output
    assert not (tmp_path / "x.db").exists()


@pytest.mark.slow
def test_a_running_dask_scheduler_gives_the_pool_rows(small_set, tmp_path):
    from dask.distributed import LocalCluster

    logs = assign_robots(discover_logs(small_set, "r[12]/*.csv"))
    pool = run_batch(logs, tmp_path / "pool.db", BatchOptions(workers=1))
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        remote = run_batch(logs, tmp_path / "dask.db", BatchOptions(dask=address))
    assert (remote.executor, remote.computed) == (address, pool.computed)
    assert dict(remote.verdicts) == dict(pool.verdicts)

    pooled, remote_rows = _rows(tmp_path / "pool.db"), _rows(tmp_path / "dask.db")
    assert len(pooled) == len(remote_rows) == 5
    for a, b in zip(pooled, remote_rows, strict=True):
        for column in COLUMNS:
            if column in ("duration_s", "finished_ns"):
                continue
            if isinstance(a[column], float):
                assert math.isclose(a[column], b[column], rel_tol=0.0, abs_tol=1e-12), column
            else:
                assert a[column] == b[column], column


def test_batch_laws_are_the_estimators():
    from calib.cli.batch import BatchLaw, BatchMethod
    from calib.fleet_tasks import BATCH_METHODS
    from replay.mrac import AdaptationLaw

    assert [law.value for law in BatchLaw] == [law.value for law in AdaptationLaw]
    assert tuple(m.value for m in BatchMethod) == BATCH_METHODS


def test_a_fleet_glob_into_a_bag_folder_names_the_bag_once(tmp_path):
    bag = _simulate(tmp_path / "z" / "bag1", "--distance", "1", "--format", "ros2-sqlite")
    assert {p.name for p in bag.iterdir()} == {"metadata.yaml", "bag1.db3"}
    (tmp_path / "fleet.yaml").write_text("robots:\n  R9:\n    logs: z/**/*\n")
    (entry,) = assign_robots([], load_fleet(tmp_path / "fleet.yaml"))
    assert (entry.path, entry.robot_id) == (bag.resolve(), "R9")
    assert entry.robot_file == (tmp_path / "z" / "bag1.robot.yaml").resolve()
