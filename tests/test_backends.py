"""Campaign backends: local worker processes and Ray give the same rows, resume, crashes.

The runs here are a cheap fake metrics function of the configuration (no simulator). The
Ray tests share one local Ray instance of 2 CPUs; its workers import this module by name,
so it goes on their ``PYTHONPATH``.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from jis_gym.evaluation.backends import (
    BACKENDS,
    RAY_MAX_RETRIES,
    RAY_MISSING,
    add_backend_arguments,
    backend_settings,
    check_backend,
    execute_pending,
)
from jis_gym.evaluation.campaign import load_results, push_campaign_configs, run_campaign
from jis_gym.evaluation.scenario import ScenarioConfig

CALLS_FILE = "calls.txt"
TESTS_DIR = str(Path(__file__).resolve().parent)


# ----------------------------------------------------------------------------- fake runs
def fake_metrics(config: ScenarioConfig) -> dict:
    """Deterministic metrics of the push; 90 N raises (an error row)."""
    force, angle = config.push.magnitude_n, config.push.angle_deg
    if force == 90.0:
        raise RuntimeError("solver exploded")
    success = force < 50.0 + angle / 10.0
    return {"scenario": config.label, "success": success,
            "fell_at_s": None if success else 3.0 + angle / 1000.0,
            "score": force * 1.5 - angle}  # fmt: skip


def _note_call(config: ScenarioConfig, calls_dir: str) -> None:
    fd = os.open(os.path.join(calls_dir, CALLS_FILE), os.O_WRONLY | os.O_APPEND | os.O_CREAT)
    try:
        os.write(fd, (config.key() + "\n").encode())
    finally:
        os.close(fd)


def counting_run(config: ScenarioConfig, *, calls_dir: str) -> dict:
    """:func:`fake_metrics`, noting each call (one line per call, from any process)."""
    _note_call(config, calls_dir)
    return fake_metrics(config)


def crashing_run(config: ScenarioConfig, *, calls_dir: str) -> dict:
    """:func:`counting_run`, whose worker process dies at 60 N."""
    _note_call(config, calls_dir)
    if config.push.magnitude_n == 60.0:
        os._exit(1)
    return fake_metrics(config)


def timed_run(config: ScenarioConfig, *, calls_dir: str) -> dict:
    """Notes ``start end`` of the run (50 ms) in a file of its own."""
    t0 = time.time()
    time.sleep(0.05)
    path = os.path.join(calls_dir, f"{config.key()}.time")
    Path(path).write_text(f"{t0} {time.time()}")
    return fake_metrics(config)


def _calls(calls_dir: Path) -> list[str]:
    path = calls_dir / CALLS_FILE
    return path.read_text().split() if path.exists() else []


def _grid(forces=(30.0, 60.0, 90.0)) -> list[ScenarioConfig]:
    return push_campaign_configs(["jis", "ismpc"], directions_deg=[0.0, 90.0, 180.0],
                                 forces_n=list(forces))  # fmt: skip


def _outcomes(rows: list[dict]) -> dict[str, tuple]:
    return {r["key"]: (r["status"], r["metrics"], r.get("error"), r["config"]) for r in rows}


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    path = os.pathsep.join(p for p in (TESTS_DIR, os.environ.get("PYTHONPATH")) if p)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": path}})  # fmt: skip
    yield ray
    ray.shutdown()


# ----------------------------------------------------------------------------- ray
def test_ray_gives_the_rows_of_the_process_backend(local_ray, tmp_path, capsys) -> None:
    """The same grid on both backends: the same keys, statuses, metrics and errors."""
    configs = _grid()
    local = run_campaign(configs, tmp_path / "process", workers=2, run_fn=fake_metrics,
                         progress=False)  # fmt: skip
    capsys.readouterr()
    remote = run_campaign(configs, tmp_path / "ray", workers=2, run_fn=fake_metrics,
                          backend="ray", progress=True)  # fmt: skip
    assert "18/18" in capsys.readouterr().err  # the progress bar counted every run
    assert (remote.computed, remote.skipped, remote.errors) == (18, 0, 6)
    assert (local.computed, local.errors) == (18, 6)
    assert _outcomes(remote.rows) == _outcomes(local.rows)
    assert len(remote.rows) == 18 and {r["key"] for r in remote.rows} == {c.key() for c in configs}
    err = [r for r in remote.rows if r["status"] == "error"]
    assert all("solver exploded" in r["error"] for r in err)
    assert all(r["pid"] != os.getpid() and r["host"] for r in remote.rows)  # Ray workers
    meta = json.loads((tmp_path / "ray" / "campaign.json").read_text())
    assert (meta["backend"], meta["address"], meta["workers"]) == ("ray", None, 2)
    meta = json.loads((tmp_path / "process" / "campaign.json").read_text())
    assert (meta["backend"], meta["address"]) == ("process", None)


def test_ray_resumes_without_recomputing(local_ray, tmp_path) -> None:
    """Rows already in results.jsonl (here from the process backend) are not run again."""
    configs = _grid(forces=(30.0, 40.0))
    first = configs[:5]
    run_campaign(first, tmp_path, workers=1, run_fn=fake_metrics, progress=False)
    calls = tmp_path / "calls"
    calls.mkdir()
    fn = functools.partial(counting_run, calls_dir=str(calls))
    res = run_campaign(configs, tmp_path, run_fn=fn, backend="ray", progress=False)
    assert (res.skipped, res.computed, res.errors) == (5, 7, 0)
    assert sorted(_calls(calls)) == sorted(c.key() for c in configs[5:])
    rows = load_results(tmp_path)
    assert len(rows) == 12 and {r["key"] for r in rows} == {c.key() for c in configs}
    again = run_campaign(configs, tmp_path, run_fn=fn, backend="ray", progress=False)
    assert (again.skipped, again.computed) == (12, 0) and len(_calls(calls)) == 7


def test_ray_records_a_dead_worker_as_an_error_row(local_ray, tmp_path) -> None:
    """A worker process that dies (at 60 N) is retried by Ray, then becomes an error row;
    every other run finishes."""
    configs = push_campaign_configs(["jis"], directions_deg=[0.0], forces_n=[30.0, 40.0, 60.0])
    calls = tmp_path / "calls"
    calls.mkdir()
    fn = functools.partial(crashing_run, calls_dir=str(calls))
    res = run_campaign(configs, tmp_path / "out", run_fn=fn, backend="ray", progress=False)
    assert (res.computed, res.errors) == (3, 1)
    by_force = {r["config"]["push"]["magnitude_n"]: r for r in res.rows}
    assert by_force[30.0]["status"] == by_force[40.0]["status"] == "ok"
    dead = by_force[60.0]
    assert dead["status"] == "error" and dead["metrics"] == {"success": False}
    assert dead["error"].startswith("worker failed: WorkerCrashedError")
    assert _calls(calls).count(dead["key"]) == 1 + RAY_MAX_RETRIES  # retried, then recorded


def test_ray_keeps_the_tasks_in_flight_bounded(local_ray, tmp_path) -> None:
    """``max_in_flight=1``: one run at a time although the instance has 2 CPUs."""
    configs = push_campaign_configs(["jis"], directions_deg=[0.0], forces_n=[30, 40, 50, 60])
    fn = functools.partial(timed_run, calls_dir=str(tmp_path))
    rows = list(execute_pending(configs, fn, backend="ray", max_in_flight=1))
    assert sorted(r["key"] for r in rows) == sorted(c.key() for c in configs)
    spans = sorted(tuple(map(float, p.read_text().split())) for p in tmp_path.glob("*.time"))
    assert len(spans) == 4
    assert all(end <= start for (_, end), (start, _) in zip(spans, spans[1:], strict=False))


# ----------------------------------------------------------------------------- options
def test_cli_parses_the_backend_options() -> None:
    from jis_gym.cli import _eval_parser

    parser = _eval_parser()
    args = parser.parse_args(["push-campaign", "--backend", "ray", "--address", "auto"])
    assert (args.backend, args.address) == ("ray", "auto")
    for command in ("push-campaign", "gait-table", "report"):
        args = parser.parse_args([command])
        assert (args.backend, args.address) == ("process", None)
    args = parser.parse_args(["gait-table", "--backend", "ray", "--address", "ray://head:10001"])
    assert (args.backend, args.address) == ("ray", "ray://head:10001")
    with pytest.raises(SystemExit):
        parser.parse_args(["report", "--backend", "dask"])
    assert BACKENDS == ("process", "ray")


def test_backend_settings_are_checked(capsys, tmp_path) -> None:
    import argparse

    parser = argparse.ArgumentParser()
    add_backend_arguments(parser)
    assert backend_settings(parser.parse_args([])) == {}  # the default: a call as before
    with pytest.raises(ValueError, match="needs --backend ray"):
        backend_settings(parser.parse_args(["--address", "auto"]))
    with pytest.raises(ValueError, match="backend must be one of process, ray"):
        check_backend("dask")

    from jis_gym.cli import eval_main

    argv = ["push-campaign", "--address", "auto", "--out", str(tmp_path), "--no-progress"]
    assert eval_main(argv) == 2
    assert "needs --backend ray" in capsys.readouterr().err
    assert not (tmp_path / "campaign.json").exists()


def test_ray_missing_gives_the_install_command(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(ValueError, match=r'--backend ray needs Ray: pip install -e "\.\[ray\]"'):
        run_campaign(_grid(), tmp_path, run_fn=fake_metrics, backend="ray", progress=False)
    assert not (tmp_path / "campaign.json").exists()  # nothing started
    with pytest.raises(ValueError, match="needs Ray"):
        execute_pending(_grid(), fake_metrics, backend="ray")

    from jis_gym.cli import eval_main

    argv = ["push-campaign", "--backend", "ray", "--out", str(tmp_path), "--no-progress"]
    assert eval_main(argv) == 2
    assert RAY_MISSING in capsys.readouterr().err
    assert eval_main(["gait-table", "--backend", "ray", "--out", str(tmp_path)]) == 2
    assert RAY_MISSING in capsys.readouterr().err


def test_process_backend_does_not_import_ray(tmp_path) -> None:
    script = (
        "import sys\n"
        "from jis_gym.cli import _eval_parser\n"
        "from jis_gym.evaluation.campaign import push_campaign_configs, run_campaign\n"
        "_eval_parser().parse_args(['push-campaign'])\n"
        "configs = push_campaign_configs(['jis'], directions_deg=[0.0], forces_n=[30.0])\n"
        f"res = run_campaign(configs, {str(tmp_path)!r}, workers=1, progress=False,\n"
        "                   run_fn=lambda c: {'success': True})\n"
        "assert res.computed == 1, res\n"
        "assert 'ray' not in sys.modules, 'ray was imported'\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
