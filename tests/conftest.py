import os

import pytest

# Headless rendering; must be set before the first import of mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")


# --- the CLI with its work replaced (the fuzz and docs-commands tests) --------------------------


class Reached(Exception):  # noqa: N818 (a signal, not an error)
    """The command got past its checks to the real work."""


HEAVY = {
    "throwlab.train": ["train", "resume"],
    "throwlab.evaluate": ["evaluate_policy", "evaluate_episodes"],
    "throwlab.evaluate_grids": ["angle_heatmap", "randomization_sweep"],
    "throwlab.capacity": ["probe"],
    "throwlab.robustness": ["robustness_benchmark", "stance_test"],
    "throwlab.export": ["export_policy"],
    "throwlab.reproduce": ["reproduce", "write_status"],
    "throwlab.reproduce.cluster": ["reproduce_on_ray"],
    "throwlab.tune": ["tune", "report", "study_cfg"],
    "throwlab.play": ["record_throw", "open_viewer"],
    "throwlab.view.app": ["serve"],
    "throwlab.sim2sim.throws": ["sim_to_sim"],
    "throwlab.sim2sim.replay": ["record_trajectory", "replay_in_sim"],
    "throwlab.bench": [
        "bench_sim",
        "bench_env",
        "bench_deploy",
        "bench_parity",
        "bench_env_warp",
    ],
    "throwlab.render": ["render_home", "bench_render"],
    "throwlab.heatmap": ["compare_heatmaps"],
    "throwlab.bench_train": ["bench_train", "bench_train_general"],
    "throwlab.bench_gpu": ["bench_gpu"],
    "throwlab.bench_instructions": ["bench_instructions"],
}


@pytest.fixture
def sentinels(monkeypatch):
    import importlib

    def reached(*args, **kwargs):
        raise Reached

    for module, names in HEAVY.items():
        mod = importlib.import_module(module)
        for name in names:
            if hasattr(mod, name):
                monkeypatch.setattr(mod, name, reached)


@pytest.fixture(scope="session")
def quad_export(tmp_path_factory):
    """The shipped 4 m quadruped policy exported once per test session: (directory, ExportResult)."""
    from throwlab.export import export_policy

    out = tmp_path_factory.mktemp("export")
    result = export_policy("quadruped_arm-distance-4m", out)
    return out, result


@pytest.fixture(scope="session")
def smoke_reproduction(tmp_path_factory):
    """``throwlab reproduce --scale smoke`` run once per test session: (its output directory, what
    it printed). Tests copy the directory (:func:`copy_of`) before they change it."""
    import contextlib
    import io

    from throwlab.cli import main

    out = tmp_path_factory.mktemp("smoke") / "smoke"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["reproduce", "--scale", "smoke", "--out", str(out)])
    assert code == 0, printed.getvalue()[-2000:]
    return out, printed.getvalue()


def copy_of(directory, tmp_path):
    """A copy of ``directory`` in ``tmp_path`` (file times kept), to change without touching the original."""
    import shutil

    return shutil.copytree(directory, tmp_path / directory.name)
