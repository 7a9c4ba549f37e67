"""The Python side of rb2/tests/cli_datasets.rs, run in .venv-lerobot (scripts/lerobot-venv.sh).

  check-export SRC ROOT   load ROOT with lerobot's LeRobotDataset (offline, from its local
                          root), iterate every frame and compare it with the RB2 episodes of
                          SRC, decoded here independently of rb2 (robot/EPISODES.md layout)
  make-foreign ROOT JSON  write a LeRobot v3.0 dataset with lerobot's own writer (what a lab
                          records), and its frames' values as JSON for the Rust side
  trials FILE             a Parquet file read with pandas, as JSON records
"""

import json
import struct
import sys
from pathlib import Path

import numpy as np


def read_rb2_episode(path):
    b = Path(path).read_bytes()
    assert b[:8] == b"RB2EPIS\0", path
    version, meta_len = struct.unpack_from("<II", b, 8)
    assert version == 1
    pos = 16
    meta = json.loads(b[pos : pos + meta_len])
    pos += meta_len
    n_obs, n_act, h, w = struct.unpack_from("<IIII", b, pos)
    pos += 16

    def rows(n):
        nonlocal pos
        a = np.frombuffer(b, "<f8", n * 7, pos).reshape(n, 7)
        pos += n * 7 * 8
        return a

    jp, jv, act = rows(n_obs), rows(n_obs), rows(n_act)
    frames = np.frombuffer(b, np.uint8, n_obs * h * w * 3, pos).reshape(n_obs, h, w, 3)
    assert pos + frames.size == len(b)
    return meta, jp, jv, act, frames


def check_export(src, root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/rb2-export", root=root)
    lines = [json.loads(l) for l in (Path(src) / "meta/episodes.jsonl").read_text().splitlines() if l]
    assert ds.num_episodes == len(lines), (ds.num_episodes, len(lines))
    assert ds.fps == 30
    index = 0
    all_state = []
    for e, line in enumerate(lines):
        meta, jp, jv, act, frames = read_rb2_episode(Path(src) / f"data/episode_{e:06d}.rb2ep")
        assert meta == line
        for t in range(len(jp)):
            item = ds[index]
            state = np.concatenate([jp[t], jv[t]]).astype(np.float32)
            assert np.array_equal(item["observation.state"].numpy(), state), (e, t)
            all_state.append(state)
            a = act[min(t, len(act) - 1)].astype(np.float32)
            assert np.array_equal(item["action"].numpy(), a), (e, t)
            img = item["observation.images.front"]
            assert tuple(img.shape) == (3, frames.shape[1], frames.shape[2]), img.shape
            px = (img.permute(1, 2, 0).numpy() * 255.0).round().astype(np.uint8)
            assert np.array_equal(px, frames[t]), (e, t)
            assert item["episode_index"].item() == e
            assert item["frame_index"].item() == t
            assert item["index"].item() == index
            assert item["timestamp"].item() == np.float32(t / 30), (item["timestamp"], t)
            assert item["task"] == meta["task"], item["task"]
            index += 1
    assert len(ds) == index
    # The stats lerobot normalises with are those of the frames it serves.
    s = ds.meta.stats["observation.state"]
    all_state = np.stack(all_state).astype(np.float64)
    assert np.allclose(s["mean"], all_state.mean(0), rtol=1e-9, atol=1e-12)
    assert np.allclose(s["std"], all_state.std(0), rtol=1e-9, atol=1e-12)
    assert np.allclose(s["q50"], np.quantile(all_state, 0.5, axis=0), rtol=1e-9, atol=1e-12)
    assert int(s["count"][0]) == index
    print(json.dumps({"frames": index, "episodes": ds.num_episodes}))


def make_foreign(root, out_json):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    h, w = 24, 32
    feats = {
        "observation.state": {"dtype": "float32", "shape": (14,), "names": None},
        "action": {"dtype": "float32", "shape": (7,), "names": None},
        "observation.images.front": {"dtype": "image", "shape": (h, w, 3), "names": ["height", "width", "channels"]},
    }
    ds = LeRobotDataset.create(
        "local/lab-demos", fps=30, root=root, robot_type="franka_panda", features=feats,
        use_videos=False, image_writer_threads=0,
    )
    rng = np.random.default_rng(7)
    episodes = []
    for e, n in enumerate([12, 9]):
        frames = []
        for t in range(n):
            state = rng.normal(size=14).astype(np.float32)
            action = rng.normal(size=7).astype(np.float32)
            img = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
            ds.add_frame({"observation.state": state, "action": action,
                          "observation.images.front": img, "task": "zip the bag"})
            frames.append({"state": state.tolist(), "action": action.tolist(), "image": img.flatten().tolist()})
        ds.save_episode()
        episodes.append(frames)
    ds.finalize()
    Path(out_json).write_text(json.dumps({"height": h, "width": w, "episodes": episodes}))


def trials(path):
    import pandas as pd

    df = pd.read_parquet(path)
    rows = df.to_dict(orient="records")
    print(json.dumps({"dtypes": {c: str(t) for c, t in df.dtypes.items()}, "rows": rows},
                     default=lambda v: v.item()))


if __name__ == "__main__":
    cmd, *args = sys.argv[1:]
    {"check-export": check_export, "make-foreign": make_foreign, "trials": trials}[cmd](*args)
