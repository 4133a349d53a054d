"""``faced run`` and ``faced check-config`` print a bad config's problems in one form: the
file once, then ``path: got value; allowed: what`` for each (run named the file in some
lines and not in others: 'syn.toml: <toml>: got ...' beside 'daemon.rate_hz: got ...')."""


import pytest
from support.cli import faced_cli as run_cli


@pytest.mark.parametrize("text, first", [
    ('[daemon]\nrate_hz = "fast"\n[sources.idle]\npriority = "high"\n',
     "  daemon.rate_hz: got 'fast'; allowed: a number"),
    ('daemon = 5\n[daemon\n', "  <toml>: got "),
])
def test_run_prints_the_problems_as_check_config_does(tmp_path, text, first):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    checked = run_cli("check-config", str(f))
    ran = run_cli("run", "--config", str(f))
    assert checked.returncode == 1 and ran.returncode == 2, (checked, ran)
    problems = checked.stdout.splitlines()
    assert problems[0].startswith(f"{f}: ") and problems[1].startswith(first), checked.stdout
    assert ran.stderr.splitlines() == [f"faced run: {problems[0]}", *problems[1:]], ran.stderr
