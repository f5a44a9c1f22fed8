"""Generated arguments and files for every command: a clean exit or a one-line error, never a traceback.

The work each command would start (training, evaluation, probing, exporting, rendering …) is replaced
by a sentinel that stops the command once its arguments have been parsed and checked, so the fuzzing
exercises exactly the layer between a user's input and the library: parsing, validation, loading
files. Whatever escapes ``throwlab.cli.main`` other than the sentinel (or argparse's usage exit) is
a bug.
"""

import dataclasses
import json

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import Reached
from throwlab import cli


def _commands():
    out = []
    for name, entry in cli.COMMANDS.items():
        for sub, cls in entry.items() if isinstance(entry, dict) else [(None, entry)]:
            out.append(([name] + ([sub] if sub else []), cls))
    return out


COMMANDS = _commands()


def _values(tmp):
    files = {
        "missing": str(tmp / "missing.pt"),
        "garbage": str(tmp / "garbage.pt"),
        "json": str(tmp / "bad.json"),
        "dir": str(tmp),
        "under_file": str(tmp / "garbage.pt" / "x"),
        "payload": str(tmp / "payload.pt"),
        "empty": str(tmp / "empty.json"),
        "strings": str(tmp / "strings.json"),
        "deep": str(tmp / "deep.json"),
        "npz": str(tmp / "episodes.npz"),
        "export": str(tmp / "export"),
    }
    return st.one_of(
        st.sampled_from(["0", "-1", "1", "2", "1e9", "nan", "inf", "-inf", "0.5", "", "x", "[]", "null"]),
        st.sampled_from(["99999999999", "1e11", "1e30", "-1e30", "1e300", "1e-300", "0x10", "١", " 1", "1_000"]),
        st.sampled_from(list(files.values())),
        st.sampled_from(["humanoid", "quadruped_arm", "humanoid-distance-4m", "paper", "gen3-rated", "general"]),
        st.text(alphabet="abc/.-_01", max_size=6),
    )


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_no_command_ends_in_a_traceback(tmp_path, sentinels, data, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # relative output paths (e.g. "x", "0") land here, not in the checkout
    (tmp_path / "garbage.pt").write_bytes(b"\x00not a policy")
    (tmp_path / "bad.json").write_text(json.dumps({"env": {"num_envs": "many"}, "ppo": None}))
    _probe_files(tmp_path)
    capsys.readouterr()  # this example's output only
    words, cls = data.draw(st.sampled_from(COMMANDS))
    flags = [f"--{f.name.replace('_', '-')}" for f in dataclasses.fields(cls)]
    args = list(words)
    for flag in data.draw(st.lists(st.sampled_from(flags), max_size=4, unique=True)):
        args.append(flag)
        field = next(f for f in dataclasses.fields(cls) if f.name == flag[2:].replace("-", "_"))
        if "bool" in str(field.type) and "None" not in str(field.type):
            continue
        count = 3 if "tuple[float, float, float]" in str(field.type) else 2 if "tuple" in str(field.type) else 1
        args += [data.draw(_values(tmp_path)) for _ in range(count)]
    try:
        code = cli.main(args)
    except Reached:
        return
    except SystemExit as exit_:  # the parser's own usage error
        assert exit_.code in (0, 2), args
        return
    assert code in (0, 2, 130), args
    assert not (tmp_path / "payload-ran").exists(), args
    if code == 2:
        err = capsys.readouterr().err.strip().splitlines()
        assert err and err[-1].startswith("throwlab") and len(err[-1]) < 600, (args, err)


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _probe_files(tmp):
    """The file kinds of issue 42's probe: a pickle that runs code, an empty file, a JSON array of
    strings, deep nesting, an episode archive of strings, an export whose metadata is nonsense."""
    import numpy as np
    import torch

    if (tmp / "payload.pt").exists():
        return
    torch.save({"format": "throwlab-policy-1", "meta": _Payload(str(tmp / "payload-ran"))}, tmp / "payload.pt")
    (tmp / "empty.json").write_text("")
    (tmp / "strings.json").write_text(json.dumps(["a", "b"]))
    (tmp / "deep.json").write_text("[" * 5000 + "]" * 5000)
    np.savez(tmp / "episodes.npz", meta=np.array("x"), throw_error_m=np.array(["a", "b"]))
    (tmp / "export").mkdir()
    (tmp / "export" / "metadata.json").write_text(json.dumps({"format": "throwlab-deploy-1", "robot": [1]}))
