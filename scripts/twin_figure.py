"""The figure of docs/twin.md: the twin following one pass of the drilling cycle played by
the stand-in machine with a leak (pncw_cosim.twin.playback.leaky_pressure) as its measured
pressure; the predicted and the measured chamber pressure, the filtered residual and the
CounterweightFault.

    python scripts/twin_figure.py

writes docs/figures/twin_leak.png (about 20 s: an offline run, the machine's start, one pass).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIGURE = ROOT / "docs" / "figures" / "twin_leak.png"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pncw_cosim.master import run_scenario
    from pncw_cosim.twin import run_twin
    from pncw_cosim.twin.playback import LEAD, LEAK_ONSET, cycle_signals, leaky_pressure, node_id

    offline = run_scenario("cnc_cycle", plots=False)
    t, signals = cycle_signals(offline)
    leaky = leaky_pressure(offline)[:: round((t[1] - t[0]) / offline.scenario.base_step)]
    url = f"opc.tcp://127.0.0.1:{_free_port()}"
    with tempfile.TemporaryDirectory() as folder:
        data = Path(folder) / "cycle.npz"
        np.savez(
            data, t=t, position=signals["position"], velocity=signals["velocity"], pressure=leaky
        )
        command = [sys.executable, "-m", "pncw_cosim.twin.playback", "--serve", url]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        machine = subprocess.Popen(
            [*command, "--data", str(data)], stdout=subprocess.PIPE, text=True, env=env
        )
        try:
            assert machine.stdout.readline().startswith("serving")
            twin = run_twin(
                "cnc_cycle",
                opcua=url,
                position=node_id("position"),
                velocity=node_id("velocity"),
                pressure=node_id("pressure"),
                serve=None,
                duration=LEAD + t[-1] + 0.6,
            )
            start = float(machine.stdout.readline().split()[1])
        finally:
            machine.terminate()
            machine.wait(30)
    r = twin.result
    shift = start - r.extra["twin"]["origin_machine_time_s"]
    cycle_time = r.t - shift
    on = (cycle_time >= 0) & (cycle_time <= t[-1])
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    top.plot(cycle_time[on], r["plant.P_b"][on] / 1e3, label="predicted by the twin")
    top.plot(cycle_time[on], r["twin.P_measured"][on] / 1e3, "--", label="measured (leaking)")
    top.set_ylabel("chamber pressure P_b [kPa]")
    top.legend()
    bottom.plot(cycle_time[on], r["twin.residual_filtered"][on] / 1e3, label="filtered residual")
    threshold = twin.alarm["threshold_kPa"] if twin.alarm else 5.0
    for sign in (1, -1):
        bottom.axhline(sign * threshold, color="grey", lw=0.8)
    for axis in (top, bottom):
        axis.axvline(LEAK_ONSET, color="grey", ls=":", lw=0.8)
        if twin.alarm:
            axis.axvline(twin.alarm["t_s"] - shift, color="red", lw=1.0)
    title = "leak opens (dotted)"
    if twin.alarm:
        title += f", CounterweightFault (red) {twin.alarm['t_s'] - shift - LEAK_ONSET:.2f} s later"
    bottom.set_title(title, fontsize=9)
    bottom.set_ylabel("measured - predicted [kPa]")
    bottom.set_xlabel("time in the drilling cycle [s]")
    fig.tight_layout()
    fig.savefig(FIGURE, dpi=110)
    print(f"{FIGURE}: {title}; timing {twin.timing}")


if __name__ == "__main__":
    main()
