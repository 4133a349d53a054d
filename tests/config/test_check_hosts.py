"""``faced check-config`` looks the config's hosts up: a VMC target whose name does not
resolve and an OSC input address this machine cannot bind are problems (both passed as
'ok', and the daemon then retried them every 2 s); names that resolve pass, and loading
the same file (the daemon's start, a reload) does not look anything up."""

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from faced import config
from support.cli import faced_cli as run_cli

_ROOT = str(Path(config.__file__).resolve().parents[1])   # the faced under test


def _says_no_such_name(name: str) -> bool:
    """The resolver answers that ``name`` does not exist (a machine without DNS answers nothing:
    EAI_AGAIN, which check-config rightly lets pass)."""
    try:
        socket.getaddrinfo(name, None)
        return False
    except socket.gaierror as err:
        return err.errno in {socket.EAI_NONAME, getattr(socket, "EAI_NODATA", socket.EAI_NONAME)}


def test_a_target_that_does_not_resolve_and_a_foreign_input_address_are_problems(tmp_path):
    if not _says_no_such_name("nohost.invalid"):
        pytest.skip("this resolver does not say that .invalid names do not exist")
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


_SILENT_DNS = """
import socket, subprocess, sys
dns = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
dns.bind(("127.0.0.1", 53))   # a DNS server that never answers
r = subprocess.run([sys.executable, "-m", "faced", "check-config", sys.argv[1]], capture_output=True, text=True)
print(r.returncode)
print(r.stdout, r.stderr)
"""


def _namespaces() -> bool:
    if not (shutil.which("unshare") and shutil.which("ip") and shutil.which("mount")):
        return False
    return subprocess.run(["unshare", "-rmn", "true"], capture_output=True, timeout=30).returncode == 0


@pytest.mark.skipif(not _namespaces(), reason="no user, mount and network namespaces here")
def test_a_resolver_that_does_not_answer_refuses_nothing(tmp_path):
    """check-config where the DNS server does not answer (a network namespace whose resolv.conf
    names a loopback server that never replies, as on a machine without its network): glibc's
    lookups failed after 10 s each, one name after another, and 'Temporary failure in name
    resolution' refused two targets the daemon runs with (it retries a name)."""
    resolv = tmp_path / "resolv.conf"
    resolv.write_text("nameserver 127.0.0.1\n")
    f = tmp_path / "dns.toml"
    f.write_text('[sinks.vmc]\ntargets = ["studio.example.com:39539", "rig.example.org:39540"]\n')
    script = tmp_path / "silent_dns.py"
    script.write_text(_SILENT_DNS)
    r = subprocess.run(["unshare", "-rmn", "sh", "-c",
                        f'ip link set lo up && mount --bind "{resolv}" /etc/resolv.conf && '
                        f'exec "{sys.executable}" "{script}" "{f}"'],
                       capture_output=True, text=True, timeout=120, env={**os.environ, "PYTHONPATH": _ROOT})
    assert r.returncode == 0, r.stderr
    rc, out = r.stdout.split("\n", 1)
    assert rc == "0" and out.startswith(f"{f}: ok\n"), r.stdout
