"""The training loop's exactness across its refactor: a tiny AUX+IB run, in one process and as two
DD-PPO workers, logs, timing fields aside, what the loop logged before the refactor (`tests/data/log_*.jsonl`,
written by `python tests/test_log_exact.py` at the commit named in the files' README): byte for byte on the CPU
model that wrote them; on another CPU model torch's float kernels round differently in the last digits, so there
every count, step and episode outcome is exact and each float within 1 % (measured on an AMD EPYC against the
files: at most 0.12 %, grad_norm at update 6; a change to the loop's logic moves them far more)."""

import json
import sys
from pathlib import Path

import pytest

DATA = Path(__file__).with_name("data")
TIMING = {"fps", "time_sim", "time_forward", "time_update", "time_comm", "elapsed_s"}
# logged since the files were written, and checked by tests/test_grad_groups.py: the clip factor and the loss groups'
# gradients (docs/agent.md §14); the rest of each line is unchanged by them
ADDED = {"clip_coef", "grad_ppo", "grad_aux", "grad_kl", *(f"share_{m}_{g}" for m in ("visual", "flow", "lstm")
                                                          for g in ("ppo", "aux", "kl"))}
# grad_log_every=1: every update measures the loss groups' gradients, and the log is still the one written before
CASES = {"one_worker": ["train.workers=1", "train.grad_log_every=1"],
         "two_workers": ["train.workers=2", "ppo.num_envs=2", "ppo.num_minibatches=1", "train.grad_log_every=1",
                         "train.sync_frac=1.0"]}  # no preemption: it follows the clock


def logged(case: str, root: Path) -> str:
    """The case's log.jsonl with the timing fields taken out, one JSON object a line."""
    sys.path.insert(0, str(Path(__file__).parent))
    from kits import tiny_data
    from procs import cli_env, run_cli, set_args

    sets = tiny_data(root, ["agent.encoder=scratch", "train.total_frames=96", "train.checkpoint_every=2",
                            *CASES[case]])
    r = run_cli("train", *set_args(sets), "--run-dir", str(root / "run"), "--seed", "3",
                env=cli_env(REPLICATE_CACHE=root / "cache"))
    assert r.returncode == 0, r.stderr[-3000:]
    lines = (root / "run" / "log.jsonl").read_text().splitlines()
    drop = TIMING | ADDED
    return "".join(json.dumps({k: v for k, v in json.loads(x).items() if k not in drop}) + "\n" for x in lines)


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_log_is_the_one_the_loop_wrote_before_its_refactor(case, tmp_path):
    got, want = logged(case, tmp_path), (DATA / f"log_{case}.jsonl").read_text()
    if got == want:
        return  # byte for byte (the CPU model that wrote the files)
    got, want = [json.loads(x) for x in got.splitlines()], [json.loads(x) for x in want.splitlines()]
    assert [r.keys() for r in got] == [r.keys() for r in want]
    for a, b in zip(got, want):
        for key, value in b.items():
            if isinstance(value, float) and not isinstance(a[key], bool):
                assert a[key] == pytest.approx(value, rel=1e-2, abs=1e-6), (a["update"], key)
            else:
                assert a[key] == value, (a["update"], key)


if __name__ == "__main__":
    import tempfile

    for case in CASES:
        with tempfile.TemporaryDirectory() as d:
            (DATA / f"log_{case}.jsonl").write_text(logged(case, Path(d)))
            print(f"wrote {DATA / f'log_{case}.jsonl'}")
