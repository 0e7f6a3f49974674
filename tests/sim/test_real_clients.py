"""Clients nobody here wrote fly against the emulator: MAVProxy (wp list / wp save) and MAVSDK mission_raw."""

import shutil
import subprocess

import pytest
from sim_missions import do, wp

FIELDS = ("seq", "frame", "command", "param1", "param2", "param3", "param4", "z", "autocontinue")


def _mission() -> list[dict]:
    items = [wp(i, 150.0 * i, 40.0 * i, radius_m=12.5 + i) for i in range(6)]
    items.append(do(6, 178, 0, 18.0))
    items.append(do(7, 211, 1, 0))
    items.append(wp(8, 0.0, 0.0, command=17))
    return items


@pytest.mark.mavproxy
@pytest.mark.skipif(shutil.which("mavproxy.py") is None, reason="MAVProxy not installed")
def test_mavproxy_wp_list_and_save_equal_the_upload(emulator_factory, gcs_for, tmp_path):
    emu = emulator_factory()
    g = gcs_for(emu)
    g.connect()
    items = _mission()
    assert g.upload(items).result == 0
    g.close()
    host, port = emu.endpoints["uav1"]
    out = tmp_path / "saved.txt"
    script = f'sleep 4; echo "wp list"; sleep 4; echo "wp save {out}"; sleep 2; echo "exit"'
    proc = subprocess.run(
        f"({script}) | mavproxy.py --master=udpout:{host}:{port} --no-state --nowait --target-system=1",
        shell=True, capture_output=True, text=True, timeout=60, cwd=tmp_path,
    )
    assert out.exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    lines = out.read_text().splitlines()
    assert lines[0].startswith("QGC WPL 110")
    rows = [ln.split("\t") for ln in lines[1:]]
    assert len(rows) == len(items)
    for row, it in zip(rows, items, strict=True):
        seq, _cur, frame, cmd, p1, p2, p3, p4, lat, lon, alt, auto = row
        assert (int(seq), int(frame), int(cmd), int(auto)) == (it["seq"], it["frame"], it["command"], it["autocontinue"])
        for got, want in ((p1, it["param1"]), (p2, it["param2"]), (p3, it["param3"]), (p4, it["param4"]), (alt, it["z"])):
            assert float(got) == pytest.approx(want, abs=1e-4)
        # MAVProxy writes degrees with six decimals (about 0.1 m)
        assert float(lat) == pytest.approx(it["x"] / 1e7, abs=5.1e-7)
        assert float(lon) == pytest.approx(it["y"] / 1e7, abs=5.1e-7)


def test_mavsdk_mission_raw_uploads_and_downloads(emulator_factory):
    mavsdk = pytest.importorskip("mavsdk")
    from mavsdk.plugins.mission_raw import MissionItem, MissionRaw

    emu = emulator_factory()
    host, port = emu.endpoints["uav1"]
    items = _mission()
    cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    with mavsdk.Mavsdk(cfg) as sdk:
        sdk.add_any_connection(f"udpout://{host}:{port}")
        system = sdk.first_autopilot(10.0)
        assert system is not None
        raw = MissionRaw(system)
        raw.upload_mission([
            MissionItem(seq=it["seq"], frame=it["frame"], command=it["command"], current=int(it["seq"] == 0),
                        autocontinue=it["autocontinue"], param1=it["param1"], param2=it["param2"], param3=it["param3"],
                        param4=it["param4"], x=it["x"], y=it["y"], z=it["z"], mission_type=0)
            for it in items
        ])
        got = raw.download_mission()
    stored = emu.vehicle("uav1").mission_items
    assert len(stored) == len(got) == len(items)
    for s, it in zip(stored, items, strict=True):
        assert (s["command"], s["frame"], s["x"], s["y"]) == (it["command"], it["frame"], it["x"], it["y"])
        assert s["param2"] == pytest.approx(it["param2"])
    for m, it in zip(got, items, strict=True):
        assert (m.seq, m.command, m.frame, m.x, m.y) == (it["seq"], it["command"], it["frame"], it["x"], it["y"])
        assert m.z == pytest.approx(it["z"]) and m.param2 == pytest.approx(it["param2"])
