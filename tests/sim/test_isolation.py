import subprocess
import sys


def test_sim_never_imports_the_planner():
    code = "import sys, sim, sim.pytest_plugin, sim.runner, sim.__main__; print('gcs_planner' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_python_m_sim_rejects_preset_names_and_points_to_gcs_plan(tmp_path):
    from pathlib import Path

    src = Path(__file__).parents[2] / "mission_templates" / "paper-single-uav-5-sites.yaml"
    out = subprocess.run([sys.executable, "-m", "sim", str(src), "--duration", "0.1"], capture_output=True, text=True)
    assert out.returncode == 2
    assert "paper-table4/3" in out.stderr and "gcs-plan emulate" in out.stderr


def test_gcs_plan_emulate_resolves_presets_and_prints_endpoints(tmp_path):
    out = subprocess.run(
        [sys.executable, "-c", "from gcs_planner.cli import main; main()", "emulate", "paper-two-uav-12-sites", "--listen", "udp:127.0.0.1:0",
         "--duration", "0.5", "--log-dir", str(tmp_path)],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    assert "uav1: system id 1" in out.stdout and "uav2: system id 2" in out.stdout
    assert (tmp_path / "uav1.json").exists() and (tmp_path / "uav2.json").exists()


def test_bad_fault_spec_is_named():
    import pytest

    from sim import EmulatorConfigError
    from sim.config import parse_fault_spec

    with pytest.raises(EmulatorConfigError, match="unknown key 'lose'"):
        parse_fault_spec("up:lose=0.1")
    f = parse_fault_spec("up:drop=0.1,types=MISSION_ITEM_INT+MISSION_COUNT;down:dup=0.2;nack=0.3;reboot-after=2;reboot=lose")
    assert f.to_vehicle[0].message_types == {"MISSION_ITEM_INT", "MISSION_COUNT"}
    assert f.from_vehicle[0].duplicate_probability == 0.2
    assert (f.nack_probability, f.reboot_after_items, f.reboot_keeps_mission) == (0.3, 2, False)


def test_gcs_plan_emulate_signs_with_a_key_file(tmp_path):
    import json
    import re

    from typer.testing import CliRunner

    from gcs_planner.cli import app

    key = tmp_path / "key.hex"
    key.write_text("ab" * 32)
    proc = subprocess.Popen(
        [sys.executable, "-c", "from gcs_planner.cli import main; main()", "emulate", "paper-single-uav-5-sites",
         "--listen", "udp:127.0.0.1:0", "--duration", "20", "--signing-key-file", str(key)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        conn = re.search(r"connect with (udpout:\S+)\)", line)
        assert conn, line
        plan = tmp_path / "p.json"
        runner = CliRunner()
        made = runner.invoke(app, ["plan", "paper-single-uav-5-sites", "--sequence", "uav1=1,2,3,4,5", "--executor", "inline",
                                   "--deterministic", "--out", str(plan)])
        assert made.exit_code == 0, made.output
        unsigned = runner.invoke(app, ["upload", str(plan), "--to", conn.group(1), "--all", "--timeout", "2", "--json"])
        assert unsigned.exit_code == 1  # the vehicle ignores an unsigned ground station
        signed = runner.invoke(app, ["upload", str(plan), "--to", conn.group(1), "--all", "--timeout", "10",
                                     "--signing-key-file", str(key), "--json"])
        assert signed.exit_code == 0, signed.output
        assert json.loads(signed.stdout)["verified"]
    finally:
        proc.terminate()
        proc.wait(timeout=10)
