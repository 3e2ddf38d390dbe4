"""An independent reader of a LeRobot v3.0 dataset written by `mantis store export-demos
--format lerobot`: reads it with pyarrow (not with Mantis's code) and prints one JSON object
of what it found and of checks that must hold, which tests/lerobot_export.rs asserts.

Usage: python lerobot_check.py DATASET_DIR
"""

import json
import math
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


def main(root: Path) -> dict:
    info = json.loads((root / "meta/info.json").read_text())
    stats = json.loads((root / "meta/stats.json").read_text())
    data_path = root / info["data_path"].format(chunk_index=0, file_index=0)
    data = pq.read_table(data_path)
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet")
    tasks = pq.read_table(root / "meta/tasks.parquet")

    d = data.to_pydict()
    e = episodes.to_pydict()
    t = tasks.to_pydict()
    task_of_index = dict(zip(t["task_index"], t["task"]))
    fps = info["fps"]
    n = data.num_rows
    state_dim = info["features"]["observation.state"]["shape"][0]
    action_dim = info["features"]["action"]["shape"][0]
    state_names = info["features"]["observation.state"]["names"]
    action_names = info["features"]["action"]["names"]
    hand = [state_names.index(a) for a in action_names]

    checks = {}
    checks["index_is_0_to_n"] = d["index"] == list(range(n))
    ranges_ok = True
    frames_ok = True
    tasks_ok = True
    actions_ok = True
    timestamps_ok = True
    covered = 0
    for k in range(episodes.num_rows):
        lo, hi = e["dataset_from_index"][k], e["dataset_to_index"][k]
        ranges_ok &= e["episode_index"][k] == k and hi - lo == e["length"][k] and lo == covered
        covered = hi
        ranges_ok &= all(x == k for x in d["episode_index"][lo:hi])
        frames_ok &= d["frame_index"][lo:hi] == list(range(hi - lo))
        tasks_ok &= all(task_of_index[x] == e["tasks"][k][0] for x in d["task_index"][lo:hi])
        for i in range(lo, hi):
            timestamps_ok &= abs(d["timestamp"][i] - (i - lo) / fps) < 1e-4
            nxt = d["observation.state"][min(i + 1, hi - 1)]
            actions_ok &= all(
                abs(d["action"][i][a] - nxt[h]) < 1e-6 for a, h in enumerate(hand)
            )
    checks["episode_ranges_cover_the_data"] = ranges_ok and covered == n
    checks["frame_index_restarts_per_episode"] = frames_ok
    checks["task_index_matches_episode_tasks"] = tasks_ok
    checks["action_is_the_next_frames_hand_and_gripper"] = actions_ok
    checks["timestamp_is_frame_index_over_fps"] = timestamps_ok
    checks["totals_match"] = (
        info["total_frames"] == n
        and info["total_episodes"] == episodes.num_rows
        and info["total_tasks"] == tasks.num_rows
        and info["splits"]["train"] == f"0:{episodes.num_rows}"
    )
    checks["state_rows_have_the_feature_shape"] = all(
        len(r) == state_dim for r in d["observation.state"]
    ) and all(len(r) == action_dim for r in d["action"])
    checks["stats_count_all_frames"] = all(
        s["count"] == [n] for s in stats.values()
    ) and set(stats) == set(info["features"])
    state_min = [min(r[j] for r in d["observation.state"]) for j in range(state_dim)]
    checks["stats_min_is_the_data_min"] = all(
        math.isclose(a, b, abs_tol=1e-6)
        for a, b in zip(stats["observation.state"]["min"], state_min)
    )

    schema = {f.name: str(f.type) for f in data.schema}
    out = {
        "codebase_version": info["codebase_version"],
        "fps": fps,
        "robot_type": info["robot_type"],
        "total_frames": info["total_frames"],
        "total_episodes": info["total_episodes"],
        "total_tasks": info["total_tasks"],
        "data_rows": n,
        "data_schema": schema,
        "state_is_fixed_size_float32": pa.types.is_fixed_size_list(
            data.schema.field("observation.state").type
        )
        and data.schema.field("observation.state").type.value_type == pa.float32(),
        "state_names": state_names,
        "action_names": action_names,
        "episode_lengths": e["length"],
        "episode_tasks": e["tasks"],
        "tasks": [task_of_index[i] for i in sorted(task_of_index)],
        "episode_columns": episodes.column_names,
        "video_path": info["video_path"],
        "checks": checks,
    }
    try:
        import pandas as pd

        out["pandas_tasks_index"] = list(pd.read_parquet(root / "meta/tasks.parquet").index)
    except ImportError:
        pass
    return out


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]))))
