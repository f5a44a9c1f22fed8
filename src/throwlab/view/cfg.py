"""The viewer's options (light: no torch, no viser)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ViewCfg:
    """``throwlab view``: what to show and where to serve it."""

    policy: str = "quadruped_arm-general-3to8m"
    """A shipped policy name or a policy.pt path."""
    trajectory: str | None = None
    """A ``throwlab replay`` trajectory file: *Throw* replays it open loop (the policy is not used)."""
    episodes: str | None = None
    """An episode file (``throwlab eval --out DIR --record-episodes``): pick one of its episodes
    (as evaluated, worst first, or the unstable ones) and replay its recorded motion."""
    episode: int = 0
    """With --episodes: the episode shown first (its index in the file)."""
    log: str | None = None
    """A flight log (``throwlab sim2sim`` writes ``flight.mcap``; ``run_loop(recorder=)`` on a robot):
    replay each of its throws, beside the throw the same export makes on the nominal simulated
    robot (a translucent robot and its ball's path)."""
    export: str | None = None
    """With --log: the export directory the log's policy was exported to (default: the log's own
    directory, where sim2sim writes it)."""
    host: str = "127.0.0.1"
    """Interface to serve on (loopback by default: reach it through ``ssh -L PORT:localhost:PORT``);
    any other needs --expose."""
    expose: bool = False
    """Serve on a non-loopback --host (e.g. 0.0.0.0): anyone on the network who has the printed URL,
    which carries a fresh token, can drive the viewer (docs/viewer.md, "Serving to a network")."""
    port: int = 8080
    """Port to serve on (a busy port: the next free one; 0: any free port)."""
    speed: float = 1.0
    """Playback speed (1: real time, 0.25: four times slower); a slider on the page too."""
    seed: int = 0

    def __post_init__(self) -> None:
        from throwlab.view.guard import is_loopback

        if not (isinstance(self.host, str) and self.host and len(self.host) <= 255):
            raise ValueError(f"host must be a host name or address, got {str(self.host)[:60]!r}")
        if not is_loopback(self.host) and not self.expose:
            raise ValueError(
                f"--host {self.host} serves the viewer beyond this machine: pass --expose to accept that "
                "(each session then needs the token in the printed URL), or reach a loopback viewer "
                "through ssh -L PORT:localhost:PORT"
            )
        if sum(bool(x) for x in (self.trajectory, self.episodes, self.log)) > 1:
            raise ValueError("--trajectory, --episodes and --log are three kinds of replay: give one")
        if self.export and not self.log:
            raise ValueError("--export names the export of a flight log: give --log FILE with it")
        if not (isinstance(self.episode, int) and self.episode >= 0):
            raise ValueError(f"episode must be an index >= 0, got {self.episode!r}")
        if not (isinstance(self.port, int) and 0 <= self.port < 65536):
            raise ValueError(f"port must be 0-65535, got {self.port!r}")
        if not (isinstance(self.speed, (int, float)) and 0.05 <= self.speed <= 10.0):
            raise ValueError(f"speed must be in [0.05, 10] (1 = real time), got {self.speed!r}")
