"""``faced check-config`` looks the config's hosts up: a VMC target whose name does not
resolve and an OSC input address this machine cannot bind are problems (both passed as
'ok', and the daemon then retried them every 2 s); names that resolve pass, and loading
the same file (the daemon's start, a reload) does not look anything up."""

import socket
import subprocess
import sys

import pytest

from faced import config


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "faced", *args], capture_output=True, text=True, timeout=60)


def _resolves(name: str) -> bool:
    try:
        socket.getaddrinfo(name, None)
        return True
    except socket.gaierror:
        return False


def test_a_target_that_does_not_resolve_and_a_foreign_input_address_are_problems(tmp_path):
    if _resolves("nohost.invalid"):
        pytest.skip("this resolver answers for .invalid")
    f = tmp_path / "hosts.toml"
    f.write_text('[osc_input]\nhost = "nohost.invalid"\n'
                 '[sinks.vmc]\ntargets = ["127.0.0.1:39541", "nohost.invalid:39539", "localhost:39542"]\n')
    r = run_cli("check-config", str(f))
    assert r.returncode == 1 and "Traceback" not in r.stderr, (r.stdout, r.stderr)
    lines = r.stdout.splitlines()
    assert lines[0] == f"{f}: 2 problem(s)", r.stdout
    assert lines[1].startswith("  osc_input.host: got 'nohost.invalid'; allowed: an address of this machine: "
                               "127.0.0.1, ::1, 0.0.0.0 (all) or one of its interfaces (the name does not "
                               "resolve"), r.stdout
    assert lines[2].startswith("  sinks.vmc.targets[1]: got 'nohost.invalid:39539'; allowed: host:port whose "
                               "host resolves"), r.stdout
    assert config.load(f).sinks["vmc"].options.targets[1] == "nohost.invalid:39539"   # loading looks nothing up


def test_an_input_address_of_another_machine_is_a_problem_and_local_ones_pass(tmp_path):
    bad = tmp_path / "foreign.toml"
    bad.write_text('[osc_input]\nhost = "192.0.2.77"\n')      # TEST-NET-1: no machine's own address
    r = run_cli("check-config", str(bad))
    assert r.returncode == 1, r.stdout
    assert ("osc_input.host: got '192.0.2.77'; allowed: an address of this machine: 127.0.0.1, ::1, "
            "0.0.0.0 (all) or one of its interfaces (Cannot assign requested address)") in r.stdout, r.stdout
    for host in ("127.0.0.1", "0.0.0.0", "localhost"):
        good = tmp_path / "local.toml"
        good.write_text(f'[osc_input]\nhost = "{host}"\n[sinks.vmc]\ntargets = ["localhost:39541"]\n')
        r = run_cli("check-config", str(good))
        assert r.returncode == 0 and r.stdout == f"{good}: ok\n", (host, r.stdout)
