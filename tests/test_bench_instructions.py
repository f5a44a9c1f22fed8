"""``throwlab bench instructions``: the callgrind file's reading, the runs' differencing, the
counted processes themselves (run here without Valgrind)."""

from __future__ import annotations

import stat
import sys
import textwrap

import numpy as np
import pytest

from throwlab.bench_instructions import bench_instructions, callgrind_totals, object_group, run_side

# Two objects; ob 1 calls into ob 2 once (the line after calls= is inclusive, not self, cost).
CALLGRIND = textwrap.dedent(
    """\
    # callgrind format
    version: 1
    creator: callgrind-3.19.0
    events: Ir
    ob=(1) /venv/lib/python3.11/site-packages/mujoco/libmujoco.so.4.2.0
    fl=(1) ???
    fn=(1) mj_step
    0 700
    +3 50
    cob=(2) /usr/lib/x86_64-linux-gnu/libc.so.6
    cfn=(2) memset
    calls=4 0
    0 200
    ob=(2)
    fn=(2)
    0 200
    ob=(3) /venv/lib/python3.11/site-packages/torch/lib/libtorch_cpu.so
    fn=(3) add
    * 30
    summary: 980
    totals: 980
    """
)


def test_a_callgrind_file_reads_into_its_total_and_each_objects_self_instructions(tmp_path):
    path = tmp_path / "out.callgrind"
    path.write_text(CALLGRIND)
    total, by_object = callgrind_totals(path)
    assert total == 980
    assert by_object == {
        "/venv/lib/python3.11/site-packages/mujoco/libmujoco.so.4.2.0": 750,
        "/usr/lib/x86_64-linux-gnu/libc.so.6": 200,
        "/venv/lib/python3.11/site-packages/torch/lib/libtorch_cpu.so": 30,
    }
    assert sum(by_object.values()) == total  # self costs add up to the total
    (tmp_path / "other.txt").write_text("not a profile\n")
    with pytest.raises(ValueError, match="not a callgrind output file"):
        callgrind_totals(tmp_path / "other.txt")


@pytest.mark.parametrize(
    ("name", "group"),
    [
        ("/x/site-packages/mujoco/libmujoco.so.4.2.0", "MuJoCo"),
        ("/x/site-packages/mujoco/_batch.cpython-311-x86_64-linux-gnu.so", "MuJoCo's Python bindings"),
        ("/usr/lib/x86_64-linux-gnu/libm.so.6", "C library (memset, memcpy, math)"),
        ("/x/torch/lib/libc10.so", "torch"),
        ("/x/numpy/_core/_multiarray_umath.cpython-311-x86_64-linux-gnu.so", "numpy"),
        ("/root/.pyenv/versions/3.11.7/lib/libpython3.11.so.1.0", "Python interpreter"),
        (
            "/venv/lib/python3.11/site-packages/mujoco/_callbacks.cpython-311-x86_64-linux-gnu.so",
            "MuJoCo's Python bindings",
        ),
        ("/usr/lib/x86_64-linux-gnu/libz.so.1", "other"),
    ],
)
def test_objects_fall_into_their_groups(name, group):
    assert object_group(name) == group


def test_each_side_is_the_difference_of_its_two_runs_over_the_counted_steps(tmp_path):
    """A stand-in Valgrind writes a profile of 1000 + k·n instructions for a run of n counted
    steps (k: 50 for env, 45 raw, 60 raw_current; the env's split between two objects): the
    result is k per step whatever the runs' common start costs."""
    fake = tmp_path / "valgrind"
    fake.write_text(
        textwrap.dedent(
            f"""\
            #!{sys.executable}
            import sys
            out = next(a.split("=", 1)[1] for a in sys.argv if a.startswith("--callgrind-out-file="))
            side, n = sys.argv[sys.argv.index("-m") + 2], int(sys.argv[sys.argv.index("-m") + 5])
            k = {{"env": 50, "raw": 45, "raw_current": 60}}[side]
            total = 1000 + k * n
            with open(out, "w") as f:
                f.write("events: Ir\\nob=(1) /x/mujoco/libmujoco.so\\nfn=(1) f\\n0 %d\\n" % (1000 + 40 * n))
                f.write("ob=(2) /x/torch/lib/libtorch_cpu.so\\nfn=(2) g\\n0 %d\\n" % ((k - 40) * n))
                f.write("summary: %d\\n" % total)
            """
        )
    )
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    lines = []
    kept = tmp_path / "profiles"
    result = bench_instructions(
        "quadruped_arm", 16, steps=4, short=2, valgrind=str(fake), keep_dir=kept, log=lines.append
    )
    assert result.per_step == {"env": 50.0, "raw": 45.0, "raw_current": 60.0}
    assert result.ratio == pytest.approx(0.9) and result.ratio_current == pytest.approx(1.2)
    assert result.env_by_group == {"MuJoCo": 40.0, "torch": 10.0}
    assert len(lines) == 6 and "env: 3 + 6 control steps" in lines[0]
    assert "ratio raw/env              0.900" in result.report()
    assert sorted(p.name for p in kept.iterdir()) == sorted(
        f"{side}-{n}.callgrind" for side in ("env", "raw", "raw_current") for n in (2, 6)
    )


def test_a_failing_counted_run_is_a_one_line_error(tmp_path):
    fake = tmp_path / "valgrind"
    fake.write_text(f"#!{sys.executable}\nimport sys\nsys.stderr.write('valgrind: bad option\\n')\nsys.exit(1)\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    with pytest.raises(RuntimeError, match=r"callgrind run env \(9 steps\) failed: valgrind: bad option"):
        bench_instructions("quadruped_arm", 16, valgrind=str(fake), log=lambda _: None)
    with pytest.raises(ValueError, match="not found: install Valgrind"):
        bench_instructions("quadruped_arm", 16, valgrind=str(tmp_path / "absent"))


def test_the_counted_processes_record_and_replay_the_envs_states(tmp_path):
    """Run as the counted processes run them (without Valgrind): the env side records the states
    its simulator stepped from, the raw sides step from them."""
    states = tmp_path / "states.npy"
    run_side("env", "quadruped_arm", 4, 2, 2, 0, states)
    recorded = np.load(states)
    assert recorded.shape[:2] == (2, 4) and np.isfinite(recorded).all()
    assert not np.array_equal(recorded[0], recorded[1])  # two different control steps
    run_side("raw_current", "quadruped_arm", 4, 2, 2, 0, states)
    run_side("raw", "quadruped_arm", 4, 0, 2, 0, tmp_path / "absent.npy")  # 0 steps: reads nothing
