"""Nothing phones home or reads a planted config: Rerun analytics off for every Rerun call of ours, matplotlib
in a private temp folder, a busy --serve port in one line (issue 9, DESIGN §11)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path


def _clean_env(home: Path, tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("CI", "XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_CACHE_HOME", "MPLCONFIGDIR")}
    env.update(HOME=str(home), TMPDIR=str(tmp))
    return env


def _tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_replay_writes_no_rerun_analytics_to_the_home_folder(replay_data, tmp_path: Path) -> None:
    """Two sessions: the per-session recordings are merged by the `rerun` binary, which collects analytics
    unless told not to (it wrote ~/.config/rerun/analytics.json and ~/.local/share/rerun/analytics/)."""
    _, _, ds, _ = replay_data
    home, tmp = tmp_path / "home", tmp_path / "tmp"
    home.mkdir()
    tmp.mkdir()
    out = tmp_path / "both.rrd"
    code = "from sensorimotor.cli import main; main()"
    proc = subprocess.run([sys.executable, "-c", code, "replay", str(ds), "-o", str(out), "-q"],
                          env=_clean_env(home, tmp), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.is_file() and "(2 sessions," in proc.stdout
    assert _tree(home) == []  # no ~/.config/rerun, no ~/.local/share/rerun
    assert "Welcome to Rerun" not in proc.stderr and "analytics" not in proc.stderr
    assert _tree(tmp) == []  # the private config folder is removed at exit


def test_the_rerun_binary_gets_a_private_config_with_analytics_off() -> None:
    from sensorimotor.replay.rerun_env import rerun_env

    env = rerun_env()
    config = Path(env["XDG_CONFIG_HOME"])
    assert oct(config.stat().st_mode & 0o777) == "0o700"
    assert json.loads((config / "rerun" / "analytics.json").read_text())["analytics_enabled"] is False


_PLOT = ("import sys, json; from pathlib import Path; from sensorimotor.training._evaluate import write_learning_curve;"
         "rows = [{'n_train': n, 'forward_mean': 1.0 / n, 'forward_median': 1.0, 'simulation_mean': 2.0 / n,"
         " 'simulation_median': 1.0, 'unit': 'mm'} for n in (10, 20, 40)];"
         "write_learning_curve(rows, Path(sys.argv[1]));"
         "import matplotlib; print(json.dumps([matplotlib.get_configdir(), matplotlib.rcParams['figure.facecolor']]))")


def test_matplotlib_never_reads_a_config_planted_in_the_shared_temp_dir(tmp_path: Path) -> None:
    home, tmp = tmp_path / "home", tmp_path / "tmp"
    home.mkdir()
    planted = tmp / "sensorimotor-matplotlib"  # the fixed path used before
    planted.mkdir(parents=True)
    (planted / "matplotlibrc").write_text("figure.facecolor: red\n")
    proc = subprocess.run([sys.executable, "-c", _PLOT, str(tmp_path / "curve")], env=_clean_env(home, tmp),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    configdir, facecolor = json.loads(proc.stdout.strip().splitlines()[-1])
    assert facecolor == "white" and Path(configdir) != planted
    assert Path(configdir).parent == tmp and Path(configdir).name.startswith("sensorimotor-matplotlib-")
    assert (tmp_path / "curve" / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"
    assert _tree(tmp) == ["sensorimotor-matplotlib", "sensorimotor-matplotlib/matplotlibrc"]  # ours removed
    assert _tree(home) == []


def test_a_second_serve_on_a_busy_port_is_one_line(replay_data, tmp_path: Path) -> None:
    a, _, _, _ = replay_data
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        code = "from sensorimotor.cli import main; main()"
        proc = subprocess.run([sys.executable, "-c", code, "replay", str(a), "--serve", "--port", str(port)],
                              env=_clean_env(tmp_path, tmp_path), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in proc.stderr, proc.stderr
    assert f"port {port} on 127.0.0.1 is in use" in lines[0] and "--port" in lines[0]
