"""Drives a real session through the client that openapi-python-client generated from the
served OpenAPI document: start a PR2 teleop session in the kitchen, jog its right tool up,
read its state and its record, stop it.

`tests/openapi_client.rs` generates the client (package `mantis_client`, on PYTHONPATH) and
runs this with the server's base URL. Any failed check raises, which exits non-zero.
"""

import sys
import time

import httpx
from mantis_client import Client
from mantis_client.api.catalog import list_kinds, list_robots
from mantis_client.api.meta import health
from mantis_client.api.records import get_record, list_records
from mantis_client.api.sessions import get_session, get_state, start_session, stop_session
from mantis_client.api.teleop import jog_end_effector
from mantis_client.models import (
    Ack,
    CreateSession,
    Health,
    JogBody,
    KindList,
    Pose,
    RecordDetail,
    RecordList,
    RobotList,
    RobotState,
    Session,
    SessionStatus,
)

JOG_M_S = 0.05
JOG_S = 1.0


def parsed(response, model, status=200):
    """The answer as `model`, which it must be, with `status`."""
    assert response.status_code == status, f"{response.status_code}: {response.content!r}"
    assert isinstance(response.parsed, model), (
        f"expected {model.__name__}, got {type(response.parsed).__name__}: {response.content!r}"
    )
    return response.parsed


def tool_pose(state: RobotState, arm: str) -> Pose:
    for name, pose in state.world_from_ee:
        if name == arm:
            assert isinstance(pose, Pose), pose
            return pose
    raise AssertionError(f"no tool frame {arm} in {state.world_from_ee}")


def wait_for(client: Client, session_id: str, done, what: str, timeout_s: float = 60.0) -> Session:
    deadline = time.monotonic() + timeout_s
    while True:
        session = parsed(get_session.sync_detailed(session_id, client=client), Session)
        if done(session):
            return session
        assert time.monotonic() < deadline, f"{what}: still {session.to_dict()}"
        time.sleep(0.05)


def main(base_url: str) -> None:
    client = Client(
        base_url=base_url,
        raise_on_unexpected_status=True,
        timeout=httpx.Timeout(60.0),
    )
    assert parsed(health.sync_detailed(client=client), Health).status == "ok"
    assert "pr2" in parsed(list_robots.sync_detailed(client=client), RobotList).robots
    assert "teleop" in parsed(list_kinds.sync_detailed(client=client), KindList).kinds

    started = parsed(
        start_session.sync_detailed(
            client=client, body=CreateSession(kind="teleop", robot="pr2", scene="kitchen")
        ),
        Session,
        status=201,
    )
    assert (started.spec.kind, started.spec.robot, started.spec.scene) == (
        "teleop",
        "pr2",
        "kitchen",
    ), started.to_dict()
    sid = started.id
    # Running, and past the first second in which the arms settle into their ready pose.
    running = wait_for(
        client,
        sid,
        lambda s: s.status == SessionStatus.RUNNING and s.sim_time_s > 1.0,
        "running",
    )
    assert isinstance(running.record, int), running.to_dict()
    print(f"session {sid} running, record {running.record}")

    before = parsed(get_state.sync_detailed(sid, client=client), RobotState)
    assert len(before.q) == len(before.qd) == len(before.effort) > 0
    z_before = tool_pose(before, "r_arm").position_m[2]
    jog = JogBody(
        arm="r_arm", frame="base", linear_m_s=[0.0, 0.0, JOG_M_S], duration_s=JOG_S
    )
    assert parsed(jog_end_effector.sync_detailed(sid, client=client, body=jog), Ack).ok
    time.sleep(JOG_S + 0.5)
    after = parsed(get_state.sync_detailed(sid, client=client), RobotState)
    assert after.sim_time_s > before.sim_time_s, (before.sim_time_s, after.sim_time_s)
    rise_m = tool_pose(after, "r_arm").position_m[2] - z_before
    # The jog asks for 5 cm; the arm's controller tracks most of it.
    assert rise_m > 0.4 * JOG_M_S * JOG_S, f"the tool rose {rise_m:.4f} m"
    print(f"jogged: the right tool rose {rise_m * 1000:.1f} mm")

    records = parsed(list_records.sync_detailed(client=client, limit=10), RecordList)
    mine = [r for r in records.records if r.id == running.record]
    assert len(mine) == 1, records.to_dict()
    assert (mine[0].kind, mine[0].robot, mine[0].status) == ("teleop", "pr2", "running"), (
        mine[0].to_dict()
    )
    record = parsed(get_record.sync_detailed(running.record, client=client), RecordDetail)
    tracks = {t.name: t for t in record.tracks}
    assert "ee/r_arm" in tracks and tracks["ee/r_arm"].samples > 0, record.to_dict()
    assert any(s.name == "q" and s.samples > 0 for s in record.streams), record.to_dict()
    print(f"record {running.record}: {len(record.tracks)} tracks, {len(record.streams)} streams")

    stopped = parsed(stop_session.sync_detailed(sid, client=client), Session)
    assert stopped.status == SessionStatus.STOPPED, stopped.to_dict()
    final = parsed(get_record.sync_detailed(running.record, client=client), RecordDetail)
    assert final.session.status == "stopped", final.session.to_dict()
    assert all(t.complete for t in final.tracks), [t.to_dict() for t in final.tracks]
    print(f"session stopped; record {running.record} complete")


if __name__ == "__main__":
    main(sys.argv[1])
