"""Reload storms: missed ticks and tick lateness of a running daemon while it is reloaded
10 times a second, against the same daemon left alone for as long, in the same run
(issue 13: a reload is prepared off the tick thread and swapped in at once).

``python -m bench.reload [--quick]``

Each reload alternates between two files in the daemon's config folder that differ in a
sink (a Live Link sink added and removed: a socket opened and closed), so every reload
really changes the stack.  Tick statistics cover exactly each window.
"""

from __future__ import annotations

import sys
import time

from bench._util import machine


def _window(d, seconds: float, reload_hz: float) -> dict:
    st0 = d.ctl("status")["status"]
    t0 = time.monotonic()
    n_ok = n_refused = n = 0
    while time.monotonic() - t0 < seconds:
        if reload_hz > 0:
            path = "b.toml" if n % 2 else "a.toml"
            r = d.ctl("reload", path=path)
            n += 1
            if r["ok"]:
                n_ok += 1
            elif "rate-limited" in r.get("error", ""):
                n_refused += 1
            else:
                raise SystemExit(f"reload failed: {r}")
            time.sleep(max(0.0, t0 + n / reload_hz - time.monotonic()))
        else:
            time.sleep(0.05)
    st1 = d.ctl("status")["status"]
    return {"missed": st1["tick"]["missed"] - st0["tick"]["missed"], "lateness": st1["tick"]["lateness_ms"],
            "reloads": n_ok, "refused": n_refused, "seq": st1["seq"] - st0["seq"]}


def main(argv: list[str] | None = None) -> None:
    from faced.testing import DaemonProcess, free_udp_port

    argv = sys.argv[1:] if argv is None else argv
    seconds = 10.0 if "--quick" in argv else 30.0
    print(f"machine: {machine()}")
    extra = f"[daemon]\nreload_min_interval_s = 0.05\nstats_window_s = {seconds:g}\n"
    with DaemonProcess(rate_hz=120.0, disable=("webcam",), extra=extra) as d:
        base = d.config_path.read_text()
        (d.dir / "a.toml").write_text(base + f'\n[sinks.livelink]\ntargets = ["127.0.0.1:{free_udp_port()}"]\n')
        (d.dir / "b.toml").write_text(base)
        quiet = _window(d, seconds, 0.0)
        storm = _window(d, seconds, 10.0)
        alive = d.proc.poll() is None
    for name, r in (("quiet", quiet), ("storm 10/s", storm)):
        lat = r["lateness"]
        print(f"{name:>11}: {seconds:g} s at 120 Hz: missed ticks {r['missed']}, lateness median "
              f"{lat.get('median', 0):.3f} ms p99 {lat.get('p99', 0):.3f} ms max {lat.get('max', 0):.3f} ms; "
              f"frames {r['seq']}; reloads {r['reloads']} (refused {r['refused']})")
    print(f"daemon alive after the storm: {alive}")


if __name__ == "__main__":
    main()
