"""The `lfd` command line: inspect output, the main job (its nodes as processes: progress,
summary, bag, figure, early exits, Ctrl-C), and bad input (one line, exit 2, no
traceback)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lfd_ros.cli import main

BUNDLED = Path(__file__).resolve().parents[1] / "bags"


def test_inspect_prints_topics_rates_and_demonstrations(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(BUNDLED / "arm_7dof"), "--joints", "panda_joint1"]) == 0
    out = capsys.readouterr().out
    assert "/joint_states" in out and "sensor_msgs/msg/JointState" in out
    assert "7582" in out  # message count
    rate = next(line for line in out.splitlines() if "/joint_states  " in line).split()[-2]
    assert 495 < float(rate) < 505
    assert "demonstrations on /joint_states (split on gaps > 0.5 s): 5" in out
    assert "dimensions panda_joint1\n" in out


def test_inspect_every_bundled_bag(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", *map(str, sorted(BUNDLED.iterdir()))]) == 0
    out = capsys.readouterr().out
    assert out.count("demonstrations on") == 5
    assert "transforms: world->base_link (static), base_link->tool0" in out
    assert "demonstrations on /stylus/point (split on gaps > 0.5 s): 7" in out


def test_inspect_tf_chain(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["inspect", str(BUNDLED / "reach_3d"), "--topic", "/tf",
            "--parent-frame", "world", "--child-frame", "tool0"]
    assert main(args) == 0
    assert "demonstrations on /tf (split on gaps > 0.5 s): 5" in capsys.readouterr().out


def test_demo_runs_end_to_end_records_a_bag_and_draws_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from lfd_ros.data import bags

    # A relative --output, as ./scripts/main.sh gives (the nodes run in their log folders).
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--output", "."]) == 0
    out = capsys.readouterr().out
    # Progress while the nodes (separate processes) fit and move.
    assert "  fitting SEDS on planar_c_shape …" in out and "  fitting DMP on arm_7dof …" in out
    assert "  fitting JTDS on reach_7dof …" in out
    assert out.count("  started sim_robot (pid ") == 3
    assert out.count("  model received after ") == 4  # the tele-cooperative one too
    assert "  moving: distance to the target " in out
    assert out.count("  reached in ") == 3
    # JT-DS: a target given on ~/goal, reached in task space (the final error is the tool
    # point's distance to it, below)
    assert "  target given on /generator/goal: " in out
    assert "rad from the nearest demonstrated end posture" in out
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.startswith(("planar_seds ", "arm_dmp ", "arm_jtds "))}
    assert rows["planar_seds"][1] == "SEDS" and rows["arm_dmp"][1] == "DMP"
    assert rows["arm_jtds"][1] == "JTDS"
    for name in ("planar_seds", "arm_dmp", "arm_jtds"):
        assert float(rows[name][2]) > 0  # fit time, from the learner's ~/summary
        assert float(rows[name][3]) > 0  # time to converge
        assert float(rows[name][4]) < 5e-3  # final error: converged to the target
        # Rate and tick times come from the generator's /diagnostics (not asserted: the
        # machine is shared); they are numbers, not "-".
        assert all(float(value) >= 0 for value in rows[name][5:8])
    info = bags.bag_info(tmp_path / "demo_run")
    counts = {topic.name: topic.count for topic in info.topics}
    assert counts["/planar_seds/servo_node/delta_twist_cmds"] > 100
    assert counts["/planar_seds/end_effector/pose"] > 100
    assert counts["/arm_dmp/joint_states"] > 100
    assert counts["/arm_dmp/forward_velocity_controller/commands"] > 100
    assert counts["/arm_jtds/joint_states"] > 100
    png = (tmp_path / "demo_planar.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 20_000
    # The generator's RViz markers, replayable from the bag, and drawn from it.
    from lfd_ros.evaluation.plotting import read_marker_arrays

    assert counts["/planar_seds/generator/markers"] >= 1
    arrays = read_marker_arrays(tmp_path / "demo_run", "/planar_seds/generator/markers")
    assert {"demonstrations", "planned_path", "goal", "velocity_field"} <= {
        marker.ns for array in arrays for marker in array.markers}
    assert (tmp_path / "demo_markers.png").read_bytes().startswith(b"\x89PNG")
    learner_log = (tmp_path / "demo_logs" / "planar_seds" / "learner.log").read_text()
    assert "fitted and published" in learner_log
    # The tele-cooperative scenario: demonstrations recorded through the master/slave
    # pair, the assistance fitted by the learner, the child closer with it than alone.
    assert out.count("  demonstration ") == 3 and "AssistanceModel" in out
    summary = out[out.index("tele_coop: the child's distance"):].splitlines()
    alone = float(summary[1].split()[3])  # "  alone (gain 0)   mean / max"
    assisted = float(summary[3].split()[3])
    assert summary[1].startswith("  alone (gain 0)") and "assisted, gain 1" in summary[3]
    assert assisted < alone
    bags_written = sorted((tmp_path / "demo_logs" / "tele_coop" / "demonstrations").iterdir())
    assert len(bags_written) == 3


def test_demo_reports_a_node_that_exits_early_with_its_last_lines(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import dataclasses

    from lfd_ros.data.example_bags import bundled_bags_dir
    from lfd_ros.nodes.demo import run_scenario, scenarios

    arm = scenarios(bundled_bags_dir())[1]
    broken = dataclasses.replace(arm, generator={**arm.generator, "rate_hz": -1.0})
    started = time.monotonic()
    outcome = run_scenario(broken, tmp_path)
    assert time.monotonic() - started < 60
    assert not outcome.reached
    assert outcome.failure.startswith("generator (pid ")
    assert "exited with status 2" in outcome.failure
    out = capsys.readouterr().out  # the generator's last lines name the bad parameter
    assert any(line.startswith("    | ") and "rate_hz" in line for line in out.splitlines())


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_ctrl_c_of_the_demo_stops_every_node_and_exits_130(tmp_path: Path) -> None:
    lfd = Path(sys.executable).parent / "lfd"
    demo = subprocess.Popen([str(lfd), "demo", "--output", str(tmp_path)], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert demo.stdout is not None
        lines = []
        for line in demo.stdout:  # up to the fit: the nodes are running
            lines.append(line)
            if "fitting" in line:
                break
        pids = [int(pid) for pid in re.findall(r"pid (\d+)", "".join(lines))]
        assert len(pids) == 3, lines
        time.sleep(1.0)
        demo.send_signal(signal.SIGINT)
        out, err = demo.communicate(timeout=60)
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait()
    assert demo.returncode == 130
    assert "Traceback" not in out + err
    assert "interrupted; every node stopped" in err
    assert not [pid for pid in pids if _alive(pid)]


def test_the_demo_does_not_import_pytest() -> None:
    code = ("import sys, lfd_ros.cli, lfd_ros.nodes.demo, lfd_ros.nodes.launch; "
            "print(sorted(m for m in sys.modules if m.startswith(('pytest', '_pytest'))))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120, check=True)
    assert result.stdout.strip() == "[]"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["inspect", "missing_bag"], "missing_bag: no such file or folder"),
        (["inspect", str(BUNDLED / "arm_7dof"), "--topic", "/pose"],
         "topic '/pose' is not in the bag; topics: /demonstration_active"),
        (["inspect", str(BUNDLED / "arm_7dof"), "--joints", "elbow"],
         "no joint named elbow; joints: panda_joint1"),
        (["inspect", str(BUNDLED / "reach_3d"), "--topic", "/tf"],
         "needs a parent and a child frame"),
        (["inspect", str(BUNDLED / "arm_7dof"), "--split", "marker"], "needs marker_topic"),
        (["fit", str(BUNDLED / "reach_3d"), "--model", "cartesian_dmp", "--n-weights", "0"],
         "n_weights: automatic (0) is for model dmp; give cartesian_dmp a number in [1, "),
        (["fit", str(BUNDLED / "planar_c_shape"), "--model", "seds", "--n-components", "-2"],
         "n_components must be an integer in [1, 100], or 0 for automatic, got -2"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("lfd: error: ") and message in err
    assert err.count("\n") == 1


def test_installed_command_has_no_traceback_on_bad_input(tmp_path: Path) -> None:
    lfd = Path(sys.executable).parent / "lfd"
    assert lfd.exists(), "the lfd console script is installed next to the interpreter"
    corrupt = tmp_path / "broken.mcap"
    corrupt.write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 50)
    result = subprocess.run([str(lfd), "inspect", str(corrupt)], capture_output=True, text=True,
                            timeout=120, check=False)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "broken.mcap: cannot open the bag, it is truncated or corrupt" in result.stderr
